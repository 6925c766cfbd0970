//! SMAClite's agent interface (`smaclite.py › get_avail_actions`, `get_obs`, `get_state`;
//! `research/smaclite.md` §4, §12–14): action ids and masks, observations and the state.
//!
//! - actions: 0 no-op (dead agents only), 1 stop, 2–5 move north/south/east/west by 2, `6 + j`
//!   attack enemy slot j (a healer: heal agent j), legal while the target is alive and within 6
//!   of the agent's centre (float32 circle test);
//! - observation (float32): `[move (4) | enemy slots × (attackable, dist, dx, dy, hp, (shield),
//!   (type)) | other agents × (visible, dist, dx, dy, hp, (shield), (type)) | hp, (shield),
//!   (type)]`, distances over the sight range 9; a row is filled for units within 9 (KD
//!   distance); the attackable bit is recomputed from the KD distance (≤ 6); all zero for a dead
//!   agent;
//! - state: `[agents × (hp, cooldown (medivac: energy), x, y, (shield), (type)) | enemy slots ×
//!   (hp, x, y, (shield), (type), (decoy)) | last actions one-hot]`, positions relative to the
//!   map centre over the map size.
//!
//! Fractions are computed in float64 and rounded once to float32, as SMAClite stores them. The
//! decoy flag (the paper's stressor C, not SMAClite's) marks decoys in the state only.

use std::ops::Range;

use super::map::Faction;
use super::neighbours::{Finder, Planes, point_inside_circle, query};
use super::world::World;

/// Observation range (SMAClite `AGENT_SIGHT_RANGE`).
pub const SIGHT_RANGE: f64 = 9.0;
/// Centre distance within which an attack is available (`AGENT_TARGET_RANGE`).
pub const SHOOT_RANGE: f64 = 6.0;
/// Distance of a move order (`MOVE_AMOUNT`).
pub const MOVE_AMOUNT: f64 = 2.0;
/// Action id of the no-op.
pub const NOOP: usize = 0;
/// Action id of stop.
pub const STOP: usize = 1;
/// Action id of the first move (north); south, east and west follow.
pub const MOVE_NORTH: usize = 2;
/// Action id of "attack enemy slot 0".
pub const ATTACK_0: usize = 6;
/// Unit vectors of the four moves: north, south, east, west.
pub const DIRECTIONS: [[f64; 2]; 4] = [[0.0, 1.0], [0.0, -1.0], [1.0, 0.0], [-1.0, 0.0]];

/// Sizes and offsets of the observation, state and action vectors of one battle.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Layout {
    /// Number of agents.
    pub n_agents: usize,
    /// Enemy slots: real enemies plus decoys.
    pub n_enemy_slots: usize,
    /// Features of one enemy row of an observation.
    pub enemy_feats: usize,
    /// Features of one agent row of an observation.
    pub ally_feats: usize,
    /// Own features.
    pub own_feats: usize,
    /// Features of one agent row of the state.
    pub ally_state_feats: usize,
    /// Features of one enemy row of the state.
    pub enemy_state_feats: usize,
    /// Whether enemy rows carry a shield fraction (`enemy_has_shields`).
    pub enemy_shield: bool,
    /// Whether agent rows carry a shield fraction (`ally_has_shields`).
    pub ally_shield: bool,
    /// Length of the unit-type one-hot (0: none).
    pub n_types: usize,
    /// Whether state enemy rows end with a decoy flag.
    pub decoy_flag: bool,
    /// Actions per agent.
    pub n_actions: usize,
    /// Observation length.
    pub obs_dim: usize,
    /// State length.
    pub state_dim: usize,
}

