//! Evaluation episodes on fixed seeds, greedy or sampled, and watching one of them.

use burn::module::Module;
use rand::{RngCore, SeedableRng};

use super::rollout::{each_policy, reset_hidden, transpose};
use super::{EVAL_ACTION_STREAM, EVAL_STREAM, EXTENSION_STREAM, EpisodeRecord, EpisodeSummary, Trainer};
use crate::config::EvalPolicy;
use crate::envs::{EnvRng, EpisodeMetrics, MultiAgentEnv, VecEnv, Views, derive_seed, env_rng};
use crate::error::Error;
use crate::nn::Net;
use crate::ppo::dist::{greedy, sample};

/// The acting state of `envs` evaluation episodes played side by side: the actor, GRU state,
/// actor inputs, actions, and the fixed noise and action streams every evaluation starts from
/// ([`Trainer::eval_acting`]; [`crate::policy::Policy`] acts through it too).
pub struct EvalActing {
    envs: usize,
    actor: Net,
    hidden: usize,
    h: Vec<f32>,
    inputs: Vec<f32>,
    actions: Vec<usize>,
    noise: EnvRng,
    act_rng: EnvRng,
}

impl EvalActing {
    /// Number of envs E it acts for.
    pub fn envs(&self) -> usize {
        self.envs
    }

    /// The actions of the last [`Trainer::eval_act`], `[E × N]`.
    pub fn actions(&self) -> &[usize] {
        &self.actions
    }

    /// Zeroes the recurrent state of every env `e` with `starts[e]` (its next observation
    /// begins an episode); `starts` is `[E]`.
    pub fn episodes_started(&mut self, starts: &[bool]) {
        if self.hidden > 0 {
            reset_hidden(&mut self.h, starts, self.hidden);
        }
    }
}

impl Trainer {
    /// The seed of the [`VecEnv`] whose first episodes [`Trainer::evaluate`] plays (env `k`'s
    /// first episode seed is the first draw of stream `(eval_seed, k)`).
    pub fn eval_seed(&self) -> u64 {
        derive_seed(self.config.seed, EVAL_STREAM)
    }

    /// A fresh acting state for `envs` evaluation episodes, as every evaluation starts from.
    pub fn eval_acting(&self, envs: usize) -> EvalActing {
        let n = self.spec.n_agents;
        let eval_seed = self.eval_seed();
        let hidden = self.rollout.dims.hidden;
        EvalActing {
            envs,
            actor: self.model.valid().actor,
            hidden,
            h: vec![0.0; n * envs * hidden],
            inputs: vec![0.0; envs * n * self.rollout.dims.actor_in],
            actions: vec![0; envs * n],
            noise: EnvRng::seed_from_u64(derive_seed(eval_seed, EXTENSION_STREAM)),
            act_rng: EnvRng::seed_from_u64(derive_seed(eval_seed, EVAL_ACTION_STREAM)),
        }
    }

    /// Writes the actions under `policy` for the envs' current `obs` `[E × N × obs_dim]`,
    /// `state` `[E × state_dim]` and `avail` `[E × N × n_actions]` into `acting.actions`.
    pub fn eval_act(
        &mut self,
        acting: &mut EvalActing,
        policy: EvalPolicy,
        obs: &[f32],
        state: &[f32],
        avail: &[bool],
    ) {
        let (n, a, width) = (self.spec.n_agents, self.spec.n_actions, self.rollout.dims.actor_in);
        self.ext.perceive(obs, state, &mut acting.inputs, None, &mut acting.noise);
        let x = transpose(&acting.inputs, acting.envs, n, width);
        let h = (acting.hidden > 0).then_some(&acting.h[..]);
        let (logits, h_next) = self.actor_logits(&acting.actor, x, h);
        let (actions, act_rng) = (&mut acting.actions, &mut acting.act_rng);
        each_policy(&logits, avail, n, a, |k, logp| {
            actions[k] = match policy {
                EvalPolicy::Greedy => greedy(logp),
                EvalPolicy::Sample => sample(logp, act_rng).0,
            };
        });
        if let Some(next) = h_next {
            acting.h = next;
        }
    }

    /// Evaluation under the config's `eval_policy` (greedy by default): one episode in each of
    /// `episodes` envs seeded from the run seed (the same episodes, and with `sample` the same
    /// action draws, at every call).
    pub fn evaluate(&mut self, episodes: usize) -> Result<EpisodeSummary, Error> {
        self.evaluate_as(self.config.eval_policy, episodes)
    }

    /// [`Trainer::evaluate`] under `policy` instead of the config's `eval_policy`.
    pub fn evaluate_as(&mut self, policy: EvalPolicy, episodes: usize) -> Result<EpisodeSummary, Error> {
        let rows = episodes.saturating_mul(self.spec.n_agents);
        crate::memory::check(
            || format!("an evaluation of {episodes} episodes (one env each, played at once)"),
            crate::memory::env_bytes(&self.spec, episodes)
                .saturating_add(crate::memory::rollout_bytes(rows, self.spec.obs_dim + self.spec.n_actions)),
        )?;
        let envs = (0..episodes).map(|_| (self.factory)()).collect::<Result<Vec<_>, _>>()?;
        let mut venv = VecEnv::new(envs, self.eval_seed(), 1);
        let mut acting = self.eval_acting(episodes);
        let mut results: Vec<Option<(u64, EpisodeMetrics)>> = vec![None; episodes];
        let mut done = vec![false; episodes];
        while results.iter().any(Option::is_none) {
            self.eval_act(&mut acting, policy, venv.obs(), venv.state(), venv.avail());
            done.fill(false);
            for f in venv.step(&acting.actions) {
                results[f.env].get_or_insert((f.seed, f.metrics));
                done[f.env] = true;
            }
            acting.episodes_started(&done);
        }
        let results: Vec<(u64, EpisodeMetrics)> = results.into_iter().flatten().collect();
        let metrics: Vec<EpisodeMetrics> = results.iter().map(|r| r.1).collect();
        let mut summary = EpisodeSummary::of(&metrics, self.metric_names).expect("at least one episode");
        summary.per_episode =
            results.iter().map(|(seed, m)| EpisodeRecord::new(*seed, m, self.metric_names)).collect();
        Ok(summary)
    }

    /// Plays the first evaluation episode (the seed, and with a greedy policy the actions, of
    /// [`Trainer::evaluate`]'s episode 0) in a fresh env, calling `frame` after the reset and
    /// after every step — to render it; returns its metrics.
    pub fn watch(&mut self, mut frame: impl FnMut(&dyn MultiAgentEnv)) -> Result<EpisodeMetrics, Error> {
        let mut env = (self.factory)()?;
        let s = self.spec.clone();
        let (mut obs, mut state, mut avail) = (
            vec![0.0; s.n_agents * s.obs_dim],
            vec![0.0; s.state_dim],
            vec![false; s.n_agents * s.n_actions],
        );
        let seed = env_rng(self.eval_seed(), 0).next_u64();
        env.reset(seed, Views { obs: &mut obs, state: &mut state, avail: &mut avail });
        frame(env.as_ref());
        let mut acting = self.eval_acting(1);
        loop {
            self.eval_act(&mut acting, self.config.eval_policy, &obs, &state, &avail);
            let out =
                env.step(&acting.actions, Views { obs: &mut obs, state: &mut state, avail: &mut avail });
            frame(env.as_ref());
            if let Some(metrics) = out.metrics {
                return Ok(metrics);
            }
        }
    }
}
