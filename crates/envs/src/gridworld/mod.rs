//! MACE GridWorld (Pass, SecretRoom, MultiRoom) with the EVA-Gen paper's stressors.
//!
//! Rules follow MACE exactly (docs/specs.md §1.1): 4 actions, agents move in index order against the
//! doors of the previous step and may share cells; then switches and doors are recomputed from
//! the new positions; +100 team reward and termination when every agent is in the target area;
//! truncation at 300 steps. The stressors of the paper's Table 1 are env options
//! ([`GridConfig`]): positional drift σ, dummy triggers D, distractor coins C and the door
//! regime (✓ open, ○ latch, × hold).

mod layout;
mod render;
mod solver;

pub use layout::{CELLS, Cell, Door, GRID, Layout, SWITCH_RADIUS, Task, idx, within};

use std::sync::Arc;

use rand::{Rng, SeedableRng};
use rand_distr::{Distribution, Normal};

use crate::env::EnvError;
use crate::env::{CountKey, EnvSpec, EpisodeMetrics, MultiAgentEnv, StepOutcome, Views};
use crate::seeding::EnvRng;

/// Reward paid to the team on the step all agents reach the target (MACE).
pub const SUCCESS_REWARD: f32 = 100.0;
/// Reward of one distractor coin (low value, as in the authors' code).
pub const COIN_REWARD: f32 = 0.1;
/// Step limit (MACE `--max_timesteps 300`).
pub const EPISODE_LIMIT: usize = 300;

/// When doors are open (Table 1's accessibility column).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum DoorRegime {
    /// ✓: doors are always open.
    Open,
    /// ○: a door opens the first time its switch condition holds and stays open.
    Latch,
    /// ×: MACE's rule: a door is open exactly while its switch condition holds.
    Hold,
}

/// Options of one GridWorld environment.
#[derive(Debug, Clone, PartialEq)]
pub struct GridConfig {
    /// The map.
    pub task: Task,
    /// Door regime.
    pub doors: DoorRegime,
    /// Std of the Gaussian drift added to observed coordinates (normalised units).
    pub sigma: f32,
    /// Dummy-trigger ratio D: `round(D × switches)` dummies, at least one when D > 0.
    pub dummy_ratio: f32,
    /// Number of distractor coins C.
    pub coins: usize,
    /// Whether observations carry the "trigger nearby" flag (off only for MACE's exact env).
    pub trigger_flag: bool,
}

/// The named presets of every task: (name, door regime, σ, D, C).
const PRESETS: [(&str, DoorRegime, f32, f32, usize); 6] = [
    ("CRB", DoorRegime::Open, 0.0, 0.0, 0),
    ("PFS", DoorRegime::Open, 0.3, 0.0, 0),
    ("CAT", DoorRegime::Latch, 0.0, 0.5, 0),
    ("VMD", DoorRegime::Open, 0.0, 0.0, 50),
    ("GUD", DoorRegime::Hold, 0.3, 0.0, 50),
    ("TCB", DoorRegime::Hold, 0.3, 0.5, 50),
];

impl GridConfig {
    /// MACE's environment exactly: hold doors, no stressors, no trigger flag.
    pub fn mace(task: Task) -> Self {
        GridConfig {
            task,
            doors: DoorRegime::Hold,
            sigma: 0.0,
            dummy_ratio: 0.0,
            coins: 0,
            trigger_flag: false,
        }
    }

    /// The Table 1 preset `name` (CRB, PFS, CAT, VMD, GUD, TCB) or `mace` of `task`.
    pub fn preset(task: Task, name: &str) -> Option<Self> {
        if name == "mace" {
            return Some(Self::mace(task));
        }
        PRESETS.iter().find(|p| p.0 == name).map(|&(_, doors, sigma, dummy_ratio, coins)| GridConfig {
            task,
            doors,
            sigma,
            dummy_ratio,
            coins,
            trigger_flag: true,
        })
    }

    /// Number of dummy triggers this config places.
    pub fn n_dummies(&self, n_switches: usize) -> usize {
        if self.dummy_ratio > 0.0 {
            ((self.dummy_ratio * n_switches as f32).round() as usize).max(1)
        } else {
            0
        }
    }
}

/// Every GridWorld registry name.
pub fn preset_names() -> Vec<String> {
    let presets = PRESETS.iter().map(|p| p.0).chain(["mace"]);
    Task::ALL.iter().flat_map(|t| presets.clone().map(move |p| format!("{}/{p}", t.key()))).collect()
}

/// Builds the GridWorld env registered as `name`, or `None` if the name is not a GridWorld one.
pub fn build(name: &str) -> Option<Result<Box<dyn crate::MultiAgentEnv>, EnvError>> {
    let (task, preset) = name.split_once('/')?;
    let task = *Task::ALL.iter().find(|t| t.key() == task)?;
    let config = GridConfig::preset(task, preset)?;
    Some(GridWorld::new(name, config).map(|e| Box::new(e) as Box<dyn crate::MultiAgentEnv>))
}

