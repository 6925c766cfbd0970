//! SMAC's interface: action ids and masks, per-agent observations and the global state.
//!
//! Layouts follow oxwhirl SMAC's `get_obs_agent`, `get_state` and `get_avail_agent_actions`
//! with its defaults (`obs_all_health`, no last action or pathing grid in observations,
//! `state_last_action`), docs/specs.md §2.3–2.5:
//! - actions: 0 no-op (legal only when dead), 1 stop, 2–5 move N/S/E/W by 2, 6 + j attack
//!   enemy slot j (legal iff it is alive and within the shoot range 6);
//! - observation: `[move (4) | enemies × (attackable, dist, dx, dy, health, (shield)) |
//!   other allies × (visible, dist, dx, dy, health) | own health]`, distances over the sight
//!   range 9, a row filled only for a live unit closer than 9; all zero for a dead agent;
//! - state: `[allies × (health, cooldown, x, y) | enemies × (health, x, y, (shield)) |
//!   last actions one-hot]`, positions relative to the map centre over the map size.
//!
//! Decoys take enemy slots (after a per-episode shuffle), so they add action ids and
//! observation rows. Only the state marks them, with one extra flag per enemy row (the state
//! is privileged, as SMAC's state carries unit types when types differ).

use std::ops::Range;

use super::geom::Vec2;
use super::maps::MAP_SIZE;
use super::stressors::Perception;
use super::units::{Team, Unit};
use super::world::World;
use crate::seeding::EnvRng;

/// Observation range (SMAC `unit_sight_range` = 9, SMAClite `AGENT_SIGHT_RANGE`).
pub const SIGHT_RANGE: f32 = 9.0;
/// Centre distance within which an attack is available (SMAC `unit_shoot_range` = 6).
pub const SHOOT_RANGE: f32 = 6.0;
/// Distance of a move order (SMAC `_move_amount` = 2).
pub const MOVE_AMOUNT: f32 = 2.0;
/// Action id of the no-op.
pub const NOOP: usize = 0;
/// Action id of stop.
pub const STOP: usize = 1;
/// Action id of the first move (north); south, east and west follow, in [`DIRECTIONS`] order.
pub const MOVE_NORTH: usize = 2;
/// Action id of "attack enemy slot 0".
pub const ATTACK_0: usize = 6;
/// Unit vectors of the four moves: north, south, east, west (SMAC's order).
pub const DIRECTIONS: [Vec2; 4] =
    [Vec2::new(0.0, 1.0), Vec2::new(0.0, -1.0), Vec2::new(1.0, 0.0), Vec2::new(-1.0, 0.0)];

/// Sizes and offsets of the observation, state and action vectors of one configuration.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Layout {
    /// Number of agents.
    pub n_agents: usize,
    /// Enemy slots: real enemies plus decoys.
    pub n_enemy_slots: usize,
    /// Features of one enemy row of an observation.
    pub enemy_feats: usize,
    /// Features of one ally row of an observation.
    pub ally_feats: usize,
    /// Own features.
    pub own_feats: usize,
    /// Features of one ally row of the state.
    pub ally_state_feats: usize,
    /// Features of one enemy row of the state.
    pub enemy_state_feats: usize,
    /// Whether enemy rows carry a shield fraction (SMAC `shield_bits_enemy`: Protoss enemies).
    pub enemy_shield: bool,
    /// Whether ally rows carry a shield fraction (never on these maps).
    pub ally_shield: bool,
    /// Whether state enemy rows carry a decoy flag (when there are decoys).
    pub decoy_flag: bool,
    /// Actions per agent.
    pub n_actions: usize,
    /// Observation length.
    pub obs_dim: usize,
    /// State length.
    pub state_dim: usize,
}

