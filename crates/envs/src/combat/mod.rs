//! SMAC-style combat without StarCraft II: SMAClite's rules tick for tick, its units and maps,
//! with the EVA-Gen paper's stressors on top.
//!
//! The battle is SMAClite's (uoe-agents/smaclite at `0d6abbe`, numpy ORCA;
//! `research/smaclite.md`), reproduced bit for bit: a test replays SMAClite's own recorded
//! episodes from reset on their seeds and actions and matches every tick (positions and
//! velocities in numpy's float32/float64 arithmetic, hp, shields, cooldowns, energy, targets,
//! deaths) and every step's observation, state, mask, reward and termination ([`replay`]).
//! One tick runs, in SMAClite's order, [`targeting`] (commands, enemy target picking),
//! [`orca`] (collision avoidance, with [`walls`] for the terrain), the shuffle of SMAClite's
//! PCG64 stream ([`rng`]) and each unit's game step ([`damage`]), over the [`world`]'s units.
//! Units and maps are data in SMAClite's JSON formats ([`unit_type`], [`map`], [`terrain`]):
//! SMAClite's nine units and twelve maps and the paper's 2m_vs_1z, 3m and 8m are built in, and
//! a user's map file loads by path.
//!
//! Registry names are `<map>/<preset>`: a built-in map ([`map::MapInfo::built_in_names`]) or a
//! path to a map file ending in `.json`, and a preset of the paper's Table 2 (CBC, OCC-L, NOI-L,
//! DEC-L, DPD, FULL: the sparse reward with occlusion σ, noise D and decoys C, [`stressors`]) or
//! `dense` (SMAClite's own reward, no stressors). Episodes are truncated at SMAC's step limit
//! (SMAClite has none).
//!
//! Where this departs from SMAClite, each by name:
//! - [`EnemyAi::Retarget`] on 2m_vs_1z under the default [`EnemyAi::Auto`] (SMAClite's enemy
//!   cannot be kited there, SMAC's can; [`EnemyAi`]);
//! - the paper's stressors and its sparse reward (off in `dense`);
//! - SMAC's step limits;
//! - `reset` clears the last actions in the state (SMAClite keeps the previous episode's, so a
//!   reused env's first state would depend on the episode before; replaying an episode from its
//!   seed needs it cleared);
//! - where SMAClite would crash (a fraction over a zero maximum, a colossus beam with nobody
//!   near its target) this writes 0 or hits nobody;
//! - above 80 units on one plane SMAClite's KD-tree returns neighbours in tree order, this in
//!   id order ([`neighbours`]); no built-in map comes near.

pub mod damage;
pub mod encode;
mod env;
pub mod json;
pub mod map;
pub mod neighbours;
pub mod num;
pub mod orca;
mod render;
pub mod replay;
pub mod rng;
mod scripted;
pub mod stressors;
pub mod targeting;
pub mod terrain;
pub mod unit_type;
pub mod walls;
pub mod world;

pub use encode::{
    ATTACK_0, DIRECTIONS, Layout, MOVE_AMOUNT, MOVE_NORTH, NOOP, SHOOT_RANGE, SIGHT_RANGE, STOP,
};
pub use env::{CombatEnv, METRICS};
pub use map::{Faction, MapInfo};
pub use scripted::Script;
pub use stressors::Perception;
pub use world::{STEP_MUL, TICK, TICKS_PER_SECOND, Unit, World};

use std::path::Path;

use crate::env::{EnvError, MultiAgentEnv};

/// Reward paid on a win in sparse mode (MACE: `reward_win = 200`, unscaled).
pub const SPARSE_WIN_REWARD: f32 = 200.0;
/// Default total reward of destroying every decoy, as a share of the win reward.
pub const DEFAULT_DECOY_SHARE: f32 = 0.1;
/// Most decoys a configuration may ask for.
pub const MAX_DECOYS: usize = 32;
/// Name of the dense-reward preset of every map.
pub const DENSE_PRESET: &str = "dense";

