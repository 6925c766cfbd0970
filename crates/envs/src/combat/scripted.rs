//! Privileged scripted policies (they read the true state) for tests and rendering.
//!
//! All only ever pick legal actions and ignore decoys (they know which units are real).

use super::encode::{ATTACK_0, DIRECTIONS, Layout, MOVE_NORTH, NOOP, SIGHT_RANGE, STOP};
use super::geom::Vec2;
use super::maps::Terrain;
use super::units::{STEP_MUL, TICK};
use super::units::{Team, Unit};

/// Which scripted policy [`crate::MultiAgentEnv::scripted_actions`] runs (`combat.script`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Script {
    /// Agents attack real enemies in focus order, the weakest (health + shield) first, ties to
    /// the one nearest the team's centre, each taking the first it may attack that the shots
    /// already assigned this step do not kill. An agent that may attack nothing holds until
    /// an enemy engages, then walks towards the first enemy in focus order.
    FocusFire,
    /// Focus fire, but an agent first walks away from a shorter-ranged enemy that is about to
    /// reach it (kiting). On 2m_vs_1z the zealot then turns on the other marine, which shoots
    /// it meanwhile; on the marine maps this is plain focus fire.
    #[default]
    Kite,
    /// Every agent attacks the nearest enemy it may attack, or else walks towards the nearest
    /// enemy.
    AttackNearest,
    /// Every agent stops, every step: the enemy comes and wins.
    StandStill,
}

/// What a scripted policy reads of a battle: the true units and the agents' last masks.
#[derive(Debug, Clone, Copy)]
pub(super) struct Scene<'a> {
    /// Every unit: agents first (in agent order), then real enemies, then decoys.
    pub units: &'a [Unit],
    /// The unit index behind each enemy slot (action `ATTACK_0 + j`).
    pub slots: &'a [u8],
    /// The agents' masks, `[N × n_actions]`.
    pub avail: &'a [bool],
    /// Sizes of the agents' actions.
    pub layout: &'a Layout,
    /// The ground.
    pub terrain: Terrain,
}

/// How far a unit at full speed walks in one agent step.
fn step_travel(u: &Unit) -> f32 {
    u.stats().speed * TICK * STEP_MUL as f32
}

/// The legal move of `mask` with the highest `score` of its direction, if any move is legal.
fn best_move(mask: &[bool], score: impl Fn(Vec2) -> f32) -> Option<usize> {
    DIRECTIONS
        .iter()
        .enumerate()
        .filter(|&(d, _)| mask[MOVE_NORTH + d])
        .map(|(d, &dir)| (d, score(dir)))
        .max_by(|a, b| a.1.total_cmp(&b.1))
        .map(|(d, _)| MOVE_NORTH + d)
}

/// Live real enemies of `scene`.
fn enemies<'a>(scene: &Scene<'a>) -> impl Iterator<Item = &'a Unit> {
    scene.units.iter().filter(|e| e.team == Team::Enemy && e.alive())
}

/// The shorter-ranged enemy agent `i` should get away from now, if any ([`Script::Kite`]):
/// the nearest one if it could reach the agent within about a step (sooner if it hunts it).
fn danger(scene: &Scene<'_>, i: usize) -> Option<Vec2> {
    let me = &scene.units[i];
    let s = me.stats();
    let dist = |e: &&Unit| me.pos.dist(e.pos);
    enemies(scene)
        .filter(|e| e.stats().range < s.range)
        .min_by(|a, b| dist(a).total_cmp(&dist(b)))
        .filter(|e| {
            let hunted = if e.target == Some(i as u8) { 0.5 } else { 0.0 };
            dist(e) < e.stats().reach(s.radius) + step_travel(e) + hunted
        })
        .map(|e| e.pos)
}

/// The move that takes agent `i` away from `from`, preferring open ground.
fn retreat(scene: &Scene<'_>, i: usize, from: Vec2, mask: &[bool]) -> Option<usize> {
    let me = &scene.units[i];
    let travel = step_travel(me);
    let terrain = scene.terrain;
    best_move(mask, |dir| {
        let next = me.pos + dir * travel;
        // How far one could keep running this way (up to 6).
        let room = (1..=6).take_while(|&k| terrain.pathable(next + dir * k as f32)).count() as f32;
        next.dist(from) + 0.5 * room
    })
}

/// Health and shield one hit of `attacker` would remove from `target` (ignoring overkill).
fn hit_value(attacker: &Unit, target: &Unit) -> f32 {
    let (a, t) = (attacker.stats(), target.stats());
    let per_hit = if target.shield >= a.damage { a.damage } else { a.damage - t.armor };
    per_hit * f32::from(a.attacks)
}

