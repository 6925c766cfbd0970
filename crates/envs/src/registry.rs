//! Builds any registered environment from its name, e.g. `pass/GUD`, `3m/FULL` or
//! `urban/base`: the only module that knows every suite.

use crate::env::{EnvError, EnvSpec, MultiAgentEnv};
use crate::{combat, gridworld, uavmec};

/// Options of an environment that its registry name leaves open (a run config's tables of the
/// same names); suites ignore the options of other suites.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, serde::Serialize, serde::Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct EnvOptions {
    /// Combat's rules and scripted policy.
    pub combat: combat::CombatOptions,
}

impl EnvOptions {
    /// The options that change how env `name` plays, where they differ from the defaults (e.g.
    /// `enemy_ai=attack_move` for a combat env; `None` under the defaults or when its suite has none).
    pub fn label_for(&self, name: &str) -> Option<String> {
        combat::handles(name).then(|| self.combat.rules_label()).flatten()
    }
}

/// A suite's constructor: `None` when the name is not one of the suite's.
type Build = fn(&str, &EnvOptions) -> Option<Result<Box<dyn MultiAgentEnv>, EnvError>>;

/// One suite of environments: its preset names and a constructor by name.
struct Suite {
    names: fn() -> Vec<String>,
    build: Build,
}

/// Every suite the registry knows.
const SUITES: &[Suite] = &[
    Suite { names: gridworld::preset_names, build: |name, _| gridworld::build(name) },
    Suite { names: combat::preset_names, build: |name, options| combat::build(name, &options.combat) },
    Suite { names: uavmec::preset_names, build: |name, _| uavmec::build(name) },
];

/// A registered environment and its spec.
#[derive(Debug, Clone, serde::Serialize)]
pub struct EnvInfo {
    /// Buffer sizes and limits (its `name` is the registry name).
    #[serde(flatten)]
    pub spec: EnvSpec,
    /// Names of the suite-specific episode metrics.
    pub metrics: Vec<&'static str>,
}

/// Every registered environment name, suite by suite.
pub fn names() -> Vec<String> {
    SUITES.iter().flat_map(|s| (s.names)()).collect()
}

/// Builds the environment registered as `name` with the default options.
pub fn make_env(name: &str) -> Result<Box<dyn MultiAgentEnv>, EnvError> {
    make_env_with(name, &EnvOptions::default())
}

/// Builds the environment registered as `name` with `options`.
pub fn make_env_with(name: &str, options: &EnvOptions) -> Result<Box<dyn MultiAgentEnv>, EnvError> {
    SUITES.iter().find_map(|s| (s.build)(name, options)).unwrap_or_else(|| Err(unknown(name)))
}

/// Every registered environment with its spec.
pub fn list() -> Vec<EnvInfo> {
    names()
        .iter()
        .map(|n| {
            let env = make_env(n).expect("registered presets build");
            EnvInfo { spec: env.spec().clone(), metrics: env.metric_names().to_vec() }
        })
        .collect()
}

fn unknown(name: &str) -> EnvError {
    let valid = names();
    let lower = name.to_ascii_lowercase();
    let suggestion = valid
        .iter()
        .map(|v| (strsim::levenshtein(&lower, &v.to_ascii_lowercase()), v))
        .min_by_key(|(d, _)| *d)
        .filter(|(d, _)| *d <= name.len().max(3) / 2)
        .map(|(_, v)| v.clone());
    EnvError::UnknownEnv { name: name.to_string(), suggestion, valid }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn options_label_only_the_suite_they_belong_to() {
        let smaclite = combat::CombatOptions { enemy_ai: combat::EnemyAi::AttackMove, ..Default::default() };
        let options = EnvOptions { combat: smaclite };
        assert_eq!(options.label_for("3m/CBC").as_deref(), Some("enemy_ai=attack_move"));
        assert_eq!(options.label_for("maps/mine.json/CBC").as_deref(), Some("enemy_ai=attack_move"));
        assert_eq!(options.label_for("pass/CRB"), None, "combat rules do not change a GridWorld");
        assert_eq!(EnvOptions::default().label_for("3m/CBC"), None);
    }

    #[test]
    fn unknown_name_lists_valid_ones_and_suggests_nearest() {
        let err = make_env("pass/GDU").err().expect("unknown env must fail");
        let msg = err.to_string();
        assert!(msg.contains("pass/GUD"), "{msg}");
        assert!(msg.contains("secretroom/TCB"), "{msg}");
        match err {
            EnvError::UnknownEnv { suggestion, .. } => {
                assert_eq!(suggestion.as_deref(), Some("pass/GUD"))
            }
            other => panic!("wrong error {other}"),
        }
    }

    #[test]
    fn every_name_builds_with_its_own_name() {
        for info in list() {
            assert_eq!(make_env(&info.spec.name).unwrap().spec().name, info.spec.name);
        }
    }
}
