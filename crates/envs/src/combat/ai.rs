//! SMAC's scripted enemy: attack-move, with two targeting rules ([`super::EnemyAi`]).
//!
//! [`attack_move`], the default, is SMAClite's `AttackMoveCommand` (`unit_command.py`, and
//! `smaclite.py::__world_step`, which hands each enemy the allies attacking it): every tick an
//! attack-moving enemy
//! 1. drops a dead target, keeps a target that is attacking it, and drops any other target that
//!    is out of its weapon reach;
//! 2. without a target, acquires the closest live ally within its scan range (5 + the ally's
//!    radius, from its centre), or else an ally that is attacking it, wherever it is;
//! 3. with none, walks on to the attack point.
//!
//! [`retarget`] is this suite's earlier approximation of SC2's built-in AI: an enemy stays on its
//! target while it is within sight and turns on whoever hit it last only after chasing for
//! [`RETARGET_TICKS`]. Every tick, each attack-moving enemy:
//! 1. drops its target once it is dead or beyond the enemy's sight range (it got away);
//! 2. while its target is out of weapon reach, switches to the closest ally in reach, or else,
//!    once it has chased the target for [`RETARGET_TICKS`], to an ally that hit it last tick;
//! 3. with no target, acquires the closest ally within the scan range, or else one that hit it.
//!
//! Ties go to the lower agent index under both rules.

use super::units::{Command, Unit};

/// Ticks an enemy commits to a target before it turns on another attacker (1 s).
pub const RETARGET_TICKS: u16 = 16;

/// The closest live ally (among the first `n_allies` units) to `me` within `radius(ally)`.
fn closest(units: &[Unit], n_allies: usize, me: &Unit, radius: impl Fn(&Unit) -> f32) -> Option<u8> {
    let mut best: Option<(u8, f32)> = None;
    for (i, a) in units[..n_allies].iter().enumerate() {
        let (d2, r) = ((a.pos - me.pos).len_sq(), radius(a));
        if a.alive() && d2 <= r * r && best.is_none_or(|(_, b2)| d2 < b2) {
            best = Some((i as u8, d2));
        }
    }
    best.map(|(i, _)| i)
}

/// SMAClite's targeting: updates the target of every live attack-moving unit; allies are
/// `units[..n_allies]`.
pub(super) fn attack_move(units: &mut [Unit], n_allies: usize) {
    for e in n_allies..units.len() {
        let me = units[e];
        if !me.alive() || !matches!(me.command, Command::AttackMove(_)) {
            continue;
        }
        let s = me.stats();
        let attacking_me = |a: &Unit| a.alive() && a.attack_target() == Some(e as u8);
        let kept = me.target.filter(|&t| {
            let a = &units[usize::from(t)];
            a.alive() && (attacking_me(a) || me.pos.dist(a.pos) <= s.reach(a.stats().radius))
        });
        let target = kept
            .or_else(|| closest(units, n_allies, &me, |a| s.scan_range + a.stats().radius))
            .or_else(|| units[..n_allies].iter().position(attacking_me).map(|a| a as u8));
        units[e].target = target;
    }
}