/// Writes the scripted action of every agent.
pub(super) fn act(scene: &Scene<'_>, script: Script, actions: &mut [usize]) {
    match script {
        Script::FocusFire => focus_fire(scene, false, actions),
        Script::Kite => focus_fire(scene, true, actions),
        Script::AttackNearest => attack_nearest(scene, actions),
        Script::StandStill => {
            for (a, u) in actions.iter_mut().zip(scene.units) {
                *a = if u.alive() { STOP } else { NOOP };
            }
        }
    }
}

/// [`Script::AttackNearest`].
fn attack_nearest(scene: &Scene<'_>, actions: &mut [usize]) {
    let (units, na) = (scene.units, scene.layout.n_actions);
    for (i, action) in actions.iter_mut().enumerate() {
        let me = &units[i];
        let mask = &scene.avail[i * na..(i + 1) * na];
        let dist = |j: &usize| me.pos.dist(units[usize::from(scene.slots[*j])].pos);
        let real = |j: &usize| units[usize::from(scene.slots[*j])].team == Team::Enemy;
        let nearest = (0..scene.slots.len())
            .filter(real)
            .filter(|&j| mask[ATTACK_0 + j])
            .min_by(|a, b| dist(a).total_cmp(&dist(b)));
        *action = match nearest {
            _ if !me.alive() => NOOP,
            Some(j) => ATTACK_0 + j,
            None => enemies(scene)
                .min_by(|a, b| me.pos.dist(a.pos).total_cmp(&me.pos.dist(b.pos)))
                .and_then(|e| best_move(mask, |dir| dir.dot(e.pos - me.pos)))
                .unwrap_or(STOP),
        };
    }
}

/// [`Script::FocusFire`], or [`Script::Kite`] with `kite`.
fn focus_fire(scene: &Scene<'_>, kite: bool, actions: &mut [usize]) {
    let units = scene.units;
    let layout = scene.layout;
    let (n, na) = (layout.n_agents, layout.n_actions);
    let avail = scene.avail;
    let enemy = |j: usize| &units[usize::from(scene.slots[j])];
    let may_attack = |i: usize, j: usize| avail[i * na + ATTACK_0 + j];
    let live = || units[..n].iter().filter(|u| u.alive());
    let centre = live().fold(Vec2::default(), |c, u| c + u.pos) * (1.0 / live().count().max(1) as f32);
    // Live real enemies in focus order: weakest first, then nearest the team's centre. Slot
    // indices fit in a u8 (`World::new` checks), so fixed arrays hold every slot.
    let mut order = [0u8; 1 << 8];
    let mut k = 0;
    for j in 0..layout.n_enemy_slots {
        if enemy(j).team == Team::Enemy && enemy(j).alive() {
            order[k] = j as u8;
            k += 1;
        }
    }
    let order = &mut order[..k];
    let key = |j: &u8| {
        let e = enemy(usize::from(*j));
        (e.health(), centre.dist(e.pos))
    };
    order.sort_unstable_by(|a, b| key(a).partial_cmp(&key(b)).expect("finite"));
    // Health each target still has after the shots assigned so far this step.
    let mut left = [0.0f32; 1 << 8];
    for &j in order.iter() {
        left[usize::from(j)] = enemy(usize::from(j)).health();
    }
    // The fight is on once some enemy has a target: then idle agents walk in to help.
    let fighting = enemies(scene).any(|e| e.target.is_some());
    for (i, action) in actions.iter_mut().enumerate() {
        let me = &units[i];
        let mask = &avail[i * na..(i + 1) * na];
        if !me.alive() {
            *action = NOOP;
            continue;
        }
        let escape = kite.then(|| danger(scene, i).and_then(|from| retreat(scene, i, from, mask)));
        if let Some(m) = escape.flatten() {
            *action = m;
            continue;
        }
        let targets = || order.iter().map(|&j| usize::from(j)).filter(|&j| may_attack(i, j));
        // Shots are spread so that no target is shot past its death this step; an agent whose
        // weapon stays cold this step, or that finds every target covered, takes the first.
        let fires = usize::from(me.cooldown) <= STEP_MUL;
        let uncovered = targets().find(|&j| fires && left[j] > 0.0);
        let attack = uncovered.or_else(|| targets().next());
        if let Some(j) = attack {
            if fires {
                left[j] -= hit_value(me, enemy(j));
            }
            *action = ATTACK_0 + j;
            continue;
        }
        // Before the fight, hold: the attack-moving enemies walk into the agents' range, which
        // exceeds their acquisition range. Enemies out of sight are walked to.
        let focus = order.first().map(|&j| enemy(usize::from(j)));
        let approach = focus
            .filter(|e| fighting || me.pos.dist(e.pos) >= SIGHT_RANGE)
            .and_then(|e| best_move(mask, |dir| dir.dot(e.pos - me.pos)));
        *action = approach.unwrap_or(STOP);
    }
}
