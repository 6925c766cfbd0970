//! Experiment configuration: TOML with unknown keys rejected, `key=value` overrides and
//! validation that names the offending key.
//!
//! Layering: [`Config::default`] (the same values as `configs/ppo.toml`) ← config files in
//! order ← `--set` overrides, each checked against the schema before deserialising.

use std::path::PathBuf;

use serde::{Deserialize, Serialize};
use toml::Value;

mod layering;
mod reads;
mod validate;

use layering::{culprit, leaf_keys, lookup, parse_override_value, set_key, table};

use crate::bonus::{BonusKind, MaceConfig};
use crate::cmimc::CmimcConfig;
use crate::envs::EnvOptions;
use crate::envs::combat::CombatOptions;
use crate::error::Error;
use crate::eva::config::EvaConfig;
use crate::explaboff::ExplabOffConfig;
use crate::nn::NetConfig;
use crate::ppo::loss::ValueLoss;
use crate::recipe::Recipe;

/// How evaluation episodes choose actions.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum EvalPolicy {
    /// The most probable action (MAPPO's and MACE's evaluation).
    Greedy,
    /// An action sampled from the policy, from a fixed per-evaluation random stream (for
    /// policies that randomise on purpose, such as EVA-Gen acting on sampled beliefs).
    Sample,
}

impl EvalPolicy {
    /// The config spelling.
    pub fn name(self) -> &'static str {
        match self {
            EvalPolicy::Greedy => "greedy",
            EvalPolicy::Sample => "sample",
        }
    }
}

/// PPO hyperparameters (defaults: MAPPO, docs/specs.md §4.1).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct PpoConfig {
    /// Adam learning rate (actor and critic).
    pub lr: f64,
    /// Adam ε.
    pub adam_eps: f64,
    /// Discount γ.
    pub gamma: f64,
    /// GAE λ.
    pub gae_lambda: f64,
    /// Ratio clip ε (also the value clip range).
    pub clip: f64,
    /// Passes over each rollout.
    pub epochs: usize,
    /// Minibatches per pass.
    pub minibatches: usize,
    /// Entropy bonus weight.
    pub entropy_coef: f64,
    /// Value-loss weight.
    pub value_coef: f64,
    /// Value error loss.
    pub value_loss: ValueLoss,
    /// Huber threshold.
    pub huber_delta: f64,
    /// Clip value updates to ±`clip` around the old prediction.
    pub value_clip: bool,
    /// Global gradient-norm limit.
    pub max_grad_norm: f64,
    /// Running normalisation of value targets.
    pub value_norm: bool,
    /// EMA weight of the value normaliser.
    pub value_norm_beta: f64,
    /// Normalise advantages over each rollout.
    pub advantage_norm: bool,
}

impl Default for PpoConfig {
    fn default() -> Self {
        PpoConfig {
            lr: 5e-4,
            adam_eps: 1e-5,
            gamma: 0.99,
            gae_lambda: 0.95,
            clip: 0.2,
            epochs: 15,
            minibatches: 1,
            entropy_coef: 0.01,
            value_coef: 1.0,
            value_loss: ValueLoss::Huber,
            huber_delta: 10.0,
            value_clip: true,
            max_grad_norm: 10.0,
            value_norm: true,
            value_norm_beta: 0.99999,
            advantage_norm: true,
        }
    }
}

/// The most worker threads a run may ask for (each is an OS thread of the backend's pool and a
/// piece of every fused minibatch).
pub const MAX_THREADS: usize = 256;

/// Keys a run may change when it resumes: its budget, how it evaluates, what it keeps.
pub const RESUME_KEYS: [&str; 3] = ["steps", "eval_policy", "keep_checkpoints"];