/// How units keep out of each other (`combat.collisions`).
///
/// Only SMAClite's ORCA is simulated. The suite's first rule, `push` (overlaps pushed apart
/// after moving, SMAX's), and the in-between ORCA variant with look-ahead and a separation pass
/// were removed with issue 29: under SMAClite's tick they would no longer reproduce the
/// trajectories they were kept for, and SMAClite needs neither. `push` is still read, so that
/// the configs of runs made under it parse and are told apart; it builds no env.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Collisions {
    /// SMAClite's ORCA: standing units are never moved, walls are obstacle lines.
    #[default]
    Orca,
    /// The suite's first rule, removed (only old runs' configs hold it).
    Push,
}

/// Which version of the combat rules a run was made under (`combat.rules`): a run's config
/// names it so that runs of rules this build no longer simulates are never taken for runs of
/// today's. A run's config without the key is from before SMAClite's rules (the reader of run
/// configs says so; options given without it mean today's rules).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Rules {
    /// SMAClite's rules tick for tick (issue 29; `research/smaclite.md`).
    #[default]
    Smaclite,
    /// This suite's rules before issue 29 (its first rules and its first ORCA): only read from
    /// old runs' configs, never simulated by this build.
    BeforeSmaclite,
}

impl Rules {
    /// The config spelling.
    pub fn name(self) -> &'static str {
        match self {
            Rules::Smaclite => "smaclite",
            Rules::BeforeSmaclite => "before_smaclite",
        }
    }
}

/// How the scripted enemy picks its targets (`combat.enemy_ai`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum EnemyAi {
    /// [`EnemyAi::Retarget`] on 2m_vs_1z, [`EnemyAi::AttackMove`] everywhere else. Under
    /// SMAClite's rule a zealot chasing a marine that runs off (out of its 0.975 reach) drops it
    /// only to take the nearest marine within its scan range of 5.375 again, which is still the
    /// runner (both move at 3.15), while the marine shooting it stands at its 5.875 reach, out
    /// of scan range: the zealot never turns, so kiting cannot win. SMAC's 2m_vs_1z is won by
    /// exactly that alternation, as SC2's zealot turns on its attacker; the paper's 2m_vs_1z
    /// results assume it.
    #[default]
    Auto,
    /// SMAClite's attack-move.
    AttackMove,
    /// This suite's first rule (not SMAClite's): stick to a target while it is in sight, turn
    /// on an attacker after 1 s of chasing ([`targeting`]).
    Retarget,
}

impl Collisions {
    /// Its name in a config (`combat.collisions`).
    pub fn name(self) -> &'static str {
        match self {
            Collisions::Orca => "orca",
            Collisions::Push => "push",
        }
    }
}

impl EnemyAi {
    /// Its name in a config (`combat.enemy_ai`).
    pub fn name(self) -> &'static str {
        match self {
            EnemyAi::Auto => "auto",
            EnemyAi::AttackMove => "attack_move",
            EnemyAi::Retarget => "retarget",
        }
    }

    /// The rule played on the map named `map` ([`EnemyAi::Auto`] resolved).
    pub fn on(self, map: &str) -> EnemyAi {
        match self {
            EnemyAi::Auto if map == "2m_vs_1z" => EnemyAi::Retarget,
            EnemyAi::Auto => EnemyAi::AttackMove,
            rule => rule,
        }
    }
}

/// The options of a combat env that its registry name leaves open: a run's `[combat]` table.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, serde::Serialize, serde::Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct CombatOptions {
    /// The version of the rules.
    pub rules: Rules,
    /// Collision model.
    pub collisions: Collisions,
    /// Enemy targeting.
    pub enemy_ai: EnemyAi,
    /// The policy of [`MultiAgentEnv::scripted_actions`] (rendering, `evagen baseline`).
    pub script: Script,
}

