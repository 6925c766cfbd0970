//! The battle: SMAClite's units and its world tick (`smaclite.py › SMACliteEnv.__world_step`,
//! `research/smaclite.md` §5–7), plus the paper's decoys.
//!
//! One tick, in SMAClite's order:
//! 1. every live unit drops targets its command no longer allows ([`super::targeting`]);
//! 2. attack-moving enemies gather candidate targets (SMAClite's steps 2–4);
//! 5. every live unit turns its command into a preferred velocity (enemies pick targets here);
//! 6. ORCA turns the preferred velocities into collision-free ones ([`super::orca`]);
//! 7. the live units are shuffled by SMAClite's PCG64 stream ([`super::rng`]);
//! 8. in that order each unit moves, counts its timers down and fires ([`super::damage`]);
//! 9. units at 0 hp leave the game.
//!
//! Decoys (the paper's stressor C) are extra enemy-side units that stand still, never fight,
//! never regenerate and never count for victory; shots at them pay nothing here (the env pays a
//! separate decoy reward for the damage).

use super::map::{Faction, MapInfo};
use super::neighbours::Trees;
use super::num::{Vec2n, pow2};
use super::rng::Pcg64;
use super::stressors;
use super::terrain::Obstacle;
use super::unit_type::{Targeter, UnitType};
use super::{EnemyAi, damage, orca, targeting};
use crate::seeding::EnvRng;

/// Ticks per second (SMAClite `unit.py` `TICKS_PER_SECOND`).
pub const TICKS_PER_SECOND: f64 = 16.0;
/// Seconds per tick (`GAME_TICK_TIME` = 1/16, exact).
pub const TICK: f64 = 1.0 / TICKS_PER_SECOND;
/// Ticks per agent step (SMAClite `STEP_MUL`): one step is 0.5 s.
pub const STEP_MUL: usize = 8;
/// Gap between the units of a group (SMAClite `GROUP_BUFFER`).
const GROUP_BUFFER: f64 = 0.05;
/// Reward of winning, before scaling (`step` adds a literal 200).
pub const WIN_REWARD: f64 = 200.0;
/// Reward of each kill, before scaling (`take_damage` adds a literal 10).
pub const KILL_REWARD: f64 = 10.0;
/// The scaled dense reward of a perfect episode (`reward /= max_reward / 20`).
pub const REWARD_SCALE: f64 = 20.0;

/// A unit's order for the current step.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Command {
    /// No order yet (agents before their first step).
    None,
    /// Action 0: dead agents only.
    Noop,
    /// Stand still.
    Stop,
    /// Walk towards a fixed point (float64), never arriving: the step ends first.
    Move(Vec2n),
    /// Attack (or heal) the unit with this index.
    Attack(u16),
    /// SMAClite's scripted enemy: walk to the point, fighting what it meets.
    AttackMove(Vec2n),
}

/// One unit's state; the fields are SMAClite's `Unit` attributes.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Unit {
    /// Index of its type in the map's types.
    pub kind: u8,
    /// Side.
    pub faction: Faction,
    /// Whether it is a decoy (enemy side, stands, never fights).
    pub decoy: bool,
    /// Index within its side, in placement order.
    pub id_in_faction: u16,
    /// Enemy side: the observation row and attack action it takes (its `id_in_faction` unless
    /// decoys are shuffled among the enemies); agents: `id_in_faction`.
    pub slot: u16,
    /// Position (SMAClite keeps it in a float32 array).
    pub pos: [f32; 2],
    /// The velocity it moved with last (float32 or float64, as numpy holds it).
    pub velocity: Vec2n,
    /// This tick's preferred velocity (valid while `has_pref`).
    pub pref: Vec2n,
    /// Whether `pref` was set this tick and not yet consumed by its game step.
    pub has_pref: bool,
    /// ORCA's velocity for this tick.
    pub next_velocity: Vec2n,
    /// Health (0 once killed).
    pub hp: f64,
    /// Shield.
    pub shield: f64,
    /// Energy (medivacs).
    pub energy: f64,
    /// Healing bought with energy and not yet given (medivacs).
    pub healing_available: f64,
    /// Seconds until the weapon is ready.
    pub cooldown: f64,
    /// Seconds until the shield regenerates.
    pub shield_cooldown: f64,
    /// The order for this step.
    pub command: Command,
    /// The unit it is attacking (set by its command; read by enemies).
    pub target: Option<u16>,
    /// `target` at the start of the tick.
    pub prev_target: Option<u16>,
    /// Whether its target was within reach when velocities were prepared.
    pub attacking: bool,
    /// Whether it is in the game (SMAClite's dicts): false once dead and removed. A unit healed
    /// after its removal keeps hp > 0 but stays out (a "ghost", `research/smaclite.md` §16).
    pub alive: bool,
    /// Whether it was hit this tick.
    pub hit: bool,
    /// The unit that hit it last (read by [`EnemyAi::Retarget`]).
    pub hit_by: Option<u16>,
    /// Ticks its current target has been kept ([`EnemyAi::Retarget`]).
    pub engaged_ticks: u16,
    /// The unit it fired at during the last step (for rendering).
    pub fired_at: Option<u16>,
}