/// Keys an evaluation of a trained run may change besides [`RESUME_KEYS`]: how EVA-Gen perceives
/// (its belief summary, DDIM steps K', the channel's losses, noise and bandwidth). None of them
/// shapes a trained network.
pub const EVAL_KEYS: [&str; 6] =
    ["eva.ddim_steps", "eva.belief", "eva.drop_prob", "eva.noise_std", "eva.bandwidth_bits", "eva.msg_bits"];

/// One experiment.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Config {
    /// Algorithm (a [`crate::recipe::RECIPES`] name).
    pub algo: String,
    /// The run's name for its method (its run directory, summary, report rows and table
    /// columns); empty: derived from the algorithm ([`Config::label`]). A sweep names two
    /// settings of one algorithm apart with it.
    pub label: String,
    /// Environment registry name, e.g. `pass/CRB`.
    pub env: String,
    /// Run seed: every random stream derives from it.
    pub seed: u64,
    /// Total env steps (one step of one env counts 1).
    pub steps: u64,
    /// Parallel training envs E.
    pub n_envs: usize,
    /// Steps per env per rollout T.
    pub rollout_len: usize,
    /// Evaluation every this many env steps.
    pub eval_interval: u64,
    /// Episodes per evaluation.
    pub eval_episodes: usize,
    /// How evaluation acts.
    pub eval_policy: EvalPolicy,
    /// Checkpoint (and env re-seeding) every this many env steps.
    pub checkpoint_interval: u64,
    /// Checkpoints kept in a run directory, the newest ones (0: all).
    pub keep_checkpoints: usize,
    /// Worker threads of the tensor backend and of the fused learner (a minibatch is split
    /// into this many pieces; results depend on it).
    pub threads: usize,
    /// Hand-fused CPU kernels for the plain actor-critic's acting and PPO update
    /// ([`crate::nn::fused`]); `false` runs burn's autodiff, the reference path. Only the
    /// `flex` device uses them; EVA-Gen's latent critic always runs on burn.
    pub fused: bool,
    /// Tensor device: `flex` (CPU), or `cuda` / `wgpu` when built with that feature.
    pub device: String,
    /// PPO hyperparameters.
    pub ppo: PpoConfig,
    /// Network shape.
    pub network: NetConfig,
    /// An exploration bonus added to the recipe's (`mace` on `mappo` runs as `mappo+mace`).
    pub bonus: BonusKind,
    /// EVA-Gen hyperparameters (read by the `eva-gen*` recipes only).
    pub eva: EvaConfig,
    /// MACE's bonus settings (read when the run has MACE's bonus).
    pub mace: MaceConfig,
    /// CMiMC's settings (read by the `cmimc` recipe; its messages use `[eva]`'s channel keys).
    pub cmimc: CmimcConfig,
    /// ExplabOff's settings (read by the `explaboff` recipe).
    pub explaboff: ExplabOffConfig,
    /// Combat's rules (collisions, enemy targeting) and scripted policy (read by combat envs).
    pub combat: CombatOptions,
}

impl Default for Config {
    fn default() -> Self {
        Config {
            algo: "mappo".into(),
            label: String::new(),
            env: "pass/CRB".into(),
            seed: 0,
            steps: 2_000_000,
            n_envs: 32,
            rollout_len: 100,
            eval_interval: 100_000,
            eval_episodes: 32,
            eval_policy: EvalPolicy::Greedy,
            checkpoint_interval: 500_000,
            keep_checkpoints: 0,
            threads: 1,
            fused: true,
            device: "flex".into(),
            ppo: PpoConfig::default(),
            network: NetConfig::default(),
            bonus: BonusKind::None,
            eva: EvaConfig::default(),
            mace: MaceConfig::default(),
            cmimc: CmimcConfig::default(),
            explaboff: ExplabOffConfig::default(),
            combat: CombatOptions::default(),
        }
    }
}

impl Config {
    /// Resolves a config from the defaults, TOML files applied in order (a later file's keys
    /// override an earlier one's) and `key=value` overrides, then validates it.
    pub fn resolve(files: &[PathBuf], overrides: &[String]) -> Result<Config, Error> {
        Config::default().merged(files, overrides)
    }