impl Layout {
    /// The layout of `world`'s scenario with its decoys.
    pub(super) fn new(world: &World) -> Self {
        let s = world.scenario;
        let n_agents = s.n_allies;
        let n_enemy_slots = world.units.len() - n_agents;
        let enemy_shield = s.enemy.stats().shield > 0.0;
        let ally_shield = s.ally.stats().shield > 0.0;
        let decoy_flag = n_enemy_slots > s.n_enemies;
        let enemy_feats = 5 + usize::from(enemy_shield);
        let ally_feats = 5 + usize::from(ally_shield);
        let own_feats = 1 + usize::from(ally_shield);
        let ally_state_feats = 4 + usize::from(ally_shield);
        let enemy_state_feats = 3 + usize::from(enemy_shield) + usize::from(decoy_flag);
        let n_actions = ATTACK_0 + n_enemy_slots;
        Layout {
            n_agents,
            n_enemy_slots,
            enemy_feats,
            ally_feats,
            own_feats,
            ally_state_feats,
            enemy_state_feats,
            enemy_shield,
            ally_shield,
            decoy_flag,
            n_actions,
            obs_dim: 4 + n_enemy_slots * enemy_feats + (n_agents - 1) * ally_feats + own_feats,
            state_dim: n_agents * ally_state_feats + n_enemy_slots * enemy_state_feats + n_agents * n_actions,
        }
    }

    /// Observation range of enemy slot `j`'s row.
    pub fn enemy_row(&self, j: usize) -> Range<usize> {
        let start = 4 + j * self.enemy_feats;
        start..start + self.enemy_feats
    }

    /// Observation range of the row of the `k`-th other ally (in agent order, skipping oneself).
    pub fn ally_row(&self, k: usize) -> Range<usize> {
        let start = 4 + self.n_enemy_slots * self.enemy_feats + k * self.ally_feats;
        start..start + self.ally_feats
    }

    /// Observation range of the own features.
    pub fn own(&self) -> Range<usize> {
        self.obs_dim - self.own_feats..self.obs_dim
    }

    /// State range of agent `i`'s row.
    pub fn state_ally_row(&self, i: usize) -> Range<usize> {
        i * self.ally_state_feats..(i + 1) * self.ally_state_feats
    }

    /// State range of enemy slot `j`'s row.
    pub fn state_enemy_row(&self, j: usize) -> Range<usize> {
        let start = self.n_agents * self.ally_state_feats + j * self.enemy_state_feats;
        start..start + self.enemy_state_feats
    }

    /// State range of agent `i`'s last-action one-hot.
    pub fn state_last_action(&self, i: usize) -> Range<usize> {
        let start = self.n_agents * self.ally_state_feats
            + self.n_enemy_slots * self.enemy_state_feats
            + i * self.n_actions;
        start..start + self.n_actions
    }
}

/// Writes every agent's action mask (`[N × n_actions]`); `slots[j]` is enemy slot j's unit.
pub(super) fn write_avail(layout: &Layout, world: &World, slots: &[u8], avail: &mut [bool]) {
    let terrain = world.scenario.terrain;
    for (me, mask) in world.units.iter().zip(avail.chunks_exact_mut(layout.n_actions)) {
        mask.fill(false);
        if !me.alive() {
            mask[NOOP] = true;
            continue;
        }
        mask[STOP] = true;
        for (d, dir) in DIRECTIONS.iter().enumerate() {
            // SMAC `can_move` checks the cell half a move away.
            mask[MOVE_NORTH + d] = terrain.pathable(me.pos + *dir * (MOVE_AMOUNT / 2.0));
        }
        for (j, &u) in slots.iter().enumerate() {
            let e = &world.units[usize::from(u)];
            mask[ATTACK_0 + j] = e.alive() && me.pos.dist(e.pos) <= SHOOT_RANGE;
        }
    }
}

/// Fills one observation row of unit `other` seen by `me` (`row[0]` is already its flag); the
/// row has a sixth, shield, entry exactly when `other`'s side has shields.
fn fill_row(row: &mut [f32], me: &Unit, other: &Unit, dist: f32, p: &Perception, rng: &mut EnvRng) {
    let s = other.stats();
    let d = other.pos - me.pos;
    row[1] = p.perturb(rng, dist / SIGHT_RANGE, 0.0, 1.0);
    row[2] = p.perturb(rng, d.x / SIGHT_RANGE, -1.0, 1.0);
    row[3] = p.perturb(rng, d.y / SIGHT_RANGE, -1.0, 1.0);
    row[4] = p.perturb(rng, other.hp / s.hp, 0.0, 1.0);
    if let Some(shield) = row.get_mut(5) {
        *shield = p.perturb(rng, other.shield / s.shield, 0.0, 1.0);
    }
}