/// What one env step of SMAClite returns.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StepResult {
    /// SMAClite's dense reward: the ticks' rewards, plus 200 on a win, over `max_reward / 20`.
    pub reward: f64,
    /// No real enemy is left (also when no agent is left either: SMAClite calls that a win).
    pub won: bool,
    /// No real enemy or no agent is left.
    pub done: bool,
}

/// Every unit of one battle and SMAClite's tick over them.
#[derive(Debug, Clone)]
pub struct World {
    /// The map (its unit types are the decoys' too).
    pub map: MapInfo,
    /// Every unit in SMAClite's placement order (its `id`), then the decoys.
    pub units: Vec<Unit>,
    /// `slot_units[j]`: the enemy-side unit behind enemy slot j.
    pub slot_units: Vec<u16>,
    /// `agent_units[i]`: the unit of agent i.
    pub agent_units: Vec<u16>,
    /// Number of agents.
    pub n_agents: usize,
    /// Number of real enemies.
    pub n_enemies: usize,
    /// The map's largest unit radius (decoys have the enemies' radii).
    pub max_radius: f64,
    /// SMAClite's `max_reward`: 10 per enemy, 200, and the enemies' full health and shields.
    pub max_reward: f64,
    /// The terrain's obstacles, for ORCA.
    pub obstacles: Vec<Obstacle>,
    /// Where the enemies attack-move to.
    pub attack_point: Vec2n,
    /// How enemies pick targets.
    pub enemy_ai: EnemyAi,
    /// Health and shield removed this episode from the agents, the real enemies and the decoys.
    pub damage: Tallies,
    /// SMAClite's KD-trees.
    pub trees: Trees,
    /// Candidate targets of each unit this tick: (unit, distance).
    pub potential: Vec<Vec<(u16, f64)>>,
    /// Medivac-first candidates of each unit this tick.
    pub priority: Vec<Vec<(u16, f64)>>,
    /// The live units in id order, then shuffled: this tick's game-step order.
    pub order: Vec<u16>,
    /// Scratch space for splash queries.
    pub(super) scratch: Vec<(u16, f64)>,
    /// SMAClite's random stream.
    rng: Pcg64,
    /// Spawn positions of the map's units (placement order).
    spawn: Vec<[f32; 2]>,
    /// ORCA's line buffers.
    pub(super) lines: orca::Lines,
    /// `(r_a + r_b) ** 2` of every pair of unit types (ORCA's combined radii, squared as Python
    /// squares them).
    pub(super) combined_sq: Vec<f64>,
}

/// Health and shield removed, by side.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Tallies {
    /// From the agents.
    pub agents: f64,
    /// From the real enemies.
    pub enemies: f64,
    /// From the decoys.
    pub decoys: f64,
}

/// SMAClite's layout of one group (`__place_group`): a square grid of ⌈√n⌉ columns filled row
/// by row, 0.05 apart, centred on the group's point; enemy groups point-mirrored. Computed in
/// float64, rounded to float32 per unit.
fn place_group(map: &MapInfo, g: &super::map::Group, out: &mut Vec<(usize, [f32; 2])>) {
    let kinds: Vec<usize> = g.units.iter().flat_map(|&(t, n)| std::iter::repeat_n(t, n)).collect();
    let n = kinds.len();
    if n == 0 {
        return;
    }
    let side = (n as f64).sqrt().ceil() as usize;
    let radius = |t: usize| map.types[t].radius;
    let rows: Vec<&[usize]> = kinds.chunks(side).collect();
    let row_r: Vec<f64> = (0..side)
        .map(|b| rows.get(b).map_or(0.0, |r| r.iter().map(|&t| radius(t)).fold(0.0, f64::max)))
        .collect();
    let height = 2.0 * row_r.iter().sum::<f64>() + (side - 1) as f64 * GROUP_BUFFER;
    let width = rows.iter().map(|r| r.iter().map(|&t| map.types[t].size).sum::<f64>()).fold(0.0, f64::max);
    let m = if g.faction == Faction::Ally { 1.0 } else { -1.0 };
    let x0 = g.x - m * width / 2.0;
    let mut y = g.y - m * height / 2.0;
    let mut prev_h = 0.0;
    for (b, &r_b) in row_r.iter().enumerate() {
        let mut x = x0;
        y += m * (prev_h + r_b);
        prev_h = r_b;
        let mut prev_w = 0.0;
        for &t in rows.get(b).copied().unwrap_or(&[]) {
            x += m * (prev_w + radius(t));
            prev_w = radius(t);
            out.push((t, [x as f32, y as f32]));
            x += m * GROUP_BUFFER;
        }
        y += m * GROUP_BUFFER;
    }
}

