//! SMAC-style combat: 2m_vs_1z, 3m and 8m without StarCraft II, with the paper's stressors.
//!
//! Like SMAClite and JaxMARL's SMAX, the battles are simulated here (docs/specs.md §2): a continuous
//! 32 × 32 map with the maps' pathable areas ([`Terrain`]), SMAC's unit statistics
//! ([`UnitKind::stats`]), [`STEP_MUL`] = 8 ticks of [`TICK`] = 1/16 s per agent step, SMAC's
//! scripted enemy (attack-move), and SMAC's agent interface: action ids and masks,
//! observation and state layouts ([`Layout`]).
//!
//! Group fights follow SMAClite's rules by default ([`CombatOptions`]): ORCA collision
//! avoidance, in which a firing unit holds its ground and others walk around it
//! ([`Collisions::Orca`]), and SMAClite's attack-move targeting ([`EnemyAi::AttackMove`]).
//! This suite's first rules stay available for comparison: overlapping units pushed apart
//! ([`Collisions::Push`]) and an enemy that sticks to its target ([`EnemyAi::Retarget`]).
//!
//! Rewards ([`RewardMode`]): the paper and MACE use the **sparse** reward, 0 on every step and
//! +200 on a win (MACE `StarCraft2_Env.py` with `--reward_sparse`); SMAC's scaled dense reward
//! is available too. A timeout truncates the episode (MACE marks it `bad_transition`).
//!
//! Stressors (the paper's Table 2; [`Perception`] and [`CombatConfig::decoys`]): occlusion σ,
//! noise D and decoys C. Registry names are `<map>/<preset>` with the presets CBC, OCC-L,
//! NOI-L, DEC-L, DPD and FULL, plus `<map>/dense` (no stressors, SMAC's dense reward).

mod ai;
mod encode;
mod env;
mod geom;
mod maps;
mod orca;
mod render;
mod scripted;
mod separation;
mod stressors;
mod units;
mod world;

pub use encode::{
    ATTACK_0, DIRECTIONS, Layout, MOVE_AMOUNT, MOVE_NORTH, NOOP, SHOOT_RANGE, SIGHT_RANGE, STOP,
};
pub use env::{CombatEnv, METRICS};
pub use geom::Vec2;
pub use maps::{AttackPoint, MAP_SIZE, MapId, Scenario, Spawn, Terrain};
pub use scripted::Script;
pub use stressors::Perception;
pub use units::{Command, Team, Unit};
pub use units::{STEP_MUL, TICK, TICKS_PER_SECOND, UnitKind, UnitStats};

use crate::env::EnvError;
use crate::env::MultiAgentEnv;

/// Reward paid on a win in sparse mode (MACE: `reward_win = 200`, unscaled).
pub const SPARSE_WIN_REWARD: f32 = 200.0;
/// Default total reward of destroying every decoy, as a share of the win reward.
pub const DEFAULT_DECOY_SHARE: f32 = 0.1;
/// Most decoys a configuration may ask for.
pub const MAX_DECOYS: usize = 32;
/// Name of the dense-reward preset of every map.
pub const DENSE_PRESET: &str = "dense";

/// How units keep out of each other (`combat.collisions`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Collisions {
    /// SMAClite's: ORCA collision avoidance; units that stand (firing, stopped) are never moved.
    #[default]
    Orca,
    /// Overlapping units are pushed apart after moving, half the overlap each (SMAX's rule).
    Push,
}