    /// This config with `key=value` overrides applied, validated.
    pub fn with_overrides(&self, overrides: &[String]) -> Result<Config, Error> {
        self.merged(&[], overrides)
    }

    /// `self` with the files' keys, then the overrides, applied; validated.
    fn merged(&self, files: &[PathBuf], overrides: &[String]) -> Result<Config, Error> {
        let defaults = table(&Config::default());
        let mut table = table(self);
        for path in files {
            let text = std::fs::read_to_string(path).map_err(Error::io("reading", path))?;
            let in_file = |e: Error| Error::InFile { path: path.clone(), error: Box::new(e) };
            let user: toml::Table = text.parse().map_err(|e: toml::de::Error| Error::Parse {
                origin: format!("config file {}", path.display()),
                message: e.to_string(),
            })?;
            for (k, v) in user {
                set_key(&mut table, &defaults, &k, v).map_err(in_file)?;
            }
        }
        for o in overrides {
            let (key, value) = o.split_once('=').ok_or_else(|| Error::InvalidValue {
                key: o.clone(),
                value: String::new(),
                reason: "an override must be key=value".into(),
            })?;
            set_key(&mut table, &defaults, key.trim(), parse_override_value(value.trim()))?;
        }
        let config: Config = match Value::Table(table.clone()).try_into() {
            Ok(c) => c,
            Err(e) => {
                return Err(culprit(&table, &defaults)
                    .unwrap_or(Error::Parse { origin: "the config".into(), message: e.to_string() }));
            }
        };
        config.validate()?;
        config.check_read(self)?;
        Ok(config)
    }

    /// Parses a complete resolved config (a run's `config.toml`) and validates its values; the
    /// env is not built, so that a run of an env this build no longer simulates (combat rules
    /// before SMAClite's) can still be read, compared and reported.
    ///
    /// A config without `combat.rules` was written before the key existed, when the combat
    /// rules were not yet SMAClite's: it reads as `before_smaclite`.
    pub fn from_toml(text: &str, origin: &str) -> Result<Config, Error> {
        let bad = |e: toml::de::Error| Error::Parse { origin: origin.to_string(), message: e.to_string() };
        let mut config: Config = toml::from_str(text).map_err(bad)?;
        let table: toml::Table = text.parse().map_err(bad)?;
        let versioned = table.get("combat").and_then(|c| c.get("rules")).is_some();
        if !versioned {
            config.combat.rules = crate::envs::combat::Rules::BeforeSmaclite;
        }
        config.validate_values()?;
        Ok(config)
    }

    /// The config as TOML.
    pub fn to_toml(&self) -> String {
        toml::to_string(self).expect("a config serialises to TOML")
    }

    /// The bonus the run adds: the recipe's own, else the `bonus` key's.
    pub fn bonus(&self) -> Result<BonusKind, Error> {
        let recipe = Recipe::by_name(&self.algo)?;
        Ok(if recipe.bonus == BonusKind::None { self.bonus } else { recipe.bonus })
    }

    /// The options of this run's environments beyond their registry name.
    pub fn env_options(&self) -> EnvOptions {
        EnvOptions { combat: self.combat }
    }

    /// The run's name for its method: the `label` key if set, else the algorithm, with `+mace`
    /// where the bonus is an extension of a recipe that has none of its own (e.g. `mappo+mace`).
    pub fn label(&self) -> String {
        if !self.label.is_empty() {
            return self.label.clone();
        }
        match Recipe::by_name(&self.algo).map(|r| r.bonus) {
            Ok(BonusKind::None) if self.bonus == BonusKind::Mace => format!("{}+mace", self.algo),
            _ => self.algo.clone(),
        }
    }

    /// The dotted keys whose values differ between `self` and `other`, as
    /// `key: <self's value> → <other's value>`, in key order.
    pub fn differences(&self, other: &Config) -> Vec<String> {
        self.differences_except(other, &[])
    }

