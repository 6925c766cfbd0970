//! [`CombatEnv`]: one SMAClite battle behind the [`MultiAgentEnv`] interface, with the paper's
//! stressors, reward modes and SMAC's step limit.

use super::encode::{self, Encoder, Layout, NOOP, STOP};
use super::scripted;
use super::stressors::Perception;
use super::world::{REWARD_SCALE, Tallies, WIN_REWARD, World};
use super::{CombatConfig, EnemyAi, RewardMode};
use crate::env::{EnvError, EnvSpec, EpisodeMetrics, MultiAgentEnv, StepOutcome, Views};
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

/// A SMAClite battle on one map.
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
    /// Observation buffers.
    encoder: Encoder,
    /// Occlusion and noise.
    perception: Perception,
    /// Where decoys stand and which slots they take.
    decoy_rng: EnvRng,
    /// The perception stressors' randomness.
    obs_rng: EnvRng,
    /// Masks written with the last views, `[N × n_actions]`.
    avail: Vec<bool>,
    /// The observation rows each agent saw with the last views, `[N × rows]`.
    seen: Vec<bool>,
    /// Each agent's last action (`usize::MAX` before the first step).
    last_actions: Vec<usize>,
    /// Steps taken in this episode.
    time: usize,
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
        let rule = config.options.enemy_ai.on(&config.map.name);
        let world = World::new(config.map.clone(), config.decoys, rule);
        let layout = Layout::new(&world);
        let win = match config.reward {
            RewardMode::Sparse { win } => win,
            RewardMode::Dense => (WIN_REWARD / (world.max_reward / REWARD_SCALE)) as f32,
        };
        let decoy_pool: f64 = world
            .units
            .iter()
            .enumerate()
            .filter(|(_, u)| u.decoy)
            .map(|(i, _)| world.ty(i).hp + world.ty(i).shield)
            .sum();
        let decoy_rate = if config.decoys > 0 { config.decoy_share * win / decoy_pool as f32 } else { 0.0 };
        let n = world.n_agents;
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
            encoder: Encoder::new(&layout),
            config,
            avail: vec![false; n * layout.n_actions],
            seen: vec![false; n * layout.n_rows()],
            last_actions: vec![usize::MAX; n],
            layout,
            world,
            decoy_rng: env_rng(0, 0),
            obs_rng: env_rng(0, 1),
            time: 0,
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
    /// The battle.
    pub fn world(&self) -> &World {
        &self.world
    }
    /// The enemy rule played (the options' resolved on this map).
    pub fn enemy_ai(&self) -> EnemyAi {
        self.world.enemy_ai
    }
    /// The masks of the last views, `[N × n_actions]`.
    pub fn avail(&self) -> &[bool] {
        &self.avail
    }
    /// Steps taken in this episode.
    pub fn time(&self) -> usize {
        self.time
    }
    /// Reward per point of decoy health or shield destroyed.
    pub fn decoy_rate(&self) -> f32 {
        self.decoy_rate
    }

    /// Starts the episode of `seed`: SMAClite's `reset(seed=seed)`, the decoys and the tallies.
    fn start_episode(&mut self, seed: u64) {
        self.decoy_rng = env_rng(seed, 0);
        self.obs_rng = env_rng(seed, 1);
        self.world.reset(seed, &mut self.decoy_rng);
        self.last_actions.fill(usize::MAX);
        self.time = 0;
        self.task_return = 0.0;
        self.decoy_return = 0.0;
    }

    /// Writes masks, observations (with the perception stressors) and the state.
    fn write_views(&mut self, out: Views<'_>) {
        let (l, w) = (&self.layout, &self.world);
        encode::write_avail(l, w, &mut self.avail);
        out.avail.copy_from_slice(&self.avail);
        self.encoder.write_obs(l, w, out.obs, &mut self.seen);
        let alive = |i: usize| w.units[usize::from(w.agent_units[i])].alive;
        self.perception.apply(l, out.obs, &self.seen, alive, &mut self.obs_rng);
        encode::write_state(l, w, &self.last_actions, out.state);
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
        let na = self.layout.n_actions;
        for (i, &a) in actions.iter().enumerate() {
            let legal = a < na && self.avail[i * na + a];
            debug_assert!(legal, "agent {i}: action {a} is not legal");
            // An illegal action counts as stop (no-op for a dead agent).
            let alive = self.world.units[usize::from(self.world.agent_units[i])].alive;
            self.last_actions[i] = match (legal, alive) {
                (true, _) => a,
                (false, true) => STOP,
                (false, false) => NOOP,
            };
        }
        self.world.command_agents(&self.last_actions);
        let before: Tallies = self.world.damage;
        let result = self.world.step(|_, _| {});
        self.time += 1;
        let terminated = result.done;
        let truncated = !terminated && self.time >= self.spec.episode_limit;
        let task = match self.config.reward {
            RewardMode::Sparse { win } => {
                if result.won {
                    win
                } else {
                    0.0
                }
            }
            RewardMode::Dense => result.reward as f32,
        };
        let decoy = ((self.world.damage.decoys - before.decoys) as f32) * self.decoy_rate;
        self.task_return += task;
        self.decoy_return += decoy;
        self.write_views(out);
        let metrics = (terminated || truncated).then(|| {
            let w = &self.world;
            let mut extra = [0.0; EpisodeMetrics::MAX_EXTRA];
            extra[..METRICS.len()].copy_from_slice(&[
                w.agents_alive() as f32,
                (w.n_enemies - w.enemies_alive()) as f32,
                (self.config.decoys - w.decoys_alive()) as f32,
                w.damage.enemies as f32,
                w.damage.agents as f32,
                self.task_return,
                self.decoy_return,
            ]);
            EpisodeMetrics {
                success: result.won,
                episode_return: self.task_return + self.decoy_return,
                length: self.time as u32,
                extra,
            }
        });
        StepOutcome { reward: task + decoy, terminated, truncated, metrics }
    }

    fn scripted_actions(&mut self, _rng: &mut EnvRng, actions: &mut [usize]) {
        let scene = scripted::Scene { world: &self.world, avail: &self.avail, layout: &self.layout };
        scripted::act(&scene, self.config.options.script, actions);
    }

    fn render(&self) -> image::RgbImage {
        super::render::frame(&self.world)
    }

    fn legend(&self) -> &'static [(&'static str, [u8; 3])] {
        super::render::LEGEND
    }
}