impl CombatOptions {
    /// The rules where they differ from the defaults, e.g. `enemy_ai=attack_move` (`None`
    /// under the defaults); the scripted policy is left out, as it plays no part in a run's
    /// training or evaluation.
    pub fn rules_label(&self) -> Option<String> {
        let default = CombatOptions::default();
        let mut parts = Vec::new();
        if self.rules != default.rules {
            parts.push(format!("rules={}", self.rules.name()));
        }
        if self.collisions != default.collisions {
            parts.push(format!("collisions={}", self.collisions.name()));
        }
        if self.enemy_ai != default.enemy_ai {
            parts.push(format!("enemy_ai={}", self.enemy_ai.name()));
        }
        (!parts.is_empty()).then(|| parts.join(", "))
    }

    /// Refuses rules this build does not simulate: runs made under them can be read
    /// (reports, tables), not resumed or evaluated.
    pub fn check_simulated(&self) -> Result<(), EnvError> {
        if self.rules == Rules::BeforeSmaclite || self.collisions == Collisions::Push {
            return Err(EnvError::InvalidConfig(format!(
                "combat rules `{}` are not simulated by this build (SMAClite's rules replaced them in issue 29): \
                 use an evagen built before that change to resume or evaluate runs made under them",
                self.rules_label().unwrap_or_default()
            )));
        }
        Ok(())
    }
}

/// How the team reward is computed.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum RewardMode {
    /// 0 on every step, `win` on the step the battle is won (MACE's sparse SMAC).
    Sparse {
        /// Reward of a win.
        win: f32,
    },
    /// SMAClite's: damage (shield and hp) to enemies, +10 per kill, +200 on a win, over
    /// `max_reward / 20`, so a perfect episode sums to 20 (hp regeneration and resurrections
    /// can push it past).
    Dense,
}

/// Options of one combat environment.
#[derive(Debug, Clone, PartialEq)]
pub struct CombatConfig {
    /// The map.
    pub map: MapInfo,
    /// Reward mode.
    pub reward: RewardMode,
    /// Occlusion σ: probability that a seen observation row is dropped.
    pub occlusion: f32,
    /// Noise D: std of the Gaussian noise on continuous observed features.
    pub noise: f32,
    /// Decoys C.
    pub decoys: usize,
    /// Step limit after which an episode is truncated (the map's, SMAC's by default).
    pub episode_limit: usize,
    /// Total decoy reward (every decoy destroyed) as a share of the win reward; below 1.
    pub decoy_share: f32,
    /// Enemy targeting and the scripted policy.
    pub options: CombatOptions,
}

/// The Table 2 presets: (name, occlusion σ, noise D, decoys C).
const PRESETS: [(&str, f32, f32, usize); 6] = [
    ("CBC", 0.0, 0.0, 0),
    ("OCC-L", 0.1, 0.0, 0),
    ("NOI-L", 0.0, 0.1, 0),
    ("DEC-L", 0.0, 0.0, 10),
    ("DPD", 0.1, 0.1, 0),
    ("FULL", 0.3, 0.1, 10),
];

impl CombatConfig {
    /// `map` with SMAClite's dense reward and no stressors: SMAClite itself (with
    /// [`EnemyAi::AttackMove`]).
    pub fn smaclite(map: MapInfo) -> Self {
        CombatConfig {
            episode_limit: map.episode_limit,
            map,
            reward: RewardMode::Dense,
            occlusion: 0.0,
            noise: 0.0,
            decoys: 0,
            decoy_share: DEFAULT_DECOY_SHARE,
            options: CombatOptions { enemy_ai: EnemyAi::AttackMove, ..CombatOptions::default() },
        }
    }

    /// The preset `name` of `map`: a Table 2 row or [`DENSE_PRESET`], with the default options.
    pub fn preset(map: MapInfo, name: &str) -> Option<Self> {
        let base = CombatConfig { options: CombatOptions::default(), ..Self::smaclite(map) };
        if name == DENSE_PRESET {
            return Some(base);
        }
        let &(_, occlusion, noise, decoys) = PRESETS.iter().find(|p| p.0 == name)?;
        Some(CombatConfig {
            reward: RewardMode::Sparse { win: SPARSE_WIN_REWARD },
            occlusion,
            noise,
            decoys,
            ..base
        })
    }

