//! Playing whole episodes with policies that need no training: uniformly random legal actions,
//! or an environment's privileged scripted policy (for rendering and for baseline rows).

use crate::env::{EpisodeMetrics, MultiAgentEnv, Views, random_legal_actions};
use crate::seeding::env_rng;

/// A policy that needs no training.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum FixedPolicy {
    /// Uniformly random legal actions.
    Random,
    /// The environment's privileged scripted policy ([`MultiAgentEnv::scripted_actions`]).
    Scripted,
}

/// Plays one episode of `env` from `seed` with `policy` (its randomness drawn from stream 1 of
/// `seed`), calling `after_step` after the reset and after every step; returns its metrics.
pub fn play_episode(
    env: &mut dyn MultiAgentEnv,
    seed: u64,
    policy: FixedPolicy,
    mut after_step: impl FnMut(&dyn MultiAgentEnv),
) -> EpisodeMetrics {
    let spec = env.spec().clone();
    let (mut obs, mut state, mut avail) = (
        vec![0.0; spec.n_agents * spec.obs_dim],
        vec![0.0; spec.state_dim],
        vec![false; spec.n_agents * spec.n_actions],
    );
    let mut rng = env_rng(seed, 1);
    let mut actions = vec![0; spec.n_agents];
    env.reset(seed, Views { obs: &mut obs, state: &mut state, avail: &mut avail });
    after_step(env);
    loop {
        match policy {
            FixedPolicy::Random => random_legal_actions(&avail, spec.n_actions, &mut rng, &mut actions),
            FixedPolicy::Scripted => env.scripted_actions(&mut rng, &mut actions),
        }
        let out = env.step(&actions, Views { obs: &mut obs, state: &mut state, avail: &mut avail });
        after_step(env);
        if let Some(metrics) = out.metrics {
            return metrics;
        }
    }
}