impl Unit {
    fn new(kind: usize, t: &UnitType, faction: Faction, id_in_faction: usize, pos: [f32; 2]) -> Unit {
        Unit {
            kind: kind as u8,
            faction,
            decoy: false,
            id_in_faction: id_in_faction as u16,
            slot: id_in_faction as u16,
            pos,
            velocity: Vec2n::f32(0.0, 0.0),
            pref: Vec2n::ZERO,
            has_pref: false,
            next_velocity: Vec2n::ZERO,
            hp: t.hp,
            shield: t.shield,
            energy: t.starting_energy,
            healing_available: 0.0,
            cooldown: 0.0,
            shield_cooldown: 0.0,
            command: Command::None,
            target: None,
            prev_target: None,
            attacking: false,
            alive: true,
            hit: false,
            hit_by: None,
            engaged_ticks: 0,
            fired_at: None,
        }
    }

    /// Its position as a numpy float32 array.
    pub fn pos_n(&self) -> Vec2n {
        Vec2n::f32(self.pos[0], self.pos[1])
    }

    /// Whether it is an agent.
    pub fn is_agent(&self) -> bool {
        self.faction == Faction::Ally
    }
}

impl World {
    /// A battle on `map` with `n_decoys` decoys (units are placed by [`World::reset`]).
    pub fn new(map: MapInfo, n_decoys: usize, enemy_ai: EnemyAi) -> World {
        let mut placed = Vec::new();
        for g in &map.groups {
            place_group(&map, g, &mut placed);
        }
        let factions: Vec<Faction> = map
            .groups
            .iter()
            .flat_map(|g| std::iter::repeat_n(g.faction, g.units.iter().map(|u| u.1).sum()))
            .collect();
        let mut counts = [0usize; 2];
        let mut units: Vec<Unit> = placed
            .iter()
            .zip(&factions)
            .map(|(&(kind, pos), &faction)| {
                let side = &mut counts[usize::from(faction == Faction::Enemy)];
                *side += 1;
                Unit::new(kind, &map.types[kind], faction, *side - 1, pos)
            })
            .collect();
        // Decoys take the enemies' types in turn.
        let enemy_kinds: Vec<usize> =
            units.iter().filter(|u| !u.is_agent()).map(|u| usize::from(u.kind)).collect();
        for k in 0..n_decoys {
            let kind = enemy_kinds[k % enemy_kinds.len()];
            let mut d = Unit::new(kind, &map.types[kind], Faction::Enemy, map.n_enemies + k, [0.0, 0.0]);
            d.decoy = true;
            d.command = Command::Stop;
            units.push(d);
        }
        assert!(units.len() < usize::from(u16::MAX), "unit indices must fit in u16");
        let n = units.len();
        let health: f64 = units
            .iter()
            .filter(|u| !u.is_agent() && !u.decoy)
            .map(|u| map.types[usize::from(u.kind)].hp + map.types[usize::from(u.kind)].shield)
            .fold(0.0, |s, h| s + h);
        let max_reward = map.n_enemies as f64 * KILL_REWARD + WIN_REWARD + health;
        let slot_units = (0..map.n_enemies + n_decoys)
            .map(|j| {
                units.iter().position(|u| !u.is_agent() && usize::from(u.id_in_faction) == j).unwrap() as u16
            })
            .collect();
        let agent_units = (0..map.n_allies)
            .map(|i| {
                units.iter().position(|u| u.is_agent() && usize::from(u.id_in_faction) == i).unwrap() as u16
            })
            .collect();
        let spawn = units.iter().map(|u| u.pos).collect();
        let max_radius = map.max_unit_radius();
        let obstacles = map.terrain.obstacles();
        let obstacles_len = obstacles.len();
        let splash = map
            .types
            .iter()
            .any(|t| matches!(t.targeter, Targeter::Kamikaze { .. } | Targeter::LaserBeam { .. }));
        let combined_sq =
            map.types.iter().flat_map(|a| map.types.iter().map(move |b| pow2(a.radius + b.radius))).collect();
        let attack_point = Vec2n::f64(map.attack_point[0], map.attack_point[1]);
        let (n_agents, n_enemies) = (map.n_allies, map.n_enemies);
        World {
            map,
            units,
            slot_units,
            agent_units,
            n_agents,
            n_enemies,
            max_radius,
            max_reward,
            obstacles,
            attack_point,
            enemy_ai,
            damage: Tallies::default(),
            trees: Trees::new(n, splash),
            potential: (0..n).map(|_| Vec::with_capacity(2 * n)).collect(),
            priority: (0..n).map(|_| Vec::with_capacity(n)).collect(),
            order: Vec::with_capacity(n),
            scratch: Vec::with_capacity(n),
            rng: Pcg64::from_seed(0),
            spawn,
            lines: orca::Lines::with_capacity(n + 4 * obstacles_len),
            combined_sq,
        }
    }