/// How the scripted enemy picks its targets (`combat.enemy_ai`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum EnemyAi {
    /// [`EnemyAi::AttackMove`] on 3m and 8m, [`EnemyAi::Retarget`] on 2m_vs_1z: under
    /// SMAClite's rule a zealot chasing a marine that runs off (out of its 0.975 reach) drops it
    /// only to take the nearest marine within its scan range of 5.375 again, which is still the
    /// runner (both move at 3.15), while the marine shooting it stands at its 5.875 reach, out
    /// of scan range: the zealot never turns, so kiting cannot win (0 of 100 scripted episodes).
    /// SMAC's 2m_vs_1z is won by exactly that alternation, as SC2's zealot turns on its attacker.
    #[default]
    Auto,
    /// SMAClite's attack-move: keep an attacker, drop a target out of reach, else take the
    /// nearest ally in scan range.
    AttackMove,
    /// Stick to a target while it is in sight; turn on an attacker after 1 s of chasing.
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

    /// The rule played on `map` ([`EnemyAi::Auto`] resolved).
    pub fn on(self, map: MapId) -> EnemyAi {
        match (self, map) {
            (EnemyAi::Auto, MapId::TwoMarinesVsZealot) => EnemyAi::Retarget,
            (EnemyAi::Auto, _) => EnemyAi::AttackMove,
            (rule, _) => rule,
        }
    }
}

/// The options of a combat env that its registry name leaves open: a run's `[combat]` table.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, serde::Serialize, serde::Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct CombatOptions {
    /// Collision model.
    pub collisions: Collisions,
    /// Enemy targeting.
    pub enemy_ai: EnemyAi,
    /// The policy of [`MultiAgentEnv::scripted_actions`] (rendering, `evagen baseline`).
    pub script: Script,
}

impl CombatOptions {
    /// The rules where they differ from the defaults, e.g. `collisions=push, enemy_ai=retarget`
    /// (`None` under the defaults); the scripted policy is left out, as it plays no part in a
    /// run's training or evaluation.
    pub fn rules_label(&self) -> Option<String> {
        let default = CombatOptions::default();
        let parts: Vec<String> = [
            (self.collisions != default.collisions).then(|| format!("collisions={}", self.collisions.name())),
            (self.enemy_ai != default.enemy_ai).then(|| format!("enemy_ai={}", self.enemy_ai.name())),
        ]
        .into_iter()
        .flatten()
        .collect();
        (!parts.is_empty()).then(|| parts.join(", "))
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
    /// SMAC's default: `|damage + 10 · kills|` plus 200 on a win, scaled by 20 / max_reward
    /// (`reward_only_positive`, `reward_scale`; docs/specs.md §2.7), so a perfect episode sums to 20.
    Dense,
}

/// Options of one combat environment.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CombatConfig {
    /// The map.
    pub map: MapId,
    /// Reward mode.
    pub reward: RewardMode,
    /// Occlusion σ: probability that a visible observation row is dropped.
    pub occlusion: f32,
    /// Noise D: std of the Gaussian noise on continuous observed features.
    pub noise: f32,
    /// Decoys C.
    pub decoys: usize,
    /// Step limit after which an episode is truncated (SMAC `smac_maps.py`: 150 / 60 / 120).
    pub episode_limit: usize,
    /// Total decoy reward (every decoy destroyed) as a share of the win reward; below 1.
    pub decoy_share: f32,
    /// Whether weapon cooldowns restart with SMAX's random jitter of U(−1, 2) ticks (the only
    /// randomness of a battle besides the shuffled firing order and the attack point).
    pub cooldown_jitter: bool,
    /// Collisions, enemy targeting and the scripted policy.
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
    /// `map` with the sparse reward and no stressors (the CBC preset).
    pub fn clean(map: MapId) -> Self {
        CombatConfig {
            map,
            reward: RewardMode::Sparse { win: SPARSE_WIN_REWARD },
            occlusion: 0.0,
            noise: 0.0,
            decoys: 0,
            episode_limit: map.scenario().episode_limit,
            decoy_share: DEFAULT_DECOY_SHARE,
            cooldown_jitter: true,
            options: CombatOptions::default(),
        }
    }

