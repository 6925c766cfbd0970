//! [`CombatEnv`]: one SMAC-style battle behind the [`MultiAgentEnv`] interface.

use rand::seq::SliceRandom;

use super::encode::{self, ATTACK_0, DIRECTIONS, Layout, MOVE_AMOUNT, MOVE_NORTH, NOOP, STOP};
use super::geom::Vec2;
use super::scripted;
use super::stressors::Perception;
use super::units::STEP_MUL;
use super::units::{Command, Team, Unit};
use super::world::World;
use super::{CombatConfig, CombatOptions, RewardMode};
use crate::env::EnvError;
use crate::env::{EnvSpec, EpisodeMetrics, MultiAgentEnv, StepOutcome, Views};
use crate::seeding::{EnvRng, env_rng};

/// Names of [`EpisodeMetrics::extra`] for combat, in order.
///
/// `damage_dealt` counts health and shield removed from real enemies, `damage_taken` from the
/// agents; `task_return` is the reward of the battle itself, `decoy_return` that of shooting
/// decoys (their sum is the episode return).
pub const METRICS: [&str; 7] = [
    "allies_alive",
    "enemies_killed",
    "decoys_killed",
    "damage_dealt",
    "damage_taken",
    "task_return",
    "decoy_return",
];

/// SMAC's reward for each enemy killed in dense mode (`reward_death_value`).
const KILL_REWARD: f32 = 10.0;
/// SMAC's win bonus in dense mode (`reward_win`).
const DENSE_WIN: f32 = 200.0;
/// SMAC scales dense rewards so a perfect episode sums to this (`reward_scale_rate`).
const DENSE_SCALE_RATE: f32 = 20.0;

/// Health, shield and head counts of the enemy side at one moment.
#[derive(Debug, Clone, Copy)]
struct Sides {
    /// Health plus shield of the live real enemies.
    enemy_health: f32,
    /// Health plus shield of the live decoys.
    decoy_health: f32,
    /// Live real enemies.
    enemies: usize,
    /// Live decoys.
    decoys: usize,
}

impl Sides {
    /// The enemy side of `world` now.
    fn of(world: &World) -> Self {
        Sides {
            enemy_health: world.health(Team::Enemy),
            decoy_health: world.health(Team::Decoy),
            enemies: world.alive(Team::Enemy),
            decoys: world.alive(Team::Decoy),
        }
    }
}

/// A SMAC-style battle on one of the three maps.
#[derive(Debug, Clone)]
pub struct CombatEnv {
    /// Buffer sizes and limits.
    spec: EnvSpec,
    /// The options it was built with.
    config: CombatConfig,
    /// Observation, state and action layout.
    layout: Layout,
    /// The simulated battle.
    world: World,
    /// Occlusion and noise.
    perception: Perception,
    /// The battle's randomness: attack point, decoys, slot order, tick order.
    sim_rng: EnvRng,
    /// The perception stressors' randomness.
    obs_rng: EnvRng,
    /// `slots[j]`: the unit behind enemy slot j (observation row j, action 6 + j).
    slots: Vec<u8>,
    /// Masks written with the last views, `[N × n_actions]`.
    avail: Vec<bool>,
    /// Each agent's last action (`usize::MAX` before the first step).
    last_actions: Vec<usize>,
    /// Steps taken in this episode.
    time: usize,
    /// Multiplier of SMAC's dense reward (20 / max_reward).
    dense_scale: f32,
    /// Reward per point of decoy health or shield destroyed.
    decoy_rate: f32,
    /// Battle reward summed over this episode.
    task_return: f32,
    /// Decoy reward summed over this episode.
    decoy_return: f32,
}

