//! Unit statistics and the time base.
//!
//! Stats are SMAClite's "faster"-speed values (`smaclite/env/units/unit_type.py`,
//! `smaclite_units/{marine,zealot}.json`), which agree with SC2's (Liquipedia, `UnitData.xml`
//! of SMAC's maps) once converted from "normal" game speed: docs/specs.md §2.2.

/// Game ticks per second (SMAClite `unit.py` `TICKS_PER_SECOND = 16`; SMAX `time_per_step = 1/16`).
pub const TICKS_PER_SECOND: u16 = 16;
/// Seconds per tick.
pub const TICK: f32 = 1.0 / TICKS_PER_SECOND as f32;
/// Ticks per agent step (SMAC `step_mul = 8`; SMAClite `STEP_MUL = 8`): one step is 0.5 s.
pub const STEP_MUL: usize = 8;
/// Shield points regenerated per tick once regeneration runs (SMAClite `unit.py`: 2 per second).
pub const SHIELD_REGEN_PER_TICK: f32 = 2.0 / TICKS_PER_SECOND as f32;
/// Ticks without taking damage before shields regenerate (SMAClite `unit.py`: 10 s).
pub const SHIELD_DELAY_TICKS: u16 = 10 * TICKS_PER_SECOND;
/// SC2 never lets armour reduce a hit below this much health damage (Liquipedia, "Armor").
pub const MIN_ARMORED_DAMAGE: f32 = 0.5;
/// Range of the weapon-cooldown jitter in ticks, `[MIN, MAX)` (SMAX: U(−dt, 2dt)).
pub const MIN_JITTER_TICKS: f32 = -1.0;
/// Upper end of the weapon-cooldown jitter in ticks.
pub const MAX_JITTER_TICKS: f32 = 2.0;
/// Weapon range of melee units (SMAClite `unit_type.py` `MELEE_ATTACK_RANGE`).
pub const MELEE_RANGE: f32 = 0.1;

/// The unit types of the three maps.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum UnitKind {
    /// Terran marine (3m, 8m, the allies of 2m_vs_1z).
    Marine,
    /// Protoss zealot (the enemy of 2m_vs_1z).
    Zealot,
}

/// Combat statistics of one unit type.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct UnitStats {
    /// Maximum health.
    pub hp: f32,
    /// Maximum shield (0 for units without one).
    pub shield: f32,
    /// Armour, subtracted from each hit's health damage.
    pub armor: f32,
    /// Damage per hit.
    pub damage: f32,
    /// Hits per attack (zealot: 2).
    pub attacks: u8,
    /// Weapon cooldown in seconds.
    pub cooldown: f32,
    /// Weapon range, measured between the two units' edges.
    pub range: f32,
    /// Maximum speed (map units per second).
    pub speed: f32,
    /// Collision radius.
    pub radius: f32,
    /// Sight range: an engaged unit keeps chasing its target while it stays this close.
    pub sight: f32,
    /// Radius within which an attack-moving unit acquires targets (SMAClite
    /// `minimum_scan_range = 5`), measured from its centre to the target's edge.
    pub scan_range: f32,
}

/// Marine: SMAClite `marine.json` (hp 45, armour 0, damage 6, cooldown 0.61, speed 3.15,
/// attack_range 5, sight 9, size 0.75); SMAC `Marine_RL` in the maps' `UnitData.xml` (LifeMax 45, radius 0.375).
const MARINE: UnitStats = UnitStats {
    hp: 45.0,
    shield: 0.0,
    armor: 0.0,
    damage: 6.0,
    attacks: 1,
    cooldown: 0.61,
    range: 5.0,
    speed: 3.15,
    radius: 0.375,
    sight: 9.0,
    scan_range: 5.0,
};

/// Zealot: SMAClite `zealot.json` (hp 100, shield 50, armour 1, damage 8 × 2 attacks,
/// cooldown 0.86, speed 3.15, melee, sight 9, size 1); Liquipedia (100/50/1, 8 × 2, Charge not researched).
const ZEALOT: UnitStats = UnitStats {
    hp: 100.0,
    shield: 50.0,
    armor: 1.0,
    damage: 8.0,
    attacks: 2,
    cooldown: 0.86,
    range: MELEE_RANGE,
    speed: 3.15,
    radius: 0.5,
    sight: 9.0,
    scan_range: 5.0,
};

impl UnitKind {
    /// This type's statistics.
    pub const fn stats(self) -> &'static UnitStats {
        match self {
            UnitKind::Marine => &MARINE,
            UnitKind::Zealot => &ZEALOT,
        }
    }
}

impl UnitStats {
    /// Largest centre-to-centre distance at which this unit hits a target of radius `target_radius`.
    pub fn reach(&self, target_radius: f32) -> f32 {
        self.range + self.radius + target_radius
    }

    /// Ticks until the weapon is ready again after an attack, given a jitter in ticks.
    ///
    /// SMAClite counts a float cooldown down by 1/16 s per tick and fires on the first tick it
    /// reaches 0, so a cooldown of c seconds fires every ⌈16·c⌉ ticks (0.61 s → 10,
    /// 0.86 s → 14). SMAX (`smax_env.py`) adds U(−1, 2) ticks of jitter to every reset.
    pub fn period_ticks(&self, jitter: f32) -> u16 {
        (self.cooldown * f32::from(TICKS_PER_SECOND) + jitter).ceil() as u16
    }

    /// The longest [`UnitStats::period_ticks`] with jitter (normalises the state's cooldown).
    pub fn max_period_ticks(&self) -> u16 {
        self.period_ticks(MAX_JITTER_TICKS)
    }

    /// Maximum hp + shield.
    pub fn max_health(&self) -> f32 {
        self.hp + self.shield
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn cooldown_ticks_match_smaclite_float_countdown() {
        // SMAClite: cooldown = c after a shot, minus 1/16 per tick, fires once it is 0.
        for kind in [UnitKind::Marine, UnitKind::Zealot] {
            let mut left = f64::from(kind.stats().cooldown);
            let mut ticks = 0;
            while left > 0.0 {
                left = (left - 1.0 / 16.0).max(0.0);
                ticks += 1;
            }
            assert_eq!(kind.stats().period_ticks(0.0), ticks, "{kind:?}");
        }
        assert_eq!(MARINE.period_ticks(0.0), 10);
        assert_eq!(ZEALOT.period_ticks(0.0), 14);
        // 9.76 + U(−1, 2) ticks rounds up to 9..=12.
        assert_eq!(MARINE.period_ticks(MIN_JITTER_TICKS), 9);
        assert_eq!(MARINE.max_period_ticks(), 12);
    }

    #[test]
    fn speed_per_step_is_below_move_amount() {
        // docs/specs.md §2.8: a move order (2 units away) keeps a unit walking for the whole step.
        let per_step = MARINE.speed * TICK * STEP_MUL as f32;
        assert!((per_step - 1.575).abs() < 1e-6 && per_step < 2.0);
    }
}
