//! Steps 1–5 of a tick: commands drop dead or lost targets, attack-moving enemies gather
//! candidates and pick targets, and every unit turns its command into a preferred velocity
//! (`units/unit_command.py`, `smaclite.py › __world_step`; `research/smaclite.md` §7.1–7.4).
//!
//! [`EnemyAi::AttackMove`] is SMAClite's enemy: it keeps a target that attacks it, drops any
//! other out of weapon reach, and picks the nearest agent within its scan range (medivacs
//! first), or an agent attacking it from anywhere. [`EnemyAi::Retarget`] (not SMAClite's;
//! enemy damage dealers only) is this suite's first rule: an enemy sticks to its target while
//! the target is within sight, takes an agent in weapon reach over one it chases, turns on an
//! agent that hit it after chasing [`RETARGET_TICKS`], and without a target takes the nearest
//! agent within its scan range or one that hit it.

use super::EnemyAi;
use super::neighbours::{Finder, Planes, point_inside_circle, query};
use super::num::{Num, Vec2n};
use super::unit_type::CombatType;
use super::world::{Command, World};

/// Ticks a [`EnemyAi::Retarget`] enemy chases its target before turning on an attacker (1 s).
pub const RETARGET_TICKS: u16 = 16;
/// How far a [`EnemyAi::Retarget`] enemy keeps seeing its target (SMAC's sight range 9).
const RETARGET_SIGHT: f64 = 9.0;
/// The distance SMAClite gives an agent attacking an enemy from outside its scan range.
const ATTACKER_DISTANCE: f64 = 2e9;

/// Whether `target` is within unit `i`'s weapon reach (`has_within_attack_range`).
pub fn within_reach(w: &World, i: usize, target: usize) -> bool {
    let (a, b) = (w.ty(i), w.ty(target));
    let radius = a.attack_range + b.radius + a.radius;
    point_inside_circle(w.units[i].pos, w.units[target].pos, radius)
}

/// Whether unit `i` attack-moves and picks targets by [`EnemyAi::Retarget`].
fn retargets(w: &World, i: usize) -> bool {
    w.enemy_ai == EnemyAi::Retarget
        && matches!(w.units[i].command, Command::AttackMove(_))
        && !w.ty(i).heals()
}

/// Step 1 (`clean_up_target`), every live unit in id order, each reading the others as they
/// are at that moment.
pub fn clean_up(w: &mut World) {
    for i in 0..w.units.len() {
        if !w.units[i].alive {
            continue;
        }
        w.potential[i].clear();
        w.priority[i].clear();
        let retarget = retargets(w, i).then(|| retarget(w, i));
        let (command, current) = (w.units[i].command, w.units[i].target);
        let target = match command {
            Command::Attack(t) => (w.units[usize::from(t)].hp > 0.0).then_some(t),
            Command::AttackMove(_) => match retarget {
                Some(t) => t,
                None => current.filter(|&t| {
                    let other = &w.units[usize::from(t)];
                    other.hp != 0.0 && (other.target == Some(i as u16) || within_reach(w, i, usize::from(t)))
                }),
            },
            Command::None | Command::Noop | Command::Stop | Command::Move(_) => None,
        };
        let u = &mut w.units[i];
        u.hit = false;
        u.prev_target = current;
        u.engaged_ticks = if target == current { u.engaged_ticks.saturating_add(1) } else { 0 };
        u.target = target;
        u.hit_by = None;
    }
}