    /// [`Self::differences`] leaving out the keys in `except`.
    pub fn differences_except(&self, other: &Config, except: &[&str]) -> Vec<String> {
        let (a, b) = (table(self), table(other));
        let mut keys = Vec::new();
        leaf_keys(&a, "", &mut keys);
        keys.into_iter()
            .filter(|k| !except.contains(&k.as_str()))
            .filter_map(|k| {
                let (x, y) = (lookup(&a, &k)?, lookup(&b, &k));
                (Some(x) != y)
                    .then(|| format!("{k}: {x} → {}", y.map_or("(absent)".into(), Value::to_string)))
            })
            .collect()
    }

    /// The value at dotted `key` (e.g. `ppo.lr`) as TOML text; empty for a key the config lacks.
    pub fn value_of(&self, key: &str) -> String {
        lookup(&table(self), key).map_or_else(String::new, Value::to_string)
    }

    /// Env steps per rollout: `n_envs × rollout_len`.
    pub fn batch_steps(&self) -> u64 {
        (self.n_envs * self.rollout_len) as u64
    }
}

#[cfg(test)]
mod tests {
    use std::path::Path;

    use super::*;

    fn resolve(sets: &[&str]) -> Result<Config, Error> {
        Config::resolve(&[], &sets.iter().map(|s| s.to_string()).collect::<Vec<_>>())
    }

    #[test]
    fn overrides_apply_with_types_and_round_trip() {
        let c =
            resolve(&["ppo.lr=1e-3", "network.gru=true", "env=pass/TCB", "ppo.clip=1", "seed=4"]).unwrap();
        assert_eq!(c.ppo.lr, 1e-3);
        assert!(c.network.gru);
        assert_eq!(c.env, "pass/TCB");
        assert_eq!(c.ppo.clip, 1.0);
        assert_eq!(Config::from_toml(&c.to_toml(), "test").unwrap(), c);
    }

    #[test]
    fn bad_input_names_the_key() {
        let msg = |sets: &[&str]| resolve(sets).unwrap_err().to_string();
        let m = msg(&["ppo.lrr=1"]);
        assert!(m.contains("`ppo.lrr`") && m.contains("`ppo.lr`"), "{m}");
        let m = msg(&["ppo.lr=-0.1"]);
        assert!(m.contains("ppo.lr") && m.contains("positive"), "{m}");
        let m = msg(&["steps=100"]);
        assert!(m.contains("steps") && m.contains("3200"), "{m}");
        let m = msg(&["algo=mapo"]);
        assert!(m.contains("`mapo`") && m.contains("did you mean `mappo`"), "{m}");
        let m = msg(&["env=pass/CRC"]);
        assert!(m.contains("pass/CRC") && m.contains("pass/CRB"), "{m}");
        let m = msg(&["ppo.epochs=many"]);
        assert!(m.contains("ppo.epochs") && m.contains("integer"), "{m}");
        let m = msg(&["device=tpu"]);
        assert!(m.contains("device") && m.contains("tpu"), "{m}");
        let m = msg(&["network.gru=true", "network.chunk_len=7"]);
        assert!(m.contains("network.chunk_len"), "{m}");
        let m = msg(&["threads=100000"]);
        assert!(m.contains("`threads`") && m.contains("256"), "{m}");
        let m = msg(&["algo=eva-gen", "eva.msg_bits=17"]);
        assert!(m.contains("`eva.msg_bits`") && m.contains("0..=16"), "{m}");
        // MAPPO's critic reads the global state, EVA-Gen's a latent: no trunk to share.
        for algo in ["mappo", "eva-gen", "cmimc"] {
            let m = msg(&[&format!("algo={algo}"), "network.shared_trunk=true"]);
            assert!(m.contains("network.shared_trunk") && m.contains(algo), "{m}");
        }
        let m = msg(&["algo=ippo", "network.shared_trunk=true", "network.shared_critic=false"]);
        assert!(m.contains("network.shared_critic must equal network.shared_actor"), "{m}");
        assert!(resolve(&["algo=ippo", "network.shared_trunk=true"]).is_ok());
    }

