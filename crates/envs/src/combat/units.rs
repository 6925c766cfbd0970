//! Units: the time base, each type's statistics, and one unit's state and damage.
//!
//! Stats are SMAClite's "faster"-speed values (`smaclite/env/units/unit_type.py`,
//! `smaclite_units/{marine,zealot}.json`), which agree with SC2's (Liquipedia, `UnitData.xml`
//! of SMAC's maps) once converted from "normal" game speed: docs/specs.md §2.2.

use super::geom::Vec2;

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

/// Which side a unit is on.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Team {
    /// One of the agents.
    Ally,
    /// A real enemy: it fights and counts for victory.
    Enemy,
    /// A decoy: on the enemy side, looks like an enemy, never fights, never counts for victory.
    Decoy,
}

impl Team {
    /// Index into per-team arrays.
    pub const fn index(self) -> usize {
        self as usize
    }
}

/// What a unit is doing.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Command {
    /// Stand still (SMAC stop; also dead units and decoys).
    Idle,
    /// Walk to a point, then stand.
    Move(Vec2),
    /// Attack the unit with this index: approach until in reach, then fire whenever ready.
    Attack(u8),
    /// SMAC's scripted enemy: walk to the point, engaging the closest ally it meets and
    /// sticking to the one it is fighting.
    AttackMove(Vec2),
}

/// One unit on the map.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Unit {
    /// Unit type.
    pub kind: UnitKind,
    /// Side.
    pub team: Team,
    /// Centre position.
    pub pos: Vec2,
    /// Health (0 once dead).
    pub hp: f32,
    /// Shield.
    pub shield: f32,
    /// Ticks until the weapon is ready (0 = ready).
    pub cooldown: u16,
    /// Ticks until the shield starts regenerating.
    pub shield_delay: u16,
    /// Current order.
    pub command: Command,
    /// The target an attack-moving enemy is engaging.
    pub target: Option<u8>,
    /// Ticks since `target` was chosen (saturating).
    pub engaged_ticks: u16,
    /// The unit that hit this one during the last tick, if any.
    pub hit_by: Option<u8>,
    /// The unit this one last fired at during the last step (for rendering).
    pub fired_at: Option<u8>,
    /// Whether the attack target was within reach when this tick was planned.
    pub(super) in_reach: bool,
}

impl Unit {
    /// A unit of `kind` at full health, standing at `pos`.
    pub fn new(kind: UnitKind, team: Team, pos: Vec2) -> Self {
        let s = kind.stats();
        Unit {
            kind,
            team,
            pos,
            hp: s.hp,
            shield: s.shield,
            cooldown: 0,
            shield_delay: 0,
            command: Command::Idle,
            target: None,
            engaged_ticks: 0,
            hit_by: None,
            fired_at: None,
            in_reach: false,
        }
    }

    /// Its type's statistics.
    pub fn stats(&self) -> &'static UnitStats {
        self.kind.stats()
    }

    /// Whether it is alive.
    pub fn alive(&self) -> bool {
        self.hp > 0.0
    }

    /// Health plus shield.
    pub fn health(&self) -> f32 {
        self.hp + self.shield
    }

    /// The unit it wants to hit: its attack order's target or its attack-move target.
    pub fn attack_target(&self) -> Option<u8> {
        match self.command {
            Command::Attack(t) => Some(t),
            Command::AttackMove(_) => self.target,
            Command::Idle | Command::Move(_) => None,
        }
    }

    /// Applies one hit of `damage`; returns the health and shield it removed.
    pub fn take_hit(&mut self, damage: f32) -> f32 {
        if !self.alive() {
            return 0.0;
        }
        let s = self.stats();
        if s.shield > 0.0 {
            self.shield_delay = SHIELD_DELAY_TICKS;
        }
        let absorbed = damage.min(self.shield);
        self.shield -= absorbed;
        let rest = damage - absorbed;
        let to_hp = if rest > 0.0 { (rest - s.armor).max(MIN_ARMORED_DAMAGE).min(self.hp) } else { 0.0 };
        self.hp -= to_hp;
        absorbed + to_hp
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
