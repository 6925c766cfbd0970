//! [`UavMecEnv`]: the UAV-MEC world behind the [`MultiAgentEnv`] interface, its shared reward
//! and its episode metrics.

use super::encode::{self, N_ACTIONS, Perception};
use super::world::{SLOT, World, energy_ref};
use super::{UavMecConfig, scripted};
use crate::env::{EnvError, EnvSpec, EpisodeMetrics, MultiAgentEnv, StepOutcome, Views};
use crate::seeding::EnvRng;

/// Names of [`EpisodeMetrics::extra`] for UAV-MEC, in order: task success rate over all
/// classes, per class, the LS violation rate (= 1 − sr_ls), mean latency of done tasks (ms),
/// throughput of done tasks (Mbit/s), Jain's index of the UAVs' CPU busy times, and the energy
/// per UAV (kJ).
pub const METRICS: [&str; 8] =
    ["sr", "sr_ls", "sr_lt", "vr_ls", "latency_ms", "throughput_mbps", "load_balance", "energy_kj"];

/// An episode counts as a success when at most this share of its LS tasks missed their deadline
/// (most LS tasks on time; the task-level rates are the metrics to read).
pub const SUCCESS_VR_LS: f64 = 0.5;
/// Weight β_E of the UAVs' energy (over E_ref per UAV) in the reward.
const ENERGY_WEIGHT: f64 = 0.05;
/// Penalty β_col per colliding pair (uav_bs_ctrl's 5).
const COLLISION_PENALTY: f64 = 5.0;

/// One UAV-MEC environment.
#[derive(Debug, Clone)]
pub struct UavMecEnv {
    spec: EnvSpec,
    world: World,
    perception: Perception,
    moves: Vec<usize>,
    admitted: Vec<bool>,
    episode_return: f32,
}

impl UavMecEnv {
    /// Builds the environment `name` with `config`.
    pub fn new(name: &str, config: UavMecConfig) -> Result<Self, EnvError> {
        config.validate(name)?;
        let (m, n) = (config.spec.n_uavs, config.spec.n_users);
        let world = World::new(config);
        let perception = Perception::new(config, &world);
        let spec = EnvSpec {
            name: name.to_string(),
            n_agents: m,
            obs_dim: encode::obs_dim(m),
            state_dim: encode::state_dim(m, n),
            n_actions: N_ACTIONS,
            episode_limit: config.episode_limit,
        };
        Ok(UavMecEnv {
            spec,
            world,
            perception,
            moves: vec![0; m],
            admitted: vec![false; m * n],
            episode_return: 0.0,
        })
    }

    /// The simulated world (for tests, the heuristic and rendering).
    pub fn world(&self) -> &World {
        &self.world
    }

    /// What the UAVs perceive this slot.
    pub fn perception(&self) -> &Perception {
        &self.perception
    }

    fn write_views(&mut self, out: Views<'_>) {
        let (obs_dim, n_actions) = (self.spec.obs_dim, self.spec.n_actions);
        for u in 0..self.spec.n_agents {
            self.perception.write_obs(&self.world, u, &mut out.obs[u * obs_dim..(u + 1) * obs_dim]);
            self.perception.write_avail(&self.world, u, &mut out.avail[u * n_actions..(u + 1) * n_actions]);
        }
        encode::write_state(&self.world, out.state);
    }

    /// The episode's metrics after [`World::settle`].
    fn metrics(&self) -> EpisodeMetrics {
        let w = &self.world;
        let t = &w.tally;
        let ratio = |a: u64, b: u64| if b == 0 { 1.0 } else { a as f64 / b as f64 };
        let done = t.done[0] + t.done[1];
        let sr = ratio(done, t.generated[0] + t.generated[1]);
        let (sr_ls, sr_lt) = (ratio(t.done[0], t.generated[0]), ratio(t.done[1], t.generated[1]));
        let (sum, squares) = w.uavs.iter().fold((0.0, 0.0), |(s, q), u| (s + u.busy, q + u.busy * u.busy));
        let jain = if squares > 0.0 { sum * sum / (w.uavs.len() as f64 * squares) } else { 1.0 };
        let seconds = w.slot as f64 * SLOT;
        let energy = w.uavs.iter().map(|u| u.energy).sum::<f64>() / w.uavs.len() as f64;
        let extra = [
            sr,
            sr_ls,
            sr_lt,
            1.0 - sr_ls,
            if done > 0 { 1e3 * t.latency / done as f64 } else { 0.0 },
            t.done_bits / seconds.max(1e-9) / 1e6,
            jain,
            energy / 1e3,
        ];
        let mut metrics = EpisodeMetrics {
            success: 1.0 - sr_ls <= SUCCESS_VR_LS,
            episode_return: self.episode_return,
            length: w.slot as u32,
            extra: [0.0; EpisodeMetrics::MAX_EXTRA],
        };
        for (slot, value) in metrics.extra.iter_mut().zip(extra) {
            *slot = value as f32;
        }
        metrics
    }
}

impl MultiAgentEnv for UavMecEnv {
    fn spec(&self) -> &EnvSpec {
        &self.spec
    }

    fn metric_names(&self) -> &'static [&'static str] {
        &METRICS
    }

    fn reset(&mut self, seed: u64, out: Views<'_>) {
        self.world.reset(seed);
        self.perception.reset(seed, &self.world);
        self.episode_return = 0.0;
        self.write_views(out);
    }

    /// r = (Σ values of tasks done − Σ costs of tasks failed) / N − β_E · Σ_u E_u / (E_ref · M)
    /// − β_col · colliding pairs (uavmec.md §7; task terms per user so maps compare).
    fn step(&mut self, actions: &[usize], out: Views<'_>) -> StepOutcome {
        let n = self.world.users.len();
        for (u, &action) in actions.iter().enumerate() {
            self.moves[u] = self.perception.decode(u, action, &mut self.admitted[u * n..(u + 1) * n]);
        }
        let report = self.world.step(&self.moves, &self.admitted);
        let m = self.world.uavs.len() as f64;
        let reward = report.task_value / n as f64
            - ENERGY_WEIGHT * report.energy / (energy_ref() * m)
            - COLLISION_PENALTY * report.collisions as f64;
        self.episode_return += reward as f32;
        self.perception.observe(&self.world);
        self.write_views(out);
        let truncated = self.world.slot >= self.spec.episode_limit;
        let metrics = truncated.then(|| {
            self.world.settle();
            self.metrics()
        });
        StepOutcome { reward: reward as f32, terminated: false, truncated, metrics }
    }

    fn message_loss(&self) -> f64 {
        self.world.config.message_loss
    }

    fn scripted_actions(&mut self, _rng: &mut EnvRng, actions: &mut [usize]) {
        scripted::heuristic(&self.world, &self.perception, actions);
    }

    fn render(&self) -> image::RgbImage {
        super::render::frame(&self.world)
    }

    fn legend(&self) -> &'static [(&'static str, [u8; 3])] {
        super::render::LEGEND
    }
}
