//! Step 8 of a tick: one unit's game step (`units/unit.py › Unit.game_step`), its shot and the
//! damage and healing it does (`deal_damage`, `take_damage`, `heal`, `units/targeters/`;
//! `research/smaclite.md` §7.6, §8).
//!
//! A hit goes to the shield first; armour only reduces what gets through, with no minimum; any
//! hit on a shielded unit restarts its 10 s shield delay. A kill of a real enemy pays +10;
//! damage to agents pays nothing, and damage to decoys pays nothing here (it is tallied for
//! the env's decoy reward). A heal never checks that its target is still alive, so a medivac
//! can bring back a unit killed earlier in the same tick, or raise the hp of one already
//! removed (§16.1).

use super::map::Faction;
use super::neighbours::{Finder, Planes, point_inside_circle, query};
use super::num::{Vec2n, pow2};
use super::unit_type::Targeter;
use super::world::{Command, KILL_REWARD, TICK, TICKS_PER_SECOND, World};

/// Shield regenerated per second once the delay is over (`SHIELD_PER_SECOND`).
const SHIELD_PER_SECOND: f64 = 2.0;
/// Seconds without a hit before shields regenerate.
const SHIELD_DELAY: f64 = 10.0;
/// Energy regenerated per second (`ENERGY_PER_SECOND`).
const ENERGY_PER_SECOND: f64 = 0.5625;
/// Health healed per second (`HEAL_PER_SECOND`).
const HEAL_PER_SECOND: f64 = 9.0;
/// Health bought by one energy (`HEAL_PER_ENERGY`).
const HEAL_PER_ENERGY: f64 = 3.0;
/// Energy a medivac needs to start healing a new target.
const HEAL_START_ENERGY: f64 = 5.0;

/// Moves `pos` by `velocity · DT` in place, as numpy adds into a float32 array.
fn advance(pos: &mut [f32; 2], v: Vec2n) {
    if v.f32 {
        pos[0] += (v.x * TICK) as f32;
        pos[1] += (v.y * TICK) as f32;
    } else {
        pos[0] = (f64::from(pos[0]) + v.x * TICK) as f32;
        pos[1] = (f64::from(pos[1]) + v.y * TICK) as f32;
    }
}

/// Unit `i`'s game step: move, timers, regeneration, then its command's action; returns the
/// reward it earned. A unit killed earlier in this tick does nothing.
pub fn game_step(w: &mut World, i: usize) -> f64 {
    if w.units[i].hp == 0.0 {
        return 0.0;
    }
    let t = w.ty(i);
    let (max_hp, max_shield, max_energy, hp_regen, max_cooldown) =
        (t.hp, t.shield, t.energy, t.hp_regen, t.cooldown);
    let u = &mut w.units[i];
    u.velocity = u.next_velocity;
    advance(&mut u.pos, u.velocity);
    u.has_pref = false;
    if u.cooldown > 0.0 {
        u.cooldown = (u.cooldown - TICK).max(0.0);
    }
    if u.shield_cooldown > 0.0 {
        u.shield_cooldown = (u.shield_cooldown - TICK).max(0.0);
    }
    if !u.decoy {
        if u.shield_cooldown == 0.0 && u.shield < max_shield {
            u.shield = (u.shield + SHIELD_PER_SECOND / TICKS_PER_SECOND).min(max_shield);
        }
        if u.energy < max_energy {
            u.energy = (u.energy + ENERGY_PER_SECOND / TICKS_PER_SECOND).min(max_energy);
        }
        if hp_regen != 0.0 && u.hp < max_hp {
            u.hp = (u.hp + hp_regen / TICKS_PER_SECOND).min(max_hp);
        }
    }
    let target = match u.command {
        Command::Attack(target) => target,
        Command::AttackMove(_) => match u.target {
            Some(target) => target,
            None => return 0.0,
        },
        Command::Stop => {
            u.target = None;
            return 0.0;
        }
        Command::None | Command::Noop | Command::Move(_) => return 0.0,
    };
    if !u.attacking {
        return 0.0;
    }
    u.attacking = false;
    if u.cooldown > 0.0 {
        return 0.0;
    }
    u.cooldown = max_cooldown;
    u.fired_at = Some(target);
    fire(w, i, usize::from(target))
}

/// Unit `i` fires at `target` with its targeter; returns the reward.
fn fire(w: &mut World, i: usize, target: usize) -> f64 {
    match w.ty(i).targeter {
        Targeter::Standard => deal_damage(w, i, target),
        Targeter::Heal => {
            heal(w, i, target);
            0.0
        }
        Targeter::Kamikaze { radius } => explode(w, i, radius),
        Targeter::LaserBeam { width, height } => beam(w, i, target, width, height),
    }
}

/// The finder a unit's splash searches: the other side for damage dealers, its own side for
/// healers (`__get_targetter_neighbour_finder`).
fn targeter_finder(w: &World, i: usize) -> Finder {
    if (w.units[i].faction == Faction::Ally) ^ w.ty(i).heals() { Finder::Enemies } else { Finder::Agents }
}

/// `deal_damage`: the unit's damage plus its bonuses against the target, once per attack.
fn deal_damage(w: &mut World, i: usize, target: usize) -> f64 {
    let damage = w.ty(i).damage_against(w.ty(target));
    let mut reward = 0.0;
    for _ in 0..w.ty(i).attacks {
        reward += take_damage(w, target, damage, i);
    }
    reward
}

