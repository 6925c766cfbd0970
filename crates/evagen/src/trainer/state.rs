//! A learner's checkpoint: writing it and restoring a learner from it.

use burn::module::Module;
use burn::store::ModuleRecord;
use burn::tensor::Bytes;
use serde::{Deserialize, Serialize};

use super::{EnvFactory, Trainer};
use crate::bonus::Mace;
use crate::checkpoint;
use crate::config::Config;
use crate::envs::EnvRng;
use crate::error::Error;
use crate::ppo::ValueNorm;

/// The checkpoint header.
#[derive(Debug, Serialize, Deserialize)]
struct Header {
    crate_version: String,
    config: Config,
    env_steps: u64,
    iteration: u64,
    rng: EnvRng,
    value_norm: Option<ValueNorm>,
    /// Set when the checkpoint falls between two env reseeds (a Ctrl-C): how to bring the
    /// training envs back to where they were.
    #[serde(default)]
    mid_interval: Option<MidInterval>,
}

/// Where the training envs stood at a checkpoint between reseeds: rebuilt from the seeds of
/// `reseeded_at` and stepped through `actions` they are exactly where they were (envs are
/// deterministic given their seeds and actions), with the episode starts and recurrent states.
#[derive(Debug, Serialize, Deserialize)]
struct MidInterval {
    reseeded_at: u64,
    actions: Vec<u32>,
    starts: Vec<bool>,
    actor_h: Vec<f32>,
    critic_h: Vec<f32>,
}

impl Trainer {
    /// Steps the freshly seeded training envs through a checkpoint's actions and restores the
    /// episode starts and recurrent states of that moment.
    fn replay_envs(&mut self, m: MidInterval) -> Result<(), String> {
        let per_step = self.starts.len() * self.spec.n_agents;
        let sizes = [
            (m.starts.len(), self.starts.len()),
            (m.actor_h.len(), self.actor_h.len()),
            (m.critic_h.len(), self.critic_h.len()),
        ];
        if !m.actions.len().is_multiple_of(per_step.max(1)) || sizes.iter().any(|(a, b)| a != b) {
            return Err("its env replay does not fit this config's envs".into());
        }
        let mut actions = vec![0usize; per_step];
        for step in m.actions.chunks_exact(per_step) {
            actions.iter_mut().zip(step).for_each(|(a, &b)| *a = b as usize);
            self.venv.step(&actions);
        }
        self.reseeded_at = m.reseeded_at;
        self.replay = m.actions;
        self.starts = m.starts;
        self.actor_h = m.actor_h;
        self.critic_h = m.critic_h;
        if let Some(bonus) = &mut self.bonus {
            bonus.envs_continue();
        }
        Ok(())
    }

    /// Writes a checkpoint of the learner (model, optimizer, value normaliser, RNG, counters,
    /// EVA-Gen's learner and MACE's counts).
    pub fn save(&self, path: &std::path::Path) -> Result<(), Error> {
        let fail = |what: &str, e: &dyn std::fmt::Display| Error::Checkpoint {
            path: path.to_path_buf(),
            reason: format!("cannot encode the {what}: {e}"),
        };
        let model = self.model.clone().into_record().into_bytes().map_err(|e| fail("model", &e))?;
        let optimizer = self.optim.into_bytes().map_err(|e| fail("optimizer", &e))?;
        let header = Header {
            crate_version: env!("CARGO_PKG_VERSION").to_string(),
            config: self.config.clone(),
            env_steps: self.env_steps,
            iteration: self.iteration,
            rng: self.rng.clone(),
            value_norm: self.value_norm.clone(),
            mid_interval: (!self.replay.is_empty()).then(|| MidInterval {
                reseeded_at: self.reseeded_at,
                actions: self.replay.clone(),
                starts: self.starts.clone(),
                actor_h: self.actor_h.clone(),
                critic_h: self.critic_h.clone(),
            }),
        };
        checkpoint::write(
            path,
            &checkpoint::Parts {
                header: serde_json::to_vec(&header).map_err(|e| fail("header", &e))?,
                model: model.to_vec(),
                optimizer: optimizer.to_vec(),
                extension: self.ext.state().map_err(|e| fail("extension's state", &e))?,
                bonus: self.bonus.as_ref().map(Mace::to_bytes),
            },
        )
    }

    /// Restores a learner from a checkpoint. The checkpoint's config must equal `config` in
    /// everything but the keys of `may_change` (a resume passes [`crate::config::RESUME_KEYS`],
    /// an evaluation also [`crate::config::EVAL_KEYS`]); the envs restart from the seeds of the
    /// checkpoint's env-step count.
    pub fn load(
        path: &std::path::Path,
        config: &Config,
        factory: EnvFactory,
        may_change: &[&str],
    ) -> Result<Trainer, Error> {
        let bad = |reason: String| Error::Checkpoint { path: path.to_path_buf(), reason };
        let parts = checkpoint::read(path)?;
        let header: Header =
            serde_json::from_slice(&parts.header).map_err(|e| bad(format!("unreadable header: {e}")))?;
        let differences = header.config.differences_except(config, may_change);
        if !differences.is_empty() {
            return Err(bad(format!(
                "it was written by a run with a different config (checkpoint → run):\n  {}",
                differences.join("\n  ")
            )));
        }
        let seeded_at = header.mid_interval.as_ref().map_or(header.env_steps, |m| m.reseeded_at);
        let mut t = Self::build(config.clone(), factory, seeded_at)?;
        if let Some(m) = header.mid_interval {
            t.replay_envs(m).map_err(bad)?;
            t.env_steps = header.env_steps;
        }
        let record = ModuleRecord::from_bytes(Bytes::from_bytes_vec(parts.model))
            .map_err(|e| bad(format!("unreadable model: {e}")))?;
        t.model = t
            .model
            .clone()
            .try_load_record(record)
            .map_err(|e| bad(format!("model does not match the config: {e}")))?;
        t.optim = t
            .optim
            .clone()
            .from_bytes(Bytes::from_bytes_vec(parts.optimizer))
            .map_err(|e| bad(format!("unreadable optimizer state: {e}")))?;
        t.ext.restore(parts.extension.as_deref()).map_err(bad)?;
        match (&mut t.bonus, parts.bonus) {
            (Some(bonus), Some(bytes)) => bonus.restore(&bytes).map_err(bad)?,
            (None, None) => {}
            (Some(_), None) => return Err(bad("it holds no MACE bonus state".into())),
            (None, Some(_)) => return Err(bad("it holds a bonus state this run has no bonus for".into())),
        }
        t.refresh_fused();
        t.rng = header.rng;
        t.value_norm = header.value_norm;
        t.iteration = header.iteration;
        Ok(t)
    }
}