/// The distance from `me` to `other` if `me` sees it (alive and closer than the sight range).
fn seen(me: &Unit, other: &Unit) -> Option<f32> {
    let d = me.pos.dist(other.pos);
    (other.alive() && d < SIGHT_RANGE).then_some(d)
}

/// Writes every agent's observation (`[N × obs_dim]`) from the masks `avail`.
pub(super) fn write_obs(
    layout: &Layout,
    world: &World,
    slots: &[u8],
    avail: &[bool],
    perception: &Perception,
    rng: &mut EnvRng,
    obs: &mut [f32],
) {
    let n = layout.n_agents;
    let allies = &world.units[..n];
    for (i, (o, mask)) in
        obs.chunks_exact_mut(layout.obs_dim).zip(avail.chunks_exact(layout.n_actions)).enumerate()
    {
        o.fill(0.0);
        let me = &allies[i];
        if !me.alive() {
            continue;
        }
        for (d, f) in o[..4].iter_mut().enumerate() {
            *f = f32::from(mask[MOVE_NORTH + d]);
        }
        for (j, &u) in slots.iter().enumerate() {
            let e = &world.units[usize::from(u)];
            if let Some(dist) = seen(me, e).filter(|_| !perception.occluded(rng)) {
                let row = &mut o[layout.enemy_row(j)];
                row[0] = f32::from(mask[ATTACK_0 + j]);
                fill_row(row, me, e, dist, perception, rng);
            }
        }
        for (k, a) in allies.iter().enumerate().filter(|&(k, _)| k != i) {
            if let Some(dist) = seen(me, a).filter(|_| !perception.occluded(rng)) {
                let row = &mut o[layout.ally_row(k - usize::from(k > i))];
                row[0] = 1.0;
                fill_row(row, me, a, dist, perception, rng);
            }
        }
        let own = layout.own().start;
        o[own] = perception.perturb(rng, me.hp / me.stats().hp, 0.0, 1.0);
    }
}

/// Writes the global state; `last_actions[i]` is agent i's last action (≥ n_actions: none yet).
pub(super) fn write_state(
    layout: &Layout,
    world: &World,
    slots: &[u8],
    last_actions: &[usize],
    state: &mut [f32],
) {
    state.fill(0.0);
    let centre = |p: Vec2| ((p.x - MAP_SIZE / 2.0) / MAP_SIZE, (p.y - MAP_SIZE / 2.0) / MAP_SIZE);
    for (i, u) in world.units[..layout.n_agents].iter().enumerate() {
        if u.alive() {
            let s = u.stats();
            let (x, y) = centre(u.pos);
            let row = &mut state[layout.state_ally_row(i)];
            row[..4].copy_from_slice(&[
                u.hp / s.hp,
                f32::from(u.cooldown) / f32::from(s.max_period_ticks()),
                x,
                y,
            ]);
        }
    }
    for (j, &k) in slots.iter().enumerate() {
        let u = &world.units[usize::from(k)];
        if u.alive() {
            let s = u.stats();
            let (x, y) = centre(u.pos);
            let row = &mut state[layout.state_enemy_row(j)];
            row[..3].copy_from_slice(&[u.hp / s.hp, x, y]);
            if layout.enemy_shield {
                row[3] = u.shield / s.shield;
            }
            if layout.decoy_flag {
                row[layout.enemy_state_feats - 1] = f32::from(u.team == Team::Decoy);
            }
        }
    }
    for (i, &a) in last_actions.iter().enumerate() {
        if a < layout.n_actions {
            state[layout.state_last_action(i)][a] = 1.0;
        }
    }
}
