//! A trained run as an acting policy: the actor of one of its checkpoints choosing actions for
//! batches of observations that come from outside (Python's `evagen.Policy`), through the
//! evaluation's own acting code ([`Trainer::eval_act`]), so that it plays exactly the episodes
//! `evagen eval` plays.
//!
//! Acting is decentralised: an actor sees its observation (through the recipe's perception —
//! EVA-Gen's messages and beliefs, CMiMC's messages) and its recurrent state, never the global
//! state, which the extensions read only while recording a training rollout.

use std::path::Path;

use crate::config::{Config, EvalPolicy};
use crate::envs::EnvSpec;
use crate::error::Error;
use crate::run::{EvalOptions, load_for_eval};
use crate::trainer::{EvalActing, Trainer};

/// The actor of a trained run with the acting state of one batch of envs.
pub struct Policy {
    trainer: Trainer,
    acting: Option<EvalActing>,
    /// Zeros in place of the global states, `[E × state_dim]` (see the module docs).
    no_state: Vec<f32>,
}

impl Policy {
    /// Loads the run in `dir` at its checkpoint of `checkpoint` env steps (its newest with
    /// `None`), as `evagen eval --run DIR [--checkpoint STEP]` does.
    pub fn load(dir: &Path, checkpoint: Option<u64>) -> Result<Policy, Error> {
        let opts = EvalOptions { checkpoint, ..EvalOptions::default() };
        let (trainer, _) = load_for_eval(dir, &opts)?;
        Ok(Policy { trainer, acting: None, no_state: Vec::new() })
    }

    /// The run's config.
    pub fn config(&self) -> &Config {
        self.trainer.config()
    }

    /// The spec of the run's environment.
    pub fn spec(&self) -> &EnvSpec {
        self.trainer.spec()
    }

    /// Env steps the checkpoint was trained for.
    pub fn env_steps(&self) -> u64 {
        self.trainer.env_steps()
    }

    /// The seed of the vector env whose first episodes `evagen eval` plays
    /// ([`Trainer::eval_seed`]).
    pub fn eval_seed(&self) -> u64 {
        self.trainer.eval_seed()
    }

    /// Forgets the acting state: the next [`Policy::act`] starts, for its number of envs, from
    /// zero recurrent state and the evaluation's fixed noise and action streams, as every
    /// `evagen eval` does.
    pub fn reset(&mut self) {
        self.acting = None;
    }

    /// The actions `[E × N]` for observations `obs` `[E × N × obs_dim]` under the masks `avail`
    /// `[E × N × n_actions]`: the most probable legal action with [`EvalPolicy::Greedy`], a draw
    /// from the evaluation's action stream with [`EvalPolicy::Sample`]. Envs `e` with
    /// `episode_start[e]` begin an episode with this observation (their recurrent state is
    /// zeroed first). E is fixed by the first call after a [`Policy::reset`].
    pub fn act(
        &mut self,
        obs: &[f32],
        avail: &[bool],
        episode_start: Option<&[bool]>,
        policy: EvalPolicy,
    ) -> Result<&[usize], Error> {
        let envs = self.check(obs, avail, episode_start)?;
        let acting = match self.acting.take() {
            Some(mut acting) => {
                if let Some(starts) = episode_start {
                    acting.episodes_started(starts);
                }
                acting
            }
            None => {
                self.no_state = vec![0.0; envs * self.trainer.spec().state_dim];
                self.trainer.eval_acting(envs)
            }
        };
        let acting = self.acting.insert(acting);
        self.trainer.eval_act(acting, policy, obs, &self.no_state, avail);
        Ok(acting.actions())
    }

    /// The number of envs E of a well-formed batch, or an error naming what is wrong with it.
    fn check(&self, obs: &[f32], avail: &[bool], episode_start: Option<&[bool]>) -> Result<usize, Error> {
        let s = self.trainer.spec();
        let (n, a) = (s.n_agents, s.n_actions);
        let bad = |what: &'static str, reason: String| Err(Error::InvalidInput { what, reason });
        if obs.is_empty() || !obs.len().is_multiple_of(n * s.obs_dim) {
            let reason = format!("{} values are not [E × {n} × {}] for any E ≥ 1", obs.len(), s.obs_dim);
            return bad("observations", reason);
        }
        let envs = obs.len() / (n * s.obs_dim);
        if avail.len() != envs * n * a {
            return bad("action mask", format!("{} values, expected [{envs} × {n} × {a}]", avail.len()));
        }
        if let Some(row) = avail.chunks_exact(a).position(|mask| !mask.contains(&true)) {
            return bad("action mask", format!("agent {} of env {} has no legal action", row % n, row / n));
        }
        if let Some(starts) = episode_start.filter(|starts| starts.len() != envs) {
            return bad("episode starts", format!("{} values, expected {envs}", starts.len()));
        }
        match &self.acting {
            Some(acting) if acting.envs() != envs => bad(
                "observations",
                format!("{envs} envs, but this policy acts for {}; reset it to change", acting.envs()),
            ),
            _ => Ok(envs),
        }
    }
}