/// Indices into [`EpisodeMetrics::extra`] for GridWorld.
const METRICS: [&str; 3] = ["target_reward", "coin_reward", "coins_collected"];

/// Per-cell lookups shared by every copy of one configuration.
#[derive(Debug)]
struct Tables {
    layout: Layout,
    /// Bit k: real switch k is within [`SWITCH_RADIUS`] of the cell.
    switch_cover: Vec<u8>,
    /// Some trigger (real or dummy) is within [`SWITCH_RADIUS`] of the cell.
    trigger_near: Vec<bool>,
    /// Door index of a door cell, `u8::MAX` elsewhere.
    door_of: Vec<u8>,
    /// Dummy trigger cells.
    dummies: Vec<Cell>,
    /// Cells where coins may be placed.
    coin_sites: Vec<Cell>,
}

impl Tables {
    fn new(config: &GridConfig) -> Self {
        let layout = Layout::new(config.task);
        let dummies: Vec<Cell> = layout.dummy_sites[..config.n_dummies(layout.switches.len())].to_vec();
        let mut switch_cover = vec![0u8; CELLS];
        let mut trigger_near = vec![false; CELLS];
        let mut door_of = vec![u8::MAX; CELLS];
        for (d, door) in layout.doors.iter().enumerate() {
            for &c in &door.cells {
                door_of[idx(c)] = d as u8;
            }
        }
        let mut coin_sites = Vec::new();
        for x in 0..GRID {
            for y in 0..GRID {
                let c = (x, y);
                for (k, &s) in layout.switches.iter().enumerate() {
                    if within(c, s, SWITCH_RADIUS) {
                        switch_cover[idx(c)] |= 1 << k;
                    }
                }
                let triggers = || layout.switches.iter().chain(&dummies);
                trigger_near[idx(c)] = triggers().any(|&t| within(c, t, SWITCH_RADIUS));
                let near_trigger = triggers().any(|&(tx, ty)| tx.abs_diff(x) <= 1 && ty.abs_diff(y) <= 1);
                if !layout.walls[idx(c)] && door_of[idx(c)] == u8::MAX && !near_trigger {
                    coin_sites.push(c);
                }
            }
        }
        Tables { layout, switch_cover, trigger_near, door_of, dummies, coin_sites }
    }

    /// Whether an agent may enter `cell` when the doors in bit set `doors_open` are open.
    fn passable(&self, cell: Cell, doors_open: u32) -> bool {
        let i = idx(cell);
        let door = self.door_of[i];
        !self.layout.walls[i] && (door == u8::MAX || doors_open & (1 << door) != 0)
    }
}

/// One GridWorld environment.
#[derive(Debug)]
pub struct GridWorld {
    spec: EnvSpec,
    config: GridConfig,
    tables: Arc<Tables>,
    noise: Normal<f32>,
    rng: EnvRng,
    pos: Vec<Cell>,
    /// Bit d: door d is open.
    doors_open: u32,
    /// Bit d: door d has ever opened this episode (for [`DoorRegime::Latch`]).
    doors_latched: u32,
    switches_on: u8,
    /// Coins on a grid padded by one cell on each side (see [`padded`]), so neighbours need no bounds checks.
    coin_at: Vec<bool>,
    coins_left: usize,
    time: usize,
    target_reward: f32,
    coin_reward: f32,
}

impl GridWorld {
    /// Builds a GridWorld env named `name` from `config`.
    pub fn new(name: &str, config: GridConfig) -> Result<Self, EnvError> {
        if !(config.sigma >= 0.0 && config.sigma.is_finite()) {
            return Err(EnvError::InvalidConfig(format!(
                "{name}: drift sigma must be finite and >= 0, got {}",
                config.sigma
            )));
        }
        if !(0.0..=1.0).contains(&config.dummy_ratio) {
            return Err(EnvError::InvalidConfig(format!(
                "{name}: dummy ratio D must lie in [0, 1], got {}",
                config.dummy_ratio
            )));
        }
        if config.coins as f32 * COIN_REWARD >= SUCCESS_REWARD {
            return Err(EnvError::InvalidConfig(format!(
                "{name}: {} coins pay {} in total, which reaches the success reward {SUCCESS_REWARD}; coins must stay low-value",
                config.coins,
                config.coins as f32 * COIN_REWARD
            )));
        }
        let tables = Tables::new(&config);
        if config.coins > tables.coin_sites.len() {
            return Err(EnvError::InvalidConfig(format!(
                "{name}: {} coins do not fit on {} free cells",
                config.coins,
                tables.coin_sites.len()
            )));
        }
        let n = tables.layout.n_agents();
        let (k, s) = (tables.layout.doors.len(), tables.layout.switches.len());
        let spec = EnvSpec {
            name: name.to_string(),
            n_agents: n,
            obs_dim: 2 + k + usize::from(config.trigger_flag),
            state_dim: 2 * n + k + s + 2,
            n_actions: 4,
            episode_limit: EPISODE_LIMIT,
        };
        let mut env = GridWorld {
            spec,
            noise: Normal::new(0.0, config.sigma).expect("sigma checked above"),
            config,
            tables: Arc::new(tables),
            rng: EnvRng::seed_from_u64(0),
            pos: vec![(0, 0); n],
            doors_open: 0,
            doors_latched: 0,
            switches_on: 0,
            coin_at: vec![false; PADDED * PADDED],
            coins_left: 0,
            time: 0,
            target_reward: 0.0,
            coin_reward: 0.0,
        };
        env.start_episode(0);
        Ok(env)
    }