    /// The same battle with every stressor off: SMAClite's dense reward, no occlusion, noise or
    /// decoys.
    pub fn without_stressors(&self) -> Self {
        CombatConfig { reward: RewardMode::Dense, occlusion: 0.0, noise: 0.0, decoys: 0, ..self.clone() }
    }

    /// Checks every option; `name` labels the error.
    pub fn validate(&self, name: &str) -> Result<(), EnvError> {
        let fail = |what: String| Err(EnvError::InvalidConfig(format!("{name}: {what}")));
        if !(0.0..=1.0).contains(&self.occlusion) {
            return fail(format!("occlusion σ must lie in [0, 1], got {}", self.occlusion));
        }
        if !(self.noise >= 0.0 && self.noise.is_finite()) {
            return fail(format!("noise D must be finite and >= 0, got {}", self.noise));
        }
        if self.episode_limit == 0 {
            return fail("the episode limit must be at least 1 step".to_string());
        }
        if self.decoys > MAX_DECOYS {
            return fail(format!("at most {MAX_DECOYS} decoys, got {}", self.decoys));
        }
        if !(0.0..1.0).contains(&self.decoy_share) {
            return fail(format!(
                "the decoys' total reward share must lie in [0, 1) so it stays below a win, got {}",
                self.decoy_share
            ));
        }
        if let RewardMode::Sparse { win } = self.reward
            && !(win > 0.0 && win.is_finite())
        {
            return fail(format!("the win reward must be finite and > 0, got {win}"));
        }
        Ok(())
    }
}

/// The preset names of every map: the Table 2 rows, then [`DENSE_PRESET`].
pub fn presets() -> impl Iterator<Item = &'static str> + Clone {
    PRESETS.iter().map(|p| p.0).chain([DENSE_PRESET])
}

/// Every combat registry name: each built-in map with each preset.
pub fn preset_names() -> Vec<String> {
    MapInfo::built_in_names().flat_map(|m| presets().map(move |p| format!("{m}/{p}"))).collect()
}

/// Whether `name` is a combat name: `<built-in map>/<preset>` or `<path>.json/<preset>`.
pub fn handles(name: &str) -> bool {
    name.rsplit_once('/')
        .is_some_and(|(map, _)| map.ends_with(".json") || MapInfo::built_in_names().any(|m| m == map))
}

