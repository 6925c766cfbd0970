//! Evaluation episodes on fixed seeds, greedy or sampled.

use burn::module::Module;
use rand::SeedableRng;

use super::rollout::{each_policy, reset_hidden, transpose};
use super::{EVA_STREAM, EVAL_ACTION_STREAM, EVAL_STREAM, EpisodeSummary, Trainer};
use crate::config::EvalPolicy;
use crate::envs::{EnvRng, EpisodeMetrics, VecEnv, derive_seed};
use crate::error::Error;
use crate::ppo::dist::{greedy, sample};

impl Trainer {
    /// Evaluation under the config's `eval_policy` (greedy by default): one episode in each of
    /// `episodes` envs seeded from the run seed (the same episodes, and with `sample` the same
    /// action draws, at every call).
    pub fn evaluate(&mut self, episodes: usize) -> Result<EpisodeSummary, Error> {
        let model = self.model.valid();
        let envs = (0..episodes).map(|_| (self.factory)()).collect::<Result<Vec<_>, _>>()?;
        let mut venv = VecEnv::new(envs, derive_seed(self.config.seed, EVAL_STREAM), 1);
        let (n, a) = (self.spec.n_agents, self.spec.n_actions);
        let width = self.rollout.dims.actor_in;
        let hidden = self.rollout.dims.hidden;
        let mut h = vec![0.0; n * episodes * hidden];
        let mut inputs = vec![0.0; episodes * n * width];
        let mut actions = vec![0; episodes * n];
        let mut results: Vec<Option<EpisodeMetrics>> = vec![None; episodes];
        let mut noise =
            EnvRng::seed_from_u64(derive_seed(derive_seed(self.config.seed, EVAL_STREAM), EVA_STREAM));
        let mut act_rng = EnvRng::seed_from_u64(derive_seed(
            derive_seed(self.config.seed, EVAL_STREAM),
            EVAL_ACTION_STREAM,
        ));
        let mut done = vec![false; episodes];
        while results.iter().any(Option::is_none) {
            self.ext.perceive(venv.obs(), venv.state(), &mut inputs, None, &mut noise);
            let x = transpose(&inputs, episodes, n, width);
            let (logits, h_next) = self.actor_logits(&model.actor, x, (hidden > 0).then_some(&h[..]));
            let policy = self.config.eval_policy;
            each_policy(&logits, venv.avail(), n, a, |k, logp| {
                actions[k] = match policy {
                    EvalPolicy::Greedy => greedy(logp),
                    EvalPolicy::Sample => sample(logp, &mut act_rng).0,
                };
            });
            done.fill(false);
            for f in venv.step(&actions) {
                results[f.env].get_or_insert(f.metrics);
                done[f.env] = true;
            }
            if let Some(next) = h_next {
                h = next;
                reset_hidden(&mut h, &done, hidden);
            }
        }
        let results: Vec<EpisodeMetrics> = results.into_iter().flatten().collect();
        Ok(EpisodeSummary::of(&results, self.metric_names).expect("at least one episode"))
    }
}