    /// The options this env was built with.
    pub fn config(&self) -> &GridConfig {
        &self.config
    }
    /// The static map.
    pub fn layout(&self) -> &Layout {
        &self.tables.layout
    }
    /// True agent positions.
    pub fn positions(&self) -> &[Cell] {
        &self.pos
    }
    /// Whether door `d` is open now.
    pub fn door_open(&self, d: usize) -> bool {
        self.doors_open & (1 << d) != 0
    }
    /// Whether real switch `k` is on now.
    pub fn switch_on(&self, k: usize) -> bool {
        self.switches_on & (1 << k) != 0
    }
    /// Dummy trigger cells.
    pub fn dummies(&self) -> &[Cell] {
        &self.tables.dummies
    }
    /// Whether a coin lies on `cell` now.
    pub fn coin_at(&self, cell: Cell) -> bool {
        self.coin_at[padded(cell)]
    }
    /// Steps taken in this episode.
    pub fn time(&self) -> usize {
        self.time
    }

    /// Whether an agent may enter `cell` under the current doors.
    pub fn passable(&self, cell: Cell) -> bool {
        self.tables.passable(cell, self.doors_open)
    }

    fn start_episode(&mut self, seed: u64) {
        self.rng = EnvRng::seed_from_u64(seed);
        self.pos.copy_from_slice(&self.tables.layout.starts);
        self.time = 0;
        self.target_reward = 0.0;
        self.coin_reward = 0.0;
        self.doors_latched = 0;
        self.coin_at.fill(false);
        let sites = &self.tables.coin_sites;
        let mut placed = 0;
        while placed < self.config.coins {
            let c = sites[self.rng.random_range(0..sites.len())];
            if !self.coin_at[padded(c)] {
                self.coin_at[padded(c)] = true;
                placed += 1;
            }
        }
        self.coins_left = self.config.coins;
        self.update_doors();
    }

    /// Recomputes switches from the positions and doors from the switches and the regime.
    fn update_doors(&mut self) {
        let t = &self.tables;
        self.switches_on = self.pos.iter().fold(0, |m, &c| m | t.switch_cover[idx(c)]);
        let triggered =
            t.layout.doors.iter().enumerate().fold(0u32, |m, (d, door)| {
                if door.opened_by & self.switches_on != 0 { m | 1 << d } else { m }
            });
        self.doors_latched |= triggered;
        let all = (1u32 << t.layout.doors.len()) - 1;
        self.doors_open = match self.config.doors {
            DoorRegime::Open => all,
            DoorRegime::Latch => self.doors_latched,
            DoorRegime::Hold => triggered,
        };
    }

    fn write_views(&mut self, out: Views<'_>) {
        let (n, k) = (self.pos.len(), self.tables.layout.doors.len());
        let n_sw = self.tables.layout.switches.len();
        let g = GRID as f32;
        // State: [x_i/G, y_i/G per agent | door flags | switch flags | coins left / C | t / T].
        let (positions, rest) = out.state.split_at_mut(2 * n);
        let (door_flags, rest) = rest.split_at_mut(k);
        let (switch_flags, rest) = rest.split_at_mut(n_sw);
        for (p, &(x, y)) in positions.chunks_exact_mut(2).zip(&self.pos) {
            p[0] = x as f32 / g;
            p[1] = y as f32 / g;
        }
        write_bits(self.doors_open, door_flags);
        write_bits(u32::from(self.switches_on), switch_flags);
        rest[0] = if self.config.coins > 0 { self.coins_left as f32 / self.config.coins as f32 } else { 0.0 };
        rest[1] = self.time as f32 / EPISODE_LIMIT as f32;
        // Observation: [x/G, y/G (+ drift, clipped) | door flags | trigger flag].
        for ((o, p), &cell) in
            out.obs.chunks_exact_mut(self.spec.obs_dim).zip(positions.chunks_exact(2)).zip(&self.pos)
        {
            if self.config.sigma > 0.0 {
                o[0] = (p[0] + self.noise.sample(&mut self.rng)).clamp(0.0, 1.0);
                o[1] = (p[1] + self.noise.sample(&mut self.rng)).clamp(0.0, 1.0);
            } else {
                o[..2].copy_from_slice(p);
            }
            o[2..2 + k].copy_from_slice(door_flags);
            if self.config.trigger_flag {
                o[2 + k] = f32::from(self.tables.trigger_near[idx(cell)]);
            }
        }
        out.avail.fill(true);
    }