    #[test]
    fn differences_name_each_changed_key() {
        let a = Config::default();
        let b = resolve(&["ppo.lr=1e-3", "seed=7"]).unwrap();
        assert_eq!(a.differences(&b), vec!["ppo.lr: 0.0005 → 0.001".to_string(), "seed: 0 → 7".to_string()]);
        assert!(a.differences(&a).is_empty());
    }

    #[test]
    fn unknown_key_in_a_file_is_refused() {
        let dir = std::env::temp_dir().join(format!("evagen-config-test-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let path = dir.join("c.toml");
        std::fs::write(&path, "seed = 3\n[ppo]\nepochz = 4\n").unwrap();
        let m = Config::resolve(std::slice::from_ref(&path), &[]).unwrap_err().to_string();
        assert!(m.contains("`ppo.epochz`") && m.contains("`ppo.epochs`"), "{m}");
        std::fs::write(&path, "seed = 3\n[ppo]\nepochs = 4\n").unwrap();
        let c = Config::resolve(std::slice::from_ref(&path), &["seed=5".into()]).unwrap();
        assert_eq!((c.seed, c.ppo.epochs), (5, 4));
        // Files apply in order: the second one's keys win, the first one's others stay.
        let second = dir.join("d.toml");
        std::fs::write(&second, "[ppo]\nepochs = 7\nlr = 1e-3\n").unwrap();
        let c = Config::resolve(&[path.clone(), second], &[]).unwrap();
        assert_eq!((c.seed, c.ppo.epochs, c.ppo.lr), (3, 7, 1e-3));
        std::fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn shipped_defaults_file_matches_the_code() {
        let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../configs/ppo.toml");
        let text = std::fs::read_to_string(&path).unwrap();
        assert_eq!(Config::from_toml(&text, "configs/ppo.toml").unwrap(), Config::default());
    }

    #[test]
    fn shipped_eva_gen_file_is_the_eva_defaults() {
        let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../configs/eva_gen.toml");
        let c = Config::resolve(std::slice::from_ref(&path), &[]).unwrap();
        assert_eq!(c, Config { algo: "eva-gen".into(), ..Config::default() });
    }

    #[test]
    fn shipped_baseline_files_are_their_defaults() {
        for algo in ["cmimc", "explaboff"] {
            let path = Path::new(env!("CARGO_MANIFEST_DIR")).join(format!("../../configs/{algo}.toml"));
            let c = Config::resolve(std::slice::from_ref(&path), &[]).unwrap();
            assert_eq!(c, Config { algo: algo.into(), ..Config::default() }, "{algo}");
        }
        let m = Config::resolve(&[], &["algo=explaboff".into(), "explaboff.start=2000".into()]).unwrap_err();
        assert!(m.to_string().contains("explaboff.start"), "{m}");
        let m = Config::resolve(&[], &["algo=cmimc".into(), "eva.drop_prob=2".into()]).unwrap_err();
        assert!(m.to_string().contains("eva.drop_prob"), "{m}");
    }

    #[test]
    fn eva_keys_are_checked_for_eva_recipes() {
        let m = Config::resolve(&[], &["algo=eva-gen".into(), "eva.ddim_steps=0".into()]).unwrap_err();
        assert!(m.to_string().contains("eva.ddim_steps"), "{m}");
        let m = Config::resolve(&[], &["algo=eva-gen".into(), "network.gru=true".into()]).unwrap_err();
        assert!(m.to_string().contains("network.gru"), "{m}");
        let m = Config::resolve(&[], &["eva.bogus=1".into()]).unwrap_err();
        assert!(m.to_string().contains("eva.bogus"), "{m}");
    }
}