impl CombatEnv {
    /// Builds the env named `name` from `config`.
    pub fn new(name: &str, config: CombatConfig) -> Result<Self, EnvError> {
        config.validate(name)?;
        let scenario = config.map.scenario();
        let rules = CombatOptions { enemy_ai: config.options.enemy_ai.on(config.map), ..config.options };
        let world = World::new(scenario, config.decoys, config.cooldown_jitter, rules);
        let layout = Layout::new(&world);
        let enemy = scenario.enemy.stats();
        // SMAC `max_reward`: n_enemies · 10 + 200 + Σ (health_max + shield_max).
        let max_reward = scenario.n_enemies as f32 * (KILL_REWARD + enemy.max_health()) + DENSE_WIN;
        let dense_scale = DENSE_SCALE_RATE / max_reward;
        let win = match config.reward {
            RewardMode::Sparse { win } => win,
            RewardMode::Dense => DENSE_WIN * dense_scale,
        };
        let decoy_pool = config.decoys as f32 * enemy.max_health();
        let decoy_rate = if config.decoys > 0 { config.decoy_share * win / decoy_pool } else { 0.0 };
        let n = scenario.n_allies;
        let spec = EnvSpec {
            name: name.to_string(),
            n_agents: n,
            obs_dim: layout.obs_dim,
            state_dim: layout.state_dim,
            n_actions: layout.n_actions,
            episode_limit: config.episode_limit,
        };
        let mut env = CombatEnv {
            spec,
            perception: Perception::new(config.occlusion, config.noise),
            config,
            slots: (n..world.units.len()).map(|u| u as u8).collect(),
            avail: vec![false; n * layout.n_actions],
            last_actions: vec![usize::MAX; n],
            layout,
            world,
            sim_rng: env_rng(0, 0),
            obs_rng: env_rng(0, 1),
            time: 0,
            dense_scale,
            decoy_rate,
            task_return: 0.0,
            decoy_return: 0.0,
        };
        env.start_episode(0);
        Ok(env)
    }

    /// The options this env was built with.
    pub fn config(&self) -> &CombatConfig {
        &self.config
    }
    /// Sizes and offsets of observations, states and actions.
    pub fn layout(&self) -> &Layout {
        &self.layout
    }
    /// Every unit: agents first (in agent order), then real enemies, then decoys.
    pub fn units(&self) -> &[Unit] {
        &self.world.units
    }
    /// The unit index behind each enemy slot (observation row j, action `ATTACK_0 + j`).
    pub fn slots(&self) -> &[u8] {
        &self.slots
    }
    /// The masks of the last views, `[N × n_actions]`.
    pub fn avail(&self) -> &[bool] {
        &self.avail
    }
    /// Where the enemies attack-move to in this episode.
    pub fn attack_point(&self) -> Vec2 {
        self.world.attack_point
    }
    /// Steps taken in this episode.
    pub fn time(&self) -> usize {
        self.time
    }
    /// Reward per point of decoy health or shield destroyed.
    pub fn decoy_rate(&self) -> f32 {
        self.decoy_rate
    }

    /// Starts the episode of `seed`: randomness, units, enemy slots and tallies.
    fn start_episode(&mut self, seed: u64) {
        self.sim_rng = env_rng(seed, 0);
        self.obs_rng = env_rng(seed, 1);
        self.world.reset(&mut self.sim_rng);
        let n = self.world.n_allies();
        if self.config.decoys > 0 {
            // Decoys hide among the enemies: slot order is redrawn from the identity.
            for (k, s) in self.slots.iter_mut().enumerate() {
                *s = (n + k) as u8;
            }
            self.slots.shuffle(&mut self.sim_rng);
        }
        self.last_actions.fill(usize::MAX);
        self.time = 0;
        self.task_return = 0.0;
        self.decoy_return = 0.0;
    }

    /// Writes masks, observations and state (and keeps a copy of the masks).
    fn write_views(&mut self, out: Views<'_>) {
        let (l, w, s) = (&self.layout, &self.world, &self.slots);
        encode::write_avail(l, w, s, &mut self.avail);
        out.avail.copy_from_slice(&self.avail);
        encode::write_obs(l, w, s, &self.avail, &self.perception, &mut self.obs_rng, out.obs);
        encode::write_state(l, w, s, &self.last_actions, out.state);
    }