    /// Collects every coin within distance 1 of an agent, in agent order; returns the reward.
    fn collect_coins(&mut self) -> f32 {
        if self.coins_left == 0 {
            return 0.0;
        }
        let mut reward = 0.0;
        for &cell in &self.pos {
            let c = padded(cell);
            for near in [c, c - 1, c + 1, c - PADDED, c + PADDED] {
                if self.coin_at[near] {
                    self.coin_at[near] = false;
                    self.coins_left -= 1;
                    reward += COIN_REWARD;
                }
            }
        }
        reward
    }
}

/// Side of the padded coin grid.
const PADDED: usize = GRID + 2;

/// Index of `(x, y)` in a grid padded by one cell on each side.
fn padded((x, y): Cell) -> usize {
    (x + 1) * PADDED + y + 1
}

/// Writes bit `i` of `bits` as 0.0 / 1.0 into `out[i]`.
fn write_bits(bits: u32, out: &mut [f32]) {
    for (i, v) in out.iter_mut().enumerate() {
        *v = f32::from(bits & (1 << i) != 0);
    }
}

/// Cell reached by `action` from `(x, y)` if it stays on the grid (0 up, 1 down, 2 left, 3 right).
pub fn moved((x, y): Cell, action: usize) -> Option<Cell> {
    match action {
        0 => x.checked_sub(1).map(|x| (x, y)),
        1 => (x + 1 < GRID).then_some((x + 1, y)),
        2 => y.checked_sub(1).map(|y| (x, y)),
        3 => (y + 1 < GRID).then_some((x, y + 1)),
        _ => None,
    }
}

impl MultiAgentEnv for GridWorld {
    fn spec(&self) -> &EnvSpec {
        &self.spec
    }

    fn metric_names(&self) -> &'static [&'static str] {
        &METRICS
    }

    fn reset(&mut self, seed: u64, out: Views<'_>) {
        self.start_episode(seed);
        self.write_views(out);
    }

    fn step(&mut self, actions: &[usize], out: Views<'_>) -> StepOutcome {
        let (tables, doors_open) = (&self.tables, self.doors_open);
        for (cell, &action) in self.pos.iter_mut().zip(actions) {
            if let Some(next) = moved(*cell, action).filter(|&c| tables.passable(c, doors_open)) {
                *cell = next;
            }
        }
        self.update_doors();
        let coin = self.collect_coins();
        self.time += 1;
        let layout = &self.tables.layout;
        let terminated = self.pos.iter().all(|&c| layout.in_target(c));
        let truncated = !terminated && self.time >= EPISODE_LIMIT;
        let target = if terminated { SUCCESS_REWARD } else { 0.0 };
        self.target_reward += target;
        self.coin_reward += coin;
        self.write_views(out);
        let metrics = (terminated || truncated).then(|| {
            let mut extra = [0.0; EpisodeMetrics::MAX_EXTRA];
            extra[0] = self.target_reward;
            extra[1] = self.coin_reward;
            extra[2] = (self.config.coins - self.coins_left) as f32;
            EpisodeMetrics {
                success: terminated,
                episode_return: self.target_reward + self.coin_reward,
                length: self.time as u32,
                extra,
            }
        });
        StepOutcome { reward: target + coin, terminated, truncated, metrics }
    }

    /// The true cell (MACE counts the env's own positions, whatever the drift σ does to the
    /// observation) and the door flags the agent observes.
    fn count_keys(&self, out: &mut [CountKey]) -> bool {
        for (key, &(x, y)) in out.iter_mut().zip(&self.pos) {
            *key = CountKey { cell: (x * GRID + y) as u32, flags: self.doors_open };
        }
        true
    }

    fn scripted_actions(&mut self, _rng: &mut EnvRng, actions: &mut [usize]) {
        solver::act(self, actions);
    }

    fn render(&self) -> image::RgbImage {
        render::frame(self)
    }

    fn legend(&self) -> &'static [(&'static str, [u8; 3])] {
        render::LEGEND
    }
}
