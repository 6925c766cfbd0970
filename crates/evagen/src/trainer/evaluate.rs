//! Evaluation episodes on fixed seeds, greedy or sampled, and watching one of them.

use burn::module::Module;
use rand::{RngCore, SeedableRng};

use super::rollout::{each_policy, reset_hidden, transpose};
use super::{EVAL_ACTION_STREAM, EVAL_STREAM, EXTENSION_STREAM, EpisodeSummary, Trainer};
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
        let model = self.model.valid();
        let envs = (0..episodes).map(|_| (self.factory)()).collect::<Result<Vec<_>, _>>()?;
        let mut venv = VecEnv::new(envs, derive_seed(self.config.seed, EVAL_STREAM), 1);
        let mut acting = self.eval_acting(episodes);
        let mut results: Vec<Option<EpisodeMetrics>> = vec![None; episodes];
        let mut done = vec![false; episodes];
        while results.iter().any(Option::is_none) {
            self.eval_act(&model.actor, &mut acting, venv.obs(), venv.state(), venv.avail());
            done.fill(false);
            for f in venv.step(&acting.actions) {
                results[f.env].get_or_insert(f.metrics);
                done[f.env] = true;
            }
            if self.rollout.dims.hidden > 0 {
                reset_hidden(&mut acting.h, &done, self.rollout.dims.hidden);
            }
        }
        let results: Vec<EpisodeMetrics> = results.into_iter().flatten().collect();
        Ok(EpisodeSummary::of(&results, self.metric_names).expect("at least one episode"))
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