    /// The order agent `i` gets for `action` (an illegal action counts as stop, or no-op if dead).
    fn command(&self, i: usize, action: usize) -> (usize, Command) {
        let na = self.layout.n_actions;
        let legal = action < na && self.avail[i * na + action];
        debug_assert!(legal, "agent {i}: action {action} is not legal");
        let action = match legal {
            true => action,
            false if self.world.units[i].alive() => STOP,
            false => NOOP,
        };
        let command = match action {
            NOOP | STOP => Command::Idle,
            a if a < ATTACK_0 => {
                let dir = DIRECTIONS[a - MOVE_NORTH];
                Command::Move(self.world.units[i].pos + dir * MOVE_AMOUNT)
            }
            a => Command::Attack(self.slots[a - ATTACK_0]),
        };
        (action, command)
    }
}

impl MultiAgentEnv for CombatEnv {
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
        assert_eq!(actions.len(), self.spec.n_agents, "one action per agent");
        self.world.begin_step();
        for (i, &a) in actions.iter().enumerate() {
            let (action, command) = self.command(i, a);
            self.last_actions[i] = action;
            self.world.units[i].command = command;
        }
        let before = Sides::of(&self.world);
        for _ in 0..STEP_MUL {
            self.world.tick(&mut self.sim_rng);
        }
        let after = Sides::of(&self.world);
        self.time += 1;
        let allies = self.world.alive(Team::Ally);
        let won = after.enemies == 0 && allies > 0;
        let terminated = allies == 0 || after.enemies == 0;
        let truncated = !terminated && self.time >= self.spec.episode_limit;
        let on_win = |bonus: f32| if won { bonus } else { 0.0 };
        let task = match self.config.reward {
            RewardMode::Sparse { win } => on_win(win),
            RewardMode::Dense => {
                // SMAC `reward_battle` with `reward_only_positive`: |damage + 10 · kills|.
                let kills = (before.enemies - after.enemies) as f32;
                let battle = (before.enemy_health - after.enemy_health + KILL_REWARD * kills).abs();
                (battle + on_win(DENSE_WIN)) * self.dense_scale
            }
        };
        let decoy = (before.decoy_health - after.decoy_health) * self.decoy_rate;
        self.task_return += task;
        self.decoy_return += decoy;
        self.write_views(out);
        let metrics = (terminated || truncated).then(|| {
            let mut extra = [0.0; EpisodeMetrics::MAX_EXTRA];
            let w = &self.world;
            extra[..METRICS.len()].copy_from_slice(&[
                allies as f32,
                (w.scenario.n_enemies - after.enemies) as f32,
                (self.config.decoys - after.decoys) as f32,
                w.damage_taken[Team::Enemy.index()],
                w.damage_taken[Team::Ally.index()],
                self.task_return,
                self.decoy_return,
            ]);
            EpisodeMetrics {
                success: won,
                episode_return: self.task_return + self.decoy_return,
                length: self.time as u32,
                extra,
            }
        });
        StepOutcome { reward: task + decoy, terminated, truncated, metrics }
    }

    fn scripted_actions(&mut self, _rng: &mut EnvRng, actions: &mut [usize]) {
        let scene = scripted::Scene {
            units: &self.world.units,
            slots: &self.slots,
            avail: &self.avail,
            layout: &self.layout,
            terrain: self.world.scenario.terrain,
        };
        scripted::act(&scene, self.config.options.script, actions);
    }

    fn render(&self) -> image::RgbImage {
        super::render::frame(&self.world.units, self.world.scenario.terrain)
    }

    fn legend(&self) -> &'static [(&'static str, [u8; 3])] {
        super::render::LEGEND
    }
}