/// Builds the combat env registered as `name` with `options`, or `None` if the name is not a
/// combat one (a map file that does not load, or an unknown preset of one, is an error).
pub fn build(name: &str, options: &CombatOptions) -> Option<Result<Box<dyn MultiAgentEnv>, EnvError>> {
    let (map_name, preset) = name.rsplit_once('/')?;
    let from_file = map_name.ends_with(".json");
    let map = if from_file {
        match MapInfo::from_file(Path::new(map_name)) {
            Ok(m) => m,
            Err(e) => return Some(Err(e)),
        }
    } else {
        MapInfo::built_in(map_name)?
    };
    if let Err(e) = options.check_simulated() {
        return Some(Err(e));
    }
    match CombatConfig::preset(map, preset) {
        Some(config) => {
            let config = CombatConfig { options: *options, ..config };
            Some(CombatEnv::new(name, config).map(|e| Box::new(e) as Box<dyn MultiAgentEnv>))
        }
        None if from_file => {
            let valid: Vec<&str> = presets().collect();
            Some(Err(EnvError::InvalidConfig(format!(
                "{name}: unknown preset `{preset}`; valid: {}",
                valid.join(", ")
            ))))
        }
        None => None,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn rules_label_names_only_the_rules_that_differ_from_the_defaults() {
        assert_eq!(serde_json::to_value(Collisions::Orca).unwrap(), "orca");
        for e in [EnemyAi::Auto, EnemyAi::AttackMove, EnemyAi::Retarget] {
            assert_eq!(serde_json::to_value(e).unwrap(), e.name(), "{e:?}");
        }
        assert_eq!(CombatOptions::default().rules_label(), None);
        let scripted = CombatOptions { script: Script::StandStill, ..CombatOptions::default() };
        assert_eq!(scripted.rules_label(), None, "the scripted policy is no rule");
        let smaclite = CombatOptions { enemy_ai: EnemyAi::AttackMove, ..scripted };
        assert_eq!(smaclite.rules_label().as_deref(), Some("enemy_ai=attack_move"));
        let old: CombatOptions = serde_json::from_str(
            r#"{"rules": "before_smaclite", "collisions": "push", "enemy_ai": "retarget"}"#,
        )
        .unwrap();
        assert_eq!(
            old.rules_label().as_deref(),
            Some("rules=before_smaclite, collisions=push, enemy_ai=retarget")
        );
        let e = old.check_simulated().unwrap_err().to_string();
        assert!(e.contains("not simulated by this build") && e.contains("rules=before_smaclite"), "{e}");
        let e = build("3m/CBC", &CombatOptions { rules: Rules::Smaclite, ..old })
            .unwrap()
            .err()
            .unwrap()
            .to_string();
        assert!(e.contains("collisions=push"), "push builds no env: {e}");
        assert!(CombatOptions::default().check_simulated().is_ok());
        assert_eq!(EnemyAi::Auto.on("2m_vs_1z"), EnemyAi::Retarget);
        assert_eq!(EnemyAi::Auto.on("3m"), EnemyAi::AttackMove);
    }

    #[test]
    fn presets_carry_table_2_values() {
        let map = || MapInfo::built_in("8m").unwrap();
        let full = CombatConfig::preset(map(), "FULL").unwrap();
        assert_eq!((full.occlusion, full.noise, full.decoys), (0.3, 0.1, 10));
        let dpd = CombatConfig::preset(map(), "DPD").unwrap();
        assert_eq!((dpd.occlusion, dpd.noise, dpd.decoys), (0.1, 0.1, 0));
        assert_eq!(CombatConfig::preset(map(), "dense").unwrap().reward, RewardMode::Dense);
        assert_eq!(CombatConfig::preset(map(), "CBC").unwrap().reward, RewardMode::Sparse { win: 200.0 });
        assert!(CombatConfig::preset(map(), "GUD").is_none());
        assert_eq!(preset_names().len(), 15 * 7);
        assert!(preset_names().contains(&"2m_vs_1z/OCC-L".to_string()));
        assert!(preset_names().contains(&"MMM2/dense".to_string()));
        assert!(
            handles("3m/CBC") && handles("my/maps/x.json/FULL") && !handles("pass/CRB") && !handles("3m")
        );
    }

    #[test]
    fn invalid_options_are_errors_that_name_them() {
        let base = CombatConfig::preset(MapInfo::built_in("3m").unwrap(), "CBC").unwrap();
        let bad = [
            CombatConfig { occlusion: 1.5, ..base.clone() },
            CombatConfig { noise: f32::NAN, ..base.clone() },
            CombatConfig { decoys: MAX_DECOYS + 1, ..base.clone() },
            CombatConfig { episode_limit: 0, ..base.clone() },
            CombatConfig { decoy_share: 1.0, ..base.clone() },
            CombatConfig { reward: RewardMode::Sparse { win: 0.0 }, ..base.clone() },
        ];
        for (config, word) in bad.into_iter().zip(["occlusion", "noise", "decoys", "limit", "share", "win"]) {
            let err = CombatEnv::new("3m/x", config).expect_err("must fail");
            assert!(err.to_string().contains(word) && err.to_string().contains("3m/x"), "{err}");
        }
        assert!(base.validate("3m/CBC").is_ok());
    }
}