/// `take_damage`: one hit of `amount` on unit `i` by `attacker`; returns its reward.
fn take_damage(w: &mut World, i: usize, mut amount: f64, attacker: usize) -> f64 {
    let (max_shield, armor) = (w.ty(i).shield, w.ty(i).armor);
    let u = &mut w.units[i];
    u.hit = true;
    u.hit_by = Some(attacker as u16);
    if u.hp == 0.0 {
        return 0.0;
    }
    if max_shield > 0.0 {
        u.shield_cooldown = SHIELD_DELAY;
    }
    let mut removed = 0.0;
    if u.shield > 0.0 {
        let absorbed = if u.shield < amount { u.shield } else { amount };
        u.shield -= absorbed;
        amount -= absorbed;
        removed += absorbed;
    }
    let to_hp = (amount - armor).min(u.hp).max(0.0);
    u.hp -= to_hp;
    removed += to_hp;
    let (agent, decoy, dead) = (u.faction == Faction::Ally, u.decoy, u.hp == 0.0);
    match (agent, decoy) {
        (true, _) => {
            w.damage.agents += removed;
            0.0
        }
        (false, true) => {
            w.damage.decoys += removed;
            0.0
        }
        (false, false) => {
            w.damage.enemies += removed;
            if dead { removed + KILL_REWARD } else { removed }
        }
    }
}

/// `heal`: up to 9 hp/s, bought with energy at 3 hp per energy; a new target needs 5 energy.
fn heal(w: &mut World, i: usize, target: usize) {
    let max_hp = w.ty(target).hp;
    let (t_hp, u) = (w.units[target].hp, &mut w.units[i]);
    if (u.prev_target != u.target && u.energy < HEAL_START_ENERGY) || t_hp == max_hp {
        u.target = None;
        return;
    }
    let missing = max_hp - t_hp;
    let want = missing.min(HEAL_PER_SECOND / TICKS_PER_SECOND);
    if u.healing_available < want {
        let spent = if u.energy < 1.0 { u.energy } else { 1.0 };
        u.energy -= spent;
        u.healing_available += spent * HEAL_PER_ENERGY;
    }
    let amount = if u.healing_available < want { u.healing_available } else { want };
    u.healing_available -= amount;
    w.units[target].hp += amount;
}

/// KAMIKAZE: the unit dies and hits every unit of the other side whose disc reaches within
/// `radius` of it; an enemy baneling's remaining hp is paid as reward.
fn explode(w: &mut World, i: usize, radius: f64) -> f64 {
    let bonus = if w.units[i].faction == Faction::Ally { 0.0 } else { w.units[i].hp };
    w.units[i].hp = 0.0;
    let mut near = std::mem::take(&mut w.scratch);
    query(w, targeter_finder(w, i), i, w.units[i].pos, radius + w.max_radius, Planes::All, &mut near);
    let mut reward = 0.0;
    for &(v, _) in &near {
        let v = usize::from(v);
        if point_inside_circle(w.units[v].pos, w.units[i].pos, radius + w.ty(v).radius) {
            reward += deal_damage(w, i, v);
        }
    }
    w.scratch = near;
    reward + bonus
}

/// LASER_BEAM: a `width` × `height` beam centred on the target, across the line of fire, hits
/// every unit whose disc touches it among those within half its diagonal of the target.
fn beam(w: &mut World, i: usize, target: usize, width: f64, height: f64) -> f64 {
    let mut near = std::mem::take(&mut w.scratch);
    let reach = width.hypot(height) / 2.0;
    query(w, targeter_finder(w, i), i, w.units[target].pos, reach, Planes::All, &mut near);
    // Rotate into the beam's frame: θ = arctan(−1 / (d.y / d.x)), d.y / d.x in float32.
    let (o, t) = (w.units[i].pos, w.units[target].pos);
    let slope = (t[1] - o[1]) / (t[0] - o[0]);
    let theta = (-1.0 / f64::from(slope)).atan();
    let (c, s) = (theta.cos(), theta.sin());
    let rotate = |p: [f32; 2]| {
        let (x, y) = (f64::from(p[0]), f64::from(p[1]));
        (x * c + y * s, x * -s + y * c)
    };
    let centre = rotate(t);
    let half = (width / 2.0, height / 2.0);
    let mut reward = 0.0;
    for &(v, _) in &near {
        let v = usize::from(v);
        let p = rotate(w.units[v].pos);
        let ex = ((-p.0 + centre.0).abs() - half.0).max(0.0);
        let ey = ((-p.1 + centre.1).abs() - half.1).max(0.0);
        if ex * ex + ey * ey <= pow2(w.ty(v).radius) {
            reward += deal_damage(w, i, v);
        }
    }
    w.scratch = near;
    reward
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn float32_and_float64_velocities_move_a_float32_position_differently() {
        let mut a = [10.1f32, 3.3f32];
        advance(&mut a, Vec2n::f64(3.15, -0.3));
        assert_eq!(a, [(10.1f32 as f64 + 3.15 * TICK) as f32, (3.3f32 as f64 - 0.3 * TICK) as f32]);
        let mut b = [10.1f32, 3.3f32];
        advance(&mut b, Vec2n::f32(3.15, -0.3));
        assert_eq!(b, [10.1f32 + 3.15f32 * 0.0625, 3.3f32 - 0.3f32 * 0.0625]);
    }
}
