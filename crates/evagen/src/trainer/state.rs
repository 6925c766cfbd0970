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
}

impl Trainer {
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
        let mut t = Self::build(config.clone(), factory, header.env_steps)?;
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