/// [`EnemyAi::Retarget`]'s target for enemy `i` this tick.
fn retarget(w: &World, i: usize) -> Option<u16> {
    let me = &w.units[i];
    let t = w.ty(i);
    let dist = |j: usize| {
        let p = w.units[j].pos;
        (f64::from(p[0]) - f64::from(me.pos[0])).hypot(f64::from(p[1]) - f64::from(me.pos[1]))
    };
    let live_agent = |j: usize| w.units[j].alive && w.units[j].is_agent();
    let near = |j: usize| live_agent(j) && dist(j) <= RETARGET_SIGHT;
    let reach = |j: usize| t.attack_range + t.radius + w.ty(j).radius;
    let closest = |radius: &dyn Fn(usize) -> f64| {
        let agents = w.agent_units.iter().map(|&a| usize::from(a)).filter(|&a| live_agent(a));
        agents
            .filter(|&a| dist(a) <= radius(a))
            .min_by(|&a, &b| dist(a).total_cmp(&dist(b)))
            .map(|a| a as u16)
    };
    let attacker = me.hit_by.filter(|&a| near(usize::from(a)));
    match me.target.filter(|&t| near(usize::from(t))) {
        Some(target) if dist(usize::from(target)) <= reach(usize::from(target)) => Some(target),
        Some(target) => {
            let patient = me.engaged_ticks < RETARGET_TICKS;
            closest(&reach).or(attacker.filter(|_| !patient)).or(Some(target))
        }
        None => closest(&|a| t.scan_range + w.ty(a).radius).or(attacker),
    }
}

/// Steps 2–4: the candidates of attack-moving enemies without a target (agents near them, and
/// any agent attacking them at [`ATTACKER_DISTANCE`]), of healing enemies without a target, and,
/// while an agent heals, every enemy's medivac-first candidates.
pub fn gather_candidates(w: &mut World) {
    let mut out = std::mem::take(&mut w.potential);
    let mut picking = false;
    let enemy = |w: &World, i: usize| w.units[i].alive && !w.units[i].is_agent() && !w.units[i].decoy;
    for (i, candidates) in out.iter_mut().enumerate() {
        if enemy(w, i)
            && w.ty(i).combat == CombatType::Damage
            && w.units[i].target.is_none()
            && !retargets(w, i)
        {
            let r = w.ty(i).scan_range + w.max_radius;
            query(w, Finder::Agents, i, w.units[i].pos, r, Planes::Targets, candidates);
            picking = true;
        }
    }
    if picking {
        for &a in &w.agent_units {
            let agent = &w.units[usize::from(a)];
            if let Some(t) = agent.target.filter(|_| agent.alive) {
                let t = usize::from(t);
                if w.ty(t).can_target(w.ty(usize::from(a)).plane) && w.units[t].alive {
                    out[t].push((a, ATTACKER_DISTANCE));
                }
            }
        }
    }
    for (i, candidates) in out.iter_mut().enumerate() {
        if enemy(w, i) && w.ty(i).heals() && w.units[i].target.is_none() {
            let r = w.ty(i).scan_range + w.max_radius;
            query(w, Finder::Enemies, i, w.units[i].pos, r, Planes::Targets, candidates);
        }
    }
    w.potential = out;
    let agents_heal =
        w.agent_units.iter().any(|&a| w.units[usize::from(a)].alive && w.ty(usize::from(a)).heals());
    if agents_heal && w.enemy_ai == EnemyAi::AttackMove {
        let mut out = std::mem::take(&mut w.priority);
        for (i, candidates) in out.iter_mut().enumerate() {
            let target_heals = w.units[i].target.is_some_and(|t| w.ty(usize::from(t)).heals());
            if enemy(w, i)
                && w.ty(i).combat == CombatType::Damage
                && w.units[i].target.is_some()
                && !target_heals
            {
                let r = w.ty(i).scan_range + w.max_radius;
                query(w, Finder::Agents, i, w.units[i].pos, r, Planes::Targets, candidates);
            }
        }
        w.priority = out;
    }
}