    /// `(r_i + r_j) ** 2` of units `i` and `j`.
    pub fn combined_radius_sq(&self, i: usize, j: usize) -> f64 {
        self.combined_sq
            [usize::from(self.units[i].kind) * self.map.types.len() + usize::from(self.units[j].kind)]
    }

    /// The type of unit `i`.
    pub fn ty(&self, i: usize) -> &UnitType {
        &self.map.types[usize::from(self.units[i].kind)]
    }

    /// Starts a battle: SMAClite's `reset(seed=seed)` (units placed, the enemies' attack-move
    /// ordered, the shuffle stream re-seeded); decoys stand at random points of `map`'s ground
    /// drawn from `decoy_rng`, their slots shuffled among the enemies'.
    pub fn reset(&mut self, seed: u64, decoy_rng: &mut EnvRng) {
        self.rng = Pcg64::from_seed(seed);
        self.damage = Tallies::default();
        for i in 0..self.units.len() {
            let u = self.units[i];
            let t = &self.map.types[usize::from(u.kind)];
            let mut fresh = Unit::new(usize::from(u.kind), t, u.faction, usize::from(u.id_in_faction), u.pos);
            fresh.decoy = u.decoy;
            fresh.pos = match self.spawn.get(i).filter(|_| !u.decoy) {
                Some(&p) => p,
                None => stressors::decoy_position(&self.map, t.radius, &self.units[..i], decoy_rng),
            };
            fresh.command = match (u.faction, u.decoy) {
                (Faction::Ally, _) => Command::None,
                (Faction::Enemy, false) => Command::AttackMove(self.attack_point),
                (Faction::Enemy, true) => Command::Stop,
            };
            self.units[i] = fresh;
        }
        let decoys = self.units.iter().filter(|u| u.decoy).count();
        if decoys > 0 {
            use rand::seq::SliceRandom;
            // Back to the construction order first, so that the episode's order is a function
            // of its seed alone (not of the episodes before it).
            let units = &self.units;
            self.slot_units.sort_unstable_by_key(|&u| units[usize::from(u)].id_in_faction);
            self.slot_units.shuffle(decoy_rng);
        }
        for (j, &u) in self.slot_units.iter().enumerate() {
            self.units[usize::from(u)].slot = j as u16;
        }
        self.rebuild_trees();
    }

    /// Rebuilds SMAClite's KD-trees' membership (at reset and after a tick with deaths).
    fn rebuild_trees(&mut self) {
        let mut trees = std::mem::take(&mut self.trees);
        trees.rebuild(self);
        self.trees = trees;
    }

    /// Number of live agents.
    pub fn agents_alive(&self) -> usize {
        self.units.iter().filter(|u| u.alive && u.is_agent()).count()
    }

    /// Number of live real enemies.
    pub fn enemies_alive(&self) -> usize {
        self.units.iter().filter(|u| u.alive && !u.is_agent() && !u.decoy).count()
    }

    /// Number of live decoys.
    pub fn decoys_alive(&self) -> usize {
        self.units.iter().filter(|u| u.alive && u.decoy).count()
    }

    /// The unit index of agent `i`.
    pub fn agent(&self, i: usize) -> usize {
        usize::from(self.agent_units[i])
    }