    /// The preset `name` of `map`: a Table 2 row or [`DENSE_PRESET`].
    pub fn preset(map: MapId, name: &str) -> Option<Self> {
        if name == DENSE_PRESET {
            return Some(CombatConfig { reward: RewardMode::Dense, ..Self::clean(map) });
        }
        let &(_, occlusion, noise, decoys) = PRESETS.iter().find(|p| p.0 == name)?;
        Some(CombatConfig { occlusion, noise, decoys, ..Self::clean(map) })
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

/// Every combat registry name.
pub fn preset_names() -> Vec<String> {
    let presets = PRESETS.iter().map(|p| p.0).chain([DENSE_PRESET]);
    MapId::ALL.iter().flat_map(|m| presets.clone().map(move |p| format!("{}/{p}", m.name()))).collect()
}

/// Builds the combat env registered as `name` with `options`, or `None` if the name is not a
/// combat one.
pub fn build(name: &str, options: &CombatOptions) -> Option<Result<Box<dyn MultiAgentEnv>, EnvError>> {
    let (map, preset) = name.split_once('/')?;
    let map = *MapId::ALL.iter().find(|m| m.name() == map)?;
    let config = CombatConfig { options: *options, ..CombatConfig::preset(map, preset)? };
    Some(CombatEnv::new(name, config).map(|e| Box::new(e) as Box<dyn MultiAgentEnv>))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn rules_label_names_only_the_rules_that_differ_from_the_defaults() {
        for c in [Collisions::Orca, Collisions::Push] {
            assert_eq!(serde_json::to_value(c).unwrap(), c.name(), "{c:?}");
        }
        for e in [EnemyAi::Auto, EnemyAi::AttackMove, EnemyAi::Retarget] {
            assert_eq!(serde_json::to_value(e).unwrap(), e.name(), "{e:?}");
        }
        assert_eq!(CombatOptions::default().rules_label(), None);
        let scripted = CombatOptions { script: Script::StandStill, ..CombatOptions::default() };
        assert_eq!(scripted.rules_label(), None, "the scripted policy is no rule");
        let first = CombatOptions { collisions: Collisions::Push, enemy_ai: EnemyAi::Retarget, ..scripted };
        assert_eq!(first.rules_label().as_deref(), Some("collisions=push, enemy_ai=retarget"));
        let push = CombatOptions { collisions: Collisions::Push, ..CombatOptions::default() };
        assert_eq!(push.rules_label().as_deref(), Some("collisions=push"));
    }

    #[test]
    fn presets_carry_table_2_values() {
        let full = CombatConfig::preset(MapId::EightMarines, "FULL").unwrap();
        assert_eq!((full.occlusion, full.noise, full.decoys), (0.3, 0.1, 10));
        let dpd = CombatConfig::preset(MapId::ThreeMarines, "DPD").unwrap();
        assert_eq!((dpd.occlusion, dpd.noise, dpd.decoys), (0.1, 0.1, 0));
        assert_eq!(CombatConfig::preset(MapId::ThreeMarines, "dense").unwrap().reward, RewardMode::Dense);
        assert!(CombatConfig::preset(MapId::ThreeMarines, "GUD").is_none());
        assert_eq!(preset_names().len(), 3 * 7);
        assert!(preset_names().contains(&"2m_vs_1z/OCC-L".to_string()));
    }

    #[test]
    fn invalid_options_are_errors_that_name_them() {
        let base = CombatConfig::clean(MapId::ThreeMarines);
        let bad = [
            CombatConfig { occlusion: 1.5, ..base },
            CombatConfig { noise: f32::NAN, ..base },
            CombatConfig { decoys: MAX_DECOYS + 1, ..base },
            CombatConfig { episode_limit: 0, ..base },
            CombatConfig { decoy_share: 1.0, ..base },
            CombatConfig { reward: RewardMode::Sparse { win: 0.0 }, ..base },
        ];
        for (config, word) in bad.iter().zip(["occlusion", "noise", "decoys", "limit", "share", "win"]) {
            let err = CombatEnv::new("3m/x", *config).expect_err("must fail");
            assert!(err.to_string().contains(word) && err.to_string().contains("3m/x"), "{err}");
        }
        assert!(base.validate("3m/CBC").is_ok());
    }
}