/// SMAClite's damage-dealer pick among `candidates` of unit `i`: live units within its scan
/// range (from its centre to their edge) or attacking it, medivacs first, then the nearest;
/// the first of equals.
fn pick_damage(w: &World, i: usize, candidates: &[(u16, f64)]) -> Option<u16> {
    let scan = w.ty(i).scan_range;
    let mut best: Option<((u8, f64), u16)> = None;
    for &(v, d) in candidates {
        let other = &w.units[usize::from(v)];
        if other.hp > 0.0 && (d < scan + w.ty(usize::from(v)).radius || other.target == Some(i as u16)) {
            let key = (u8::from(!w.ty(usize::from(v)).heals()), d);
            if best.is_none_or(|(b, _)| key < b) {
                best = Some((key, v));
            }
        }
    }
    best.map(|b| b.1)
}

/// SMAClite's healer pick: the live candidate within scan range with the least hp that is
/// hurt or busy attacking; the first of equals.
fn pick_healing(w: &World, i: usize) -> Option<u16> {
    let scan = w.ty(i).scan_range;
    let mut best: Option<(f64, u16)> = None;
    for &(v, d) in &w.potential[i] {
        let (other, t) = (&w.units[usize::from(v)], w.ty(usize::from(v)));
        if other.hp > 0.0
            && d < scan + t.radius
            && (other.hp < t.hp || other.target.is_some())
            && best.is_none_or(|b| other.hp < b.0)
        {
            best = Some((other.hp, v));
        }
    }
    best.map(|b| b.1)
}

/// `MoveCommand.prepare_velocity`: full speed straight at `goal` (a healer at the lowest speed
/// of its candidates), no arrival test.
fn walk(w: &World, i: usize, goal: Vec2n) -> Vec2n {
    let t = w.ty(i);
    if t.speed == 0.0 {
        return Vec2n::ZERO;
    }
    let speed = match t.heals() {
        true => w.potential[i]
            .iter()
            .map(|&(v, _)| w.ty(usize::from(v)).speed)
            .reduce(|a, b| if b < a { b } else { a }),
        false => None,
    };
    let d = goal - w.units[i].pos_n();
    let dist = d.norm();
    if dist.v == 0.0 { Vec2n::ZERO } else { d.scale(Num::f64(speed.unwrap_or(t.speed))).div_scalar(dist) }
}

/// `AttackUnitCommand.prepare_velocity`: stand (and mark the unit attacking) if the target is
/// within reach and on a plane it can hit, else walk to the target's position (a float32 walk).
fn attack(w: &mut World, i: usize, target: usize) -> Vec2n {
    if within_reach(w, i, target) && w.ty(i).can_target(w.ty(target).plane) {
        w.units[i].attacking = true;
        Vec2n::ZERO
    } else {
        walk(w, i, w.units[target].pos_n())
    }
}

/// Step 5: every live unit's preferred velocity, in id order (enemies pick targets here).
pub fn prepare_velocities(w: &mut World) {
    for i in 0..w.units.len() {
        if !w.units[i].alive {
            continue;
        }
        let pref = match w.units[i].command {
            Command::None | Command::Noop | Command::Stop => Vec2n::ZERO,
            Command::Move(goal) => walk(w, i, goal),
            Command::Attack(t) => attack(w, i, usize::from(t)),
            Command::AttackMove(point) => {
                let u = &w.units[i];
                let picked = match (u.target, w.ty(i).combat) {
                    (Some(t), _) if retargets(w, i) => Some(t),
                    (None, _) if retargets(w, i) => None,
                    (None, CombatType::Damage) => pick_damage(w, i, &w.potential[i]),
                    (None, CombatType::Healing) => pick_healing(w, i),
                    (Some(t), CombatType::Damage) => Some(pick_damage(w, i, &w.priority[i]).unwrap_or(t)),
                    (Some(t), CombatType::Healing) => Some(t),
                };
                w.units[i].target = picked;
                match picked {
                    Some(t) => attack(w, i, usize::from(t)),
                    None => walk(w, i, point),
                }
            }
        };
        let u = &mut w.units[i];
        u.pref = pref;
        u.has_pref = true;
    }
}