/// Updates the target of every live attack-moving unit; allies are `units[..n_allies]`.
pub(super) fn retarget(units: &mut [Unit], n_allies: usize) {
    for e in n_allies..units.len() {
        let me = units[e];
        if !me.alive() || !matches!(me.command, Command::AttackMove(_)) {
            continue;
        }
        let s = me.stats();
        let reach = |a: &Unit| s.reach(a.stats().radius);
        let near = |t: u8| {
            let a = &units[usize::from(t)];
            a.alive() && (a.pos - me.pos).len_sq() <= s.sight * s.sight
        };
        let attacker = me.hit_by.filter(|&a| usize::from(a) < n_allies && near(a));
        let target = match me.target.filter(|&t| near(t)) {
            Some(t) => {
                let a = &units[usize::from(t)];
                if me.pos.dist(a.pos) <= reach(a) {
                    Some(t)
                } else {
                    let patient = me.engaged_ticks < RETARGET_TICKS;
                    closest(units, n_allies, &me, reach).or(attacker.filter(|_| !patient)).or(Some(t))
                }
            }
            None => closest(units, n_allies, &me, |a| s.scan_range + a.stats().radius).or(attacker),
        };
        let u = &mut units[e];
        u.engaged_ticks = if target == me.target { u.engaged_ticks.saturating_add(1) } else { 0 };
        u.target = target;
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::combat::geom::Vec2;
    use crate::combat::units::Team;
    use crate::combat::units::UnitKind;

    fn units(allies: &[(f32, f32)], zealot: (f32, f32)) -> Vec<Unit> {
        let mut v: Vec<Unit> =
            allies.iter().map(|&(x, y)| Unit::new(UnitKind::Marine, Team::Ally, Vec2::new(x, y))).collect();
        let mut z = Unit::new(UnitKind::Zealot, Team::Enemy, Vec2::new(zealot.0, zealot.1));
        z.command = Command::AttackMove(Vec2::new(0.0, 0.0));
        v.push(z);
        v
    }

    #[test]
    fn attack_move_acquires_the_closest_ally_within_scan_range_or_an_attacker() {
        // Scan range 5 + marine radius 0.375 from the zealot's centre.
        let mut u = units(&[(10.0, 10.0), (14.0, 10.0), (15.0, 14.0)], (15.3, 10.0));
        attack_move(&mut u, 3);
        assert_eq!(u[3].target, Some(1), "ally 1 is 1.3 away, ally 2 4.0");
        let mut far = units(&[(10.0, 10.0), (4.0, 10.0)], (15.4, 10.0));
        attack_move(&mut far, 2);
        assert_eq!(far[2].target, None, "nobody within 5.375: it walks on");
        // Out of scan range, an ally ordered to attack it is acquired wherever it stands.
        far[1].command = Command::Attack(2);
        attack_move(&mut far, 2);
        assert_eq!(far[2].target, Some(1));
    }

    #[test]
    fn attack_move_keeps_an_attacker_and_drops_others_out_of_reach() {
        // Zealot reach on a marine: 0.1 + 0.5 + 0.375 = 0.975.
        let mut u = units(&[(14.2, 10.0), (21.0, 10.0)], (15.0, 10.0));
        u[2].target = Some(0);
        attack_move(&mut u, 2);
        assert_eq!(u[2].target, Some(0), "in reach: kept");
        // Ally 0 walks off (not attacking): once out of reach it is dropped, and the closest
        // ally within scan range is taken instead; here that is ally 0 itself again at 3.0.
        u[0].pos = Vec2::new(12.0, 10.0);
        attack_move(&mut u, 2);
        assert_eq!(u[2].target, Some(0));
        // Beyond scan range and not attacking: dropped for ally 1, which is shooting it.
        u[0].pos = Vec2::new(5.0, 10.0);
        u[1].command = Command::Attack(2);
        attack_move(&mut u, 2);
        assert_eq!(u[2].target, Some(1));
        // Ally 1 keeps shooting from 6 away, out of melee reach: it stays the target even
        // though ally 0 comes closer (within scan range).
        u[0].pos = Vec2::new(12.0, 10.0);
        attack_move(&mut u, 2);
        assert_eq!(u[2].target, Some(1));
        // It stops shooting: out of reach, it is dropped for the closest in scan range.
        u[1].command = Command::Idle;
        attack_move(&mut u, 2);
        assert_eq!(u[2].target, Some(0));
        // A dead target is dropped even while it was attacking.
        u[0].command = Command::Attack(2);
        u[0].hp = 0.0;
        attack_move(&mut u, 2);
        assert_eq!(u[2].target, None);
    }

    #[test]
    fn acquires_the_closest_ally_within_scan_range() {
        // Scan range 5 + marine radius 0.375.
        let mut u = units(&[(10.0, 10.0), (14.0, 10.0)], (15.3, 10.0));
        retarget(&mut u, 2);
        assert_eq!(u[2].target, Some(1));
        let mut far = units(&[(10.0, 10.0)], (15.4, 10.0));
        retarget(&mut far, 1);
        assert_eq!(far[1].target, None);
        // Out of scan range, it answers a unit that shot it.
        far[1].hit_by = Some(0);
        retarget(&mut far, 1);
        assert_eq!(far[1].target, Some(0));
    }

    #[test]
    fn keeps_an_engaged_target_until_it_escapes_sight() {
        let mut u = units(&[(10.0, 10.0), (14.0, 10.0)], (15.0, 10.0));
        u[2].target = Some(0);
        // Ally 1 is closer but out of melee reach: the zealot stays on ally 0 (5 ≤ sight 9).
        retarget(&mut u, 2);
        assert_eq!(u[2].target, Some(0));
        // Once ally 1 is within reach (0.1 + 0.5 + 0.375), the zealot switches to it.
        u[1].pos = Vec2::new(14.1, 10.0);
        retarget(&mut u, 2);
        assert_eq!(u[2].target, Some(1));
        // Beyond sight, the target is dropped and the closest in scan range is taken.
        u[2].target = Some(0);
        u[0].pos = Vec2::new(5.0, 10.0);
        u[1].pos = Vec2::new(12.0, 10.0);
        retarget(&mut u, 2);
        assert_eq!(u[2].target, Some(1));
        // A dead target is dropped too.
        u[1].hp = 0.0;
        retarget(&mut u, 2);
        assert_eq!(u[2].target, None);
    }

    #[test]
    fn turns_on_an_attacker_only_after_committing_to_its_target() {
        let mut u = units(&[(10.0, 10.0), (20.0, 10.0)], (15.0, 10.0));
        u[2].target = Some(0);
        for tick in 0..=RETARGET_TICKS {
            u[2].hit_by = Some(1);
            retarget(&mut u, 2);
            let want = if tick < RETARGET_TICKS { 0 } else { 1 };
            assert_eq!(u[2].target, Some(want), "tick {tick}");
        }
        assert_eq!(u[2].engaged_ticks, 0);
        // A target in reach is never abandoned for an attacker.
        u[0].pos = Vec2::new(14.1, 10.0);
        u[2].target = Some(0);
        u[2].engaged_ticks = RETARGET_TICKS;
        u[2].hit_by = Some(1);
        retarget(&mut u, 2);
        assert_eq!(u[2].target, Some(0));
    }
}
