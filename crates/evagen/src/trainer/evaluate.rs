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

/// The acting state of `envs` evaluation episodes played side by side: GRU state, actor inputs,
/// actions, and the fixed noise and action streams every evaluation starts from.
struct EvalActing {
    envs: usize,
    h: Vec<f32>,
    inputs: Vec<f32>,
    actions: Vec<usize>,
    noise: EnvRng,
    act_rng: EnvRng,
}

impl Trainer {
    fn eval_acting(&self, envs: usize) -> EvalActing {
        let n = self.spec.n_agents;
        let eval_seed = derive_seed(self.config.seed, EVAL_STREAM);
        EvalActing {
            envs,
            h: vec![0.0; n * envs * self.rollout.dims.hidden],
            inputs: vec![0.0; envs * n * self.rollout.dims.actor_in],
            actions: vec![0; envs * n],
            noise: EnvRng::seed_from_u64(derive_seed(eval_seed, EXTENSION_STREAM)),
            act_rng: EnvRng::seed_from_u64(derive_seed(eval_seed, EVAL_ACTION_STREAM)),
        }
    }

    /// Writes the evaluation actions for the envs' current `obs`, `state` and `avail` into
    /// `acting.actions`.
    fn eval_act(&mut self, actor: &Net, acting: &mut EvalActing, obs: &[f32], state: &[f32], avail: &[bool]) {
        let (n, a, width, hidden) =
            (self.spec.n_agents, self.spec.n_actions, self.rollout.dims.actor_in, self.rollout.dims.hidden);
        self.ext.perceive(obs, state, &mut acting.inputs, None, &mut acting.noise);
        let x = transpose(&acting.inputs, acting.envs, n, width);
        let (logits, h_next) = self.actor_logits(actor, x, (hidden > 0).then_some(&acting.h[..]));
        let (policy, actions, act_rng) = (self.config.eval_policy, &mut acting.actions, &mut acting.act_rng);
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
        let rows = episodes.saturating_mul(self.spec.n_agents);
        crate::memory::check(
            || format!("an evaluation of {episodes} episodes (one env each, played at once)"),
            crate::memory::env_bytes(&self.spec, episodes)
                .saturating_add(crate::memory::rollout_bytes(rows, self.spec.obs_dim + self.spec.n_actions)),
        )?;
        let model = self.model.valid();
        let envs = (0..episodes).map(|_| (self.factory)()).collect::<Result<Vec<_>, _>>()?;
        let mut venv = VecEnv::new(envs, derive_seed(self.config.seed, EVAL_STREAM), 1);
        let mut acting = self.eval_acting(episodes);
        let mut results: Vec<Option<(u64, EpisodeMetrics)>> = vec![None; episodes];
        let mut done = vec![false; episodes];
        while results.iter().any(Option::is_none) {
            self.eval_act(&model.actor, &mut acting, venv.obs(), venv.state(), venv.avail());
            done.fill(false);
            for f in venv.step(&acting.actions) {
                results[f.env].get_or_insert((f.seed, f.metrics));
                done[f.env] = true;
            }
            if self.rollout.dims.hidden > 0 {
                reset_hidden(&mut acting.h, &done, self.rollout.dims.hidden);
            }
        }
        let results: Vec<(u64, EpisodeMetrics)> = results.into_iter().flatten().collect();
        let metrics: Vec<EpisodeMetrics> = results.iter().map(|r| r.1).collect();
        let mut summary = EpisodeSummary::of(&metrics, self.metric_names).expect("at least one episode");
        summary.per_episode =
            results.iter().map(|(seed, m)| EpisodeRecord::new(*seed, m, self.metric_names)).collect();
        Ok(summary)
    }

    /// [`Trainer::evaluate`] under `policy` instead of the config's `eval_policy`.
    pub fn evaluate_as(&mut self, policy: EvalPolicy, episodes: usize) -> Result<EpisodeSummary, Error> {
        let own = std::mem::replace(&mut self.config.eval_policy, policy);
        let summary = self.evaluate(episodes);
        self.config.eval_policy = own;
        summary
    }

    /// Plays the first evaluation episode (the seed, and with a greedy policy the actions, of
    /// [`Trainer::evaluate`]'s episode 0) in a fresh env, calling `frame` after the reset and
    /// after every step — to render it; returns its metrics.
    pub fn watch(&mut self, mut frame: impl FnMut(&dyn MultiAgentEnv)) -> Result<EpisodeMetrics, Error> {
        let model = self.model.valid();
        let mut env = (self.factory)()?;
        let s = self.spec.clone();
        let (mut obs, mut state, mut avail) = (
            vec![0.0; s.n_agents * s.obs_dim],
            vec![0.0; s.state_dim],
            vec![false; s.n_agents * s.n_actions],
        );
        let seed = env_rng(derive_seed(self.config.seed, EVAL_STREAM), 0).next_u64();
        env.reset(seed, Views { obs: &mut obs, state: &mut state, avail: &mut avail });
        frame(env.as_ref());
        let mut acting = self.eval_acting(1);
        loop {
            self.eval_act(&model.actor, &mut acting, &obs, &state, &avail);
            let out =
                env.step(&acting.actions, Views { obs: &mut obs, state: &mut state, avail: &mut avail });
            frame(env.as_ref());
            if let Some(metrics) = out.metrics {
                return Ok(metrics);
            }
        }
    }
}
