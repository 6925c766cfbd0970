//! Config validation: every range and name.

use super::{Config, MAX_THREADS};
use crate::bonus::BonusKind;
use crate::error::Error;
use crate::recipe::{CriticKind, ExtensionKind, Recipe};

impl Config {
    /// Checks every range and name and builds the env once; the error names the key.
    pub fn validate(&self) -> Result<(), Error> {
        self.validate_values()?;
        crate::envs::make_env_with(&self.env, &self.env_options())?;
        Ok(())
    }

    /// [`Config::validate`] without building the env.
    pub fn validate_values(&self) -> Result<(), Error> {
        fn bad(key: &str, value: impl ToString, reason: &str) -> Error {
            Error::InvalidValue { key: key.into(), value: value.to_string(), reason: reason.into() }
        }
        let p = &self.ppo;
        let positive = [
            ("ppo.lr", p.lr),
            ("ppo.adam_eps", p.adam_eps),
            ("ppo.clip", p.clip),
            ("ppo.huber_delta", p.huber_delta),
            ("ppo.max_grad_norm", p.max_grad_norm),
        ];
        for (key, v) in positive {
            if !(v > 0.0 && v.is_finite()) {
                return Err(bad(key, v, "must be a positive number"));
            }
        }
        let non_negative = [("ppo.entropy_coef", p.entropy_coef), ("ppo.value_coef", p.value_coef)];
        for (key, v) in non_negative {
            if !(v >= 0.0 && v.is_finite()) {
                return Err(bad(key, v, "must be a non-negative number"));
            }
        }
        for (key, v) in [("ppo.gamma", p.gamma), ("ppo.gae_lambda", p.gae_lambda)] {
            if !(0.0..=1.0).contains(&v) {
                return Err(bad(key, v, "must be in [0, 1]"));
            }
        }
        if !(p.value_norm_beta > 0.0 && p.value_norm_beta < 1.0) {
            return Err(bad("ppo.value_norm_beta", p.value_norm_beta, "must be in (0, 1)"));
        }
        let at_least_one = [
            ("ppo.epochs", p.epochs),
            ("ppo.minibatches", p.minibatches),
            ("n_envs", self.n_envs),
            ("rollout_len", self.rollout_len),
            ("eval_episodes", self.eval_episodes),
            ("threads", self.threads),
            ("network.hidden", self.network.hidden),
            ("network.chunk_len", self.network.chunk_len),
        ];
        for (key, v) in at_least_one {
            if v == 0 {
                return Err(bad(key, v, "must be at least 1"));
            }
        }
        if self.threads > MAX_THREADS {
            return Err(bad("threads", self.threads, &format!("must be at most {MAX_THREADS}")));
        }
        for (key, v) in
            [("eval_interval", self.eval_interval), ("checkpoint_interval", self.checkpoint_interval)]
        {
            if v == 0 {
                return Err(bad(key, v, "must be at least 1"));
            }
        }
        if self.steps < self.batch_steps() {
            return Err(bad(
                "steps",
                self.steps,
                &format!("must be at least one rollout batch, n_envs × rollout_len = {}", self.batch_steps()),
            ));
        }
        let recipe = Recipe::by_name(&self.algo)?;
        if recipe.eva().is_some() {
            self.eva.validate(&self.network)?;
        }
        if recipe.extension == ExtensionKind::Cmimc {
            self.cmimc.validate()?;
            self.eva.validate_channel()?;
        }
        if recipe.extension == ExtensionKind::ExplabOff {
            self.explaboff.validate()?;
        }
        if self.bonus()? == BonusKind::Mace {
            self.mace.validate()?;
        }
        let net = &self.network;
        if net.shared_trunk {
            if recipe.critic != CriticKind::LocalObs || recipe.extension != ExtensionKind::Observation {
                return Err(bad(
                    "network.shared_trunk",
                    true,
                    &format!(
                        "{} has no critic on the actor's own inputs to share a trunk with (ippo and mace have)",
                        self.algo
                    ),
                ));
            }
            if net.shared_critic != net.shared_actor {
                return Err(bad(
                    "network.shared_trunk",
                    true,
                    "the critic shares the actor's trunk, so network.shared_critic must equal network.shared_actor",
                ));
            }
        }
        let chunk = if self.network.gru { self.network.chunk_len } else { 1 };
        if self.network.gru && !self.rollout_len.is_multiple_of(chunk) {
            return Err(bad(
                "network.chunk_len",
                chunk,
                &format!("must divide rollout_len = {}", self.rollout_len),
            ));
        }
        let units = self.rollout_len / chunk * self.n_envs;
        if p.minibatches > units {
            return Err(bad(
                "ppo.minibatches",
                p.minibatches,
                &format!("must be at most the {units} sequences of a rollout"),
            ));
        }
        let safe = |c: char| c.is_ascii_alphanumeric() || "-_.+".contains(c);
        if !self.label.chars().all(safe) || self.label.starts_with('.') {
            return Err(bad(
                "label",
                &self.label,
                "a run label names a directory: letters, digits and - _ . + only, not starting with .",
            ));
        }
        crate::device::device(&self.device)?;
        Recipe::by_name(&self.algo)?;
        Ok(())
    }
}
