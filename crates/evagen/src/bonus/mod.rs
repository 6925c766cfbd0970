//! Exploration bonuses: intrinsic rewards any recipe can add before GAE (`bonus = "mace"`).
//!
//! The one bonus is MACE's ([`Mace`]: novelty sharing + hindsight intrinsic reward; Jiang, Ding
//! & Lu, "Settling Decentralized Multi-Agent Coordinated Exploration by Novelty Sharing",
//! AAAI 2024). The `mace` recipe is MACE itself (independent PPO with this bonus); with any
//! other recipe it is a labelled extension (`mappo+mace`), not a method of the paper.

mod counter;
pub mod hindsight;
mod mace;
pub mod simhash;

pub use mace::{BonusStats, Mace, Terms};

use serde::{Deserialize, Serialize};

use crate::error::Error;

/// Which bonus a run adds to the env's reward.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum BonusKind {
    /// None beyond the recipe's own (the `mace` recipe always has MACE's).
    None,
    /// MACE's novelty sharing and hindsight reward, with `[mace]`'s settings.
    Mace,
}

/// What counts as one agent's "cell" for the visit counts and tables.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum KeySource {
    /// The env's exact cells where it has them (GridWorld), else a SimHash of the observation.
    Auto,
    /// The env's exact cells (an error for envs without them).
    Cells,
    /// A SimHash of the observation (Tang et al. 2017) with `simhash_bits` bits.
    Simhash,
}

/// MACE's settings (defaults: the official GridWorld run, `scripts/train_gridworld.sh` and
/// `src/config.py` of `SigmaBM/MACE`). The discount of z is PPO's γ, as in MACE.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct MaceConfig {
    /// Weight of the agent's own next novelty (`self_coef`).
    pub self_coef: f64,
    /// Weight of the other agents' next novelty (`other_coef`).
    pub other_coef: f64,
    /// Weight of the hindsight term λ (`ir_coef`).
    pub ir_coef: f64,
    /// Novelty u = max(N, 1)^(−count_pow).
    pub count_pow: f64,
    /// Quantile bins of the discretised novelty (`discrete_nbins`).
    pub novelty_bins: usize,
    /// EMA weight of the old bin bounds (`discrete_momentum`).
    pub bin_momentum: f64,
    /// Discount of the discretised novelty's return z_h (`hdd_gamma`).
    pub hindsight_gamma: f64,
    /// Rollouts in the count tables' sliding window (`hdd_count_window`).
    pub window: usize,
    /// Bins of z_h in the tables' key (`hdd_ret_nbins`), the last open-ended.
    pub z_bins: usize,
    /// Upper edge of the z_h bins (`hdd_ret_ub`).
    pub z_max: f64,
    /// What a visit counts.
    pub keys: KeySource,
    /// SimHash code length (when the keys are hashed). 16 by default: on 3m/CBC
    /// (`evagen train --env 3m/CBC --algo mappo --set bonus=mace --set mace.simhash_bits=B
    /// --steps 64000`, seed 0, commit fffaeb2; train.csv's last row) 32 bits made 11,424 codes
    /// for 3 agents, nearly every observation new (novelty reward 5.3 per step of at most 6),
    /// 16 bits 1,275 (2.1 per step, falling), 8 bits 184 (0.6).
    pub simhash_bits: usize,
}

impl Default for MaceConfig {
    fn default() -> Self {
        MaceConfig {
            self_coef: 10.0,
            other_coef: 10.0,
            ir_coef: 0.1,
            count_pow: 0.5,
            novelty_bins: 5,
            bin_momentum: 0.9,
            hindsight_gamma: 0.99,
            window: 10,
            z_bins: 30,
            z_max: 90.0,
            keys: KeySource::Auto,
            simhash_bits: 16,
        }
    }
}

impl MaceConfig {
    /// Checks every range; the error names the key.
    pub fn validate(&self) -> Result<(), Error> {
        fn bad(key: &str, value: impl ToString, reason: &str) -> Error {
            Error::InvalidValue { key: key.into(), value: value.to_string(), reason: reason.into() }
        }
        let finite_non_negative = [
            ("mace.self_coef", self.self_coef),
            ("mace.other_coef", self.other_coef),
            ("mace.ir_coef", self.ir_coef),
            ("mace.count_pow", self.count_pow),
        ];
        for (key, v) in finite_non_negative {
            if !(v >= 0.0 && v.is_finite()) {
                return Err(bad(key, v, "must be a non-negative number"));
            }
        }
        for (key, v) in
            [("mace.bin_momentum", self.bin_momentum), ("mace.hindsight_gamma", self.hindsight_gamma)]
        {
            if !(0.0..=1.0).contains(&v) {
                return Err(bad(key, v, "must be in [0, 1]"));
            }
        }
        if !(self.z_max > 0.0 && self.z_max.is_finite()) {
            return Err(bad("mace.z_max", self.z_max, "must be a positive number"));
        }
        let ranges = [
            ("mace.novelty_bins", self.novelty_bins, 2, 1000),
            ("mace.window", self.window, 1, 1000),
            ("mace.z_bins", self.z_bins, 1, 255),
            ("mace.simhash_bits", self.simhash_bits, 1, simhash::MAX_BITS),
        ];
        for (key, v, lo, hi) in ranges {
            if !(lo..=hi).contains(&v) {
                return Err(bad(key, v, &format!("must be in {lo}..={hi}")));
            }
        }
        Ok(())
    }
}