impl Layout {
    /// The layout of `w` (SMAClite's `__init__`; the decoys add enemy slots).
    pub fn new(w: &World) -> Self {
        let m = &w.map;
        let n_agents = w.n_agents;
        let n_enemy_slots = w.slot_units.len();
        let (ally_shield, enemy_shield, n_types) =
            (m.ally_has_shields, m.enemy_has_shields, m.num_unit_types);
        let healers = w.agent_units.iter().filter(|&&u| w.ty(usize::from(u)).heals()).count();
        let targets = if healers > 0 { (n_agents - healers).max(n_enemy_slots) } else { n_enemy_slots };
        let enemy_feats = 5 + usize::from(enemy_shield) + n_types;
        let ally_feats = 5 + usize::from(ally_shield) + n_types;
        let own_feats = 1 + usize::from(ally_shield) + n_types;
        let decoy_flag = n_enemy_slots > w.n_enemies;
        let ally_state_feats = 4 + usize::from(ally_shield) + n_types;
        let enemy_state_feats = 3 + usize::from(enemy_shield) + n_types + usize::from(decoy_flag);
        let n_actions = ATTACK_0 + targets;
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
            n_types,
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

    /// Observation range of the row of the `k`-th other agent (in agent order, skipping oneself).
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

    /// Rows of one observation that may be seen or hidden: enemy slots, then other agents.
    pub fn n_rows(&self) -> usize {
        self.n_enemy_slots + self.n_agents - 1
    }

    /// Observation range of row `k` of [`Layout::n_rows`].
    pub fn row(&self, k: usize) -> Range<usize> {
        if k < self.n_enemy_slots { self.enemy_row(k) } else { self.ally_row(k - self.n_enemy_slots) }
    }
}

/// `__can_move`: whether the cell one unit away in direction `d` is pathable.
fn can_move(w: &World, pos: [f32; 2], d: usize) -> bool {
    let x = f64::from(pos[0]) + DIRECTIONS[d][0];
    let y = f64::from(pos[1]) + DIRECTIONS[d][1];
    // SMAClite tests y against the width and x against the height (equal on every map).
    (0.0..w.map.width as f64).contains(&y)
        && (0.0..w.map.height as f64).contains(&x)
        && w.map.terrain.normal(x as usize, y as usize)
}

/// Writes every agent's action mask (`[N × n_actions]`).
pub fn write_avail(layout: &Layout, w: &World, avail: &mut [bool]) {
    for (i, mask) in avail.chunks_exact_mut(layout.n_actions).enumerate() {
        mask.fill(false);
        let ui = usize::from(w.agent_units[i]);
        let me = &w.units[ui];
        if !me.alive {
            mask[NOOP] = true;
            continue;
        }
        mask[STOP] = true;
        for d in 0..4 {
            mask[MOVE_NORTH + d] = can_move(w, me.pos, d);
        }
        let can_target = |j: usize| {
            let t = &w.units[j];
            t.hp != 0.0 && me.hp != 0.0 && point_inside_circle(t.pos, me.pos, SHOOT_RANGE)
        };
        if w.ty(ui).heals() {
            for (k, &a) in w.agent_units.iter().enumerate() {
                let a = usize::from(a);
                // An agent index past the action count (a map with fewer enemies than
                // agents and a healer not last) is left out, where SMAClite would fail.
                if let Some(m) =
                    mask.get_mut(ATTACK_0 + k).filter(|_| a != ui && w.units[a].alive && !w.ty(a).heals())
                {
                    *m = can_target(a);
                }
            }
        } else {
            for (j, u) in w.units.iter().enumerate() {
                if u.alive && u.faction == Faction::Enemy {
                    mask[ATTACK_0 + usize::from(u.slot)] = can_target(j);
                }
            }
        }
    }
}

/// The buffers of [`Encoder::write_obs`], kept so that an observation allocates nothing.
#[derive(Debug, Clone, Default)]
pub struct Encoder {
    agents: Vec<(u16, f64)>,
    enemies: Vec<(u16, f64)>,
    attackable: Vec<bool>,
}

impl Encoder {
    /// Buffers for `layout`.
    pub fn new(layout: &Layout) -> Self {
        let n = layout.n_agents + layout.n_enemy_slots;
        Encoder {
            agents: Vec::with_capacity(n),
            enemies: Vec::with_capacity(n),
            attackable: vec![false; layout.n_actions],
        }
    }