    /// Gives every live agent the order of its action (SMAClite `step` and `__get_command`):
    /// 1 stop, 2–5 a move by 2 north, south, east or west, `6 + j` attack enemy slot j (a healer:
    /// heal agent j). Dead agents' actions are ignored; the caller checks legality.
    pub fn command_agents(&mut self, actions: &[usize]) {
        const DIRS: [[f64; 2]; 4] = [[0.0, 1.0], [0.0, -1.0], [1.0, 0.0], [-1.0, 0.0]];
        for (i, &a) in actions.iter().enumerate() {
            let u = self.agent_units[i];
            let i = usize::from(u);
            if !self.units[i].alive {
                continue;
            }
            let p = self.units[i].pos;
            self.units[i].command = match a {
                0 => Command::Noop,
                1 => Command::Stop,
                2..=5 => {
                    // float32 position + int64 offset: a float64 goal.
                    let d = DIRS[a - 2];
                    Command::Move(Vec2n::f64(f64::from(p[0]) + 2.0 * d[0], f64::from(p[1]) + 2.0 * d[1]))
                }
                _ if self.ty(i).heals() => Command::Attack(self.agent_units[a - 6]),
                _ => Command::Attack(self.slot_units[a - 6]),
            };
        }
    }

    /// Runs SMAClite's `step` after [`World::command_agents`]: 8 ticks, calling `observe` after
    /// each with the tick's reward, then the win bonus and the scaling.
    pub fn step(&mut self, mut observe: impl FnMut(&World, f64)) -> StepResult {
        for u in &mut self.units {
            u.fired_at = None;
        }
        let mut reward = 0.0;
        for _ in 0..STEP_MUL {
            let r = self.tick();
            observe(self, r);
            reward += r;
        }
        let won = self.enemies_alive() == 0;
        if won {
            reward += WIN_REWARD;
        }
        let done = won || self.agents_alive() == 0;
        StepResult { reward: reward / (self.max_reward / REWARD_SCALE), won, done }
    }

    /// One world tick; returns its reward (the units' rewards summed in the shuffled order).
    pub fn tick(&mut self) -> f64 {
        let mut trees = std::mem::take(&mut self.trees);
        trees.start_tick(self);
        self.trees = trees;
        targeting::clean_up(self);
        targeting::gather_candidates(self);
        targeting::prepare_velocities(self);
        orca::new_velocities(self);
        self.order.clear();
        self.order.extend((0..self.units.len() as u16).filter(|&i| self.units[usize::from(i)].alive));
        self.rng.shuffle(&mut self.order);
        self.trees.start_moves();
        let mut reward = 0.0;
        for k in 0..self.order.len() {
            reward += damage::game_step(self, usize::from(self.order[k]));
        }
        self.trees.end_moves();
        let mut died = false;
        for u in &mut self.units {
            if u.alive && u.hp == 0.0 {
                u.alive = false;
                died = true;
            }
        }
        if died {
            self.rebuild_trees();
        }
        reward
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::seeding::env_rng;

    fn world(map: &str) -> World {
        let mut w = World::new(MapInfo::built_in(map).unwrap(), 0, EnemyAi::AttackMove);
        w.reset(0, &mut env_rng(0, 0));
        w
    }

    #[test]
    fn placement_is_smaclites_in_float32() {
        // research/smaclite.md §5.1: 3m's allies and enemies.
        let w = world("3m");
        let pos: Vec<[f32; 2]> = w.units.iter().map(|u| u.pos).collect();
        let want: [[f64; 2]; 6] =
            [[8.625, 15.6], [9.425, 15.6], [8.625, 16.4], [23.375, 16.4], [22.575, 16.4], [23.375, 15.6]];
        for (p, q) in pos.iter().zip(want) {
            assert_eq!(*p, [q[0] as f32, q[1] as f32]);
        }
        // Enemies placed first get the first ids.
        let w = world("2s_vs_1sc");
        assert!(!w.units[0].is_agent() && w.units[1].is_agent());
        assert_eq!(w.agent(0), 1);
        assert_eq!(w.max_reward, 510.0);
    }

    #[test]
    fn max_reward_counts_the_enemies_health_and_shields() {
        for (map, max) in
            [("2m_vs_1z", 360.0), ("3m", 365.0), ("8m", 640.0), ("2s3z", 1020.0), ("MMM", 1015.0)]
        {
            assert_eq!(world(map).max_reward, max, "{map}");
        }
    }
}