    /// Writes every agent's observation (`[N × obs_dim]`) and which rows it sees
    /// (`[N × n_rows]`, for the occlusion stressor).
    pub fn write_obs(&mut self, layout: &Layout, w: &World, obs: &mut [f32], seen: &mut [bool]) {
        let rows = layout.n_rows();
        for (i, (o, seen)) in
            obs.chunks_exact_mut(layout.obs_dim).zip(seen.chunks_exact_mut(rows)).enumerate()
        {
            o.fill(0.0);
            seen.fill(false);
            let ui = usize::from(w.agent_units[i]);
            let me = w.units[ui];
            if !me.alive {
                continue;
            }
            query(w, Finder::Agents, ui, me.pos, SIGHT_RANGE, Planes::All, &mut self.agents);
            query(w, Finder::Enemies, ui, me.pos, SIGHT_RANGE, Planes::All, &mut self.enemies);
            // The attackable bits, from the KD distances (a healer's from the agents').
            self.attackable.fill(false);
            let heals = w.ty(ui).heals();
            for &(j, d) in if heals { &self.agents } else { &self.enemies } {
                let j = usize::from(j);
                let slot = ATTACK_0 + usize::from(w.units[j].slot);
                if let Some(bit) = self.attackable.get_mut(slot).filter(|_| j != ui) {
                    *bit = w.units[j].hp != 0.0 && me.hp != 0.0 && d <= SHOOT_RANGE;
                }
            }
            for (d, f) in o[..4].iter_mut().enumerate() {
                *f = f32::from(u8::from(can_move(w, me.pos, d)));
            }
            for &(j, dist) in &self.enemies {
                let (j, e) = (usize::from(j), &w.units[usize::from(j)]);
                if e.hp == 0.0 {
                    continue;
                }
                let slot = usize::from(e.slot);
                let row = &mut o[layout.enemy_row(slot)];
                row[0] = f32::from(u8::from(self.attackable.get(ATTACK_0 + slot).copied().unwrap_or(false)));
                fill_row(row, w, &me, j, dist, layout.enemy_shield);
                seen[slot] = true;
            }
            for &(j, dist) in &self.agents {
                let (j, a) = (usize::from(j), &w.units[usize::from(j)]);
                if j == ui || a.hp == 0.0 {
                    continue;
                }
                let k = usize::from(a.id_in_faction) - usize::from(a.id_in_faction > me.id_in_faction);
                let row = &mut o[layout.ally_row(k)];
                row[0] = 1.0;
                fill_row(row, w, &me, j, dist, layout.ally_shield);
                seen[layout.n_enemy_slots + k] = true;
            }
            let own = &mut o[layout.own()];
            let t = w.ty(ui);
            own[0] = (me.hp / t.hp) as f32;
            let mut k = 1;
            if layout.ally_shield {
                own[1] = (me.shield / t.shield) as f32;
                k = 2;
            }
            one_hot(&mut own[k..], w, ui);
        }
    }
}

/// Fills features 1.. of the observation row of unit `j` seen by `me` at KD distance `dist`.
fn fill_row(row: &mut [f32], w: &World, me: &super::world::Unit, j: usize, dist: f64, shield: bool) {
    let (u, t) = (&w.units[j], w.ty(j));
    row[1] = (dist / SIGHT_RANGE) as f32;
    row[2] = (f64::from(u.pos[0] - me.pos[0]) / SIGHT_RANGE) as f32;
    row[3] = (f64::from(u.pos[1] - me.pos[1]) / SIGHT_RANGE) as f32;
    row[4] = (u.hp / t.hp) as f32;
    let mut k = 5;
    if shield {
        row[5] = (u.shield / t.shield) as f32;
        k = 6;
    }
    one_hot(&mut row[k..], w, j);
}

/// Writes unit `j`'s type one-hot into `out` (of the map's `num_unit_types` entries, or none).
fn one_hot(out: &mut [f32], w: &World, j: usize) {
    if w.map.num_unit_types > 0 {
        out[w.map.type_ids[usize::from(w.units[j].kind)]] = 1.0;
    }
}

/// `numerator / denominator`, 0 when the denominator is 0 (where SMAClite would divide by 0).
fn fraction(numerator: f64, denominator: f64) -> f32 {
    if denominator == 0.0 { 0.0 } else { (numerator / denominator) as f32 }
}

/// Writes the global state; `last_actions[i]` is agent i's last action (≥ n_actions: none).
pub fn write_state(layout: &Layout, w: &World, last_actions: &[usize], state: &mut [f32]) {
    state.fill(0.0);
    let (width, height) = (w.map.width as f64, w.map.height as f64);
    let (cx, cy) = (width / 2.0, height / 2.0);
    let rel =
        |p: [f32; 2]| [((f64::from(p[0]) - cx) / width) as f32, ((f64::from(p[1]) - cy) / height) as f32];
    for (j, u) in w.units.iter().enumerate() {
        if !u.alive {
            continue;
        }
        let t = w.ty(j);
        let (row, start) = match u.faction {
            Faction::Ally => {
                let row = &mut state[layout.state_ally_row(usize::from(u.id_in_faction))];
                row[1] =
                    if t.heals() { fraction(u.energy, t.energy) } else { fraction(u.cooldown, t.cooldown) };
                (row, 2)
            }
            Faction::Enemy => (&mut state[layout.state_enemy_row(usize::from(u.slot))], 1),
        };
        row[0] = (u.hp / t.hp) as f32;
        row[start..start + 2].copy_from_slice(&rel(u.pos));
        let shield = if u.faction == Faction::Ally { layout.ally_shield } else { layout.enemy_shield };
        let mut k = start + 2;
        if shield {
            row[k] = (u.shield / t.shield) as f32;
            k += 1;
        }
        one_hot(&mut row[k..k + layout.n_types], w, j);
        if u.faction == Faction::Enemy && layout.decoy_flag {
            row[k + layout.n_types] = f32::from(u8::from(u.decoy));
        }
    }
    for (i, &a) in last_actions.iter().enumerate() {
        if a < layout.n_actions {
            state[layout.state_last_action(i)][a] = 1.0;
        }
    }
}
