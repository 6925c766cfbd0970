//! A tiny cooperative task for fast learning tests, and helpers of the test envs and runs.
// Each test binary uses a part of these.
#![allow(dead_code)]

use evagen::Config;
use evagen::envs::{EnvRng, EnvSpec, EpisodeMetrics, MultiAgentEnv, StepOutcome, Views};
use evagen::trainer::EnvFactory;

/// A test env's step outcome, with the episode's metrics on the step that ends it.
pub fn outcome(reward: f32, terminated: bool, truncated: bool, success: bool, length: usize) -> StepOutcome {
    let ends = terminated || truncated;
    let metrics = EpisodeMetrics {
        success,
        episode_return: reward,
        length: length as u32,
        extra: [0.0; EpisodeMetrics::MAX_EXTRA],
    };
    StepOutcome { reward, terminated, truncated, metrics: ends.then_some(metrics) }
}

/// A small training config of the learning tests: `algo`, `seed`, `budget` env steps, 16 envs
/// × 20 steps, 4 epochs, lr 2e-3, then the `extra` overrides.
pub fn small_config(algo: &str, seed: u64, budget: u64, extra: &[&str]) -> Config {
    let mut sets: Vec<String> = [
        format!("algo={algo}"),
        format!("seed={seed}"),
        format!("steps={budget}"),
        "n_envs=16".into(),
        "rollout_len=20".into(),
        "ppo.epochs=4".into(),
        "ppo.lr=2e-3".into(),
    ]
    .into();
    sets.extend(extra.iter().map(|s| s.to_string()));
    Config::resolve(&[], &sets).expect("valid config")
}

/// Corridor: 2 agents start in the middle cell of a corridor of `LEN` cells; each episode's
/// goal is one end of it, drawn from the episode seed. Actions 0 = left (unavailable at cell 0),
/// 1 = right (unavailable at the end), 2 = stay. The team gets +1 and the episode terminates
/// when both agents stand on the goal; it is truncated after `LIMIT` steps. An agent observes
/// the one-hot of its own cell and which end is the goal (1 = right), so a policy that ignores
/// its input solves at most half the episodes; the state is both one-hots, the goal side and
/// the time.
pub struct Corridor {
    spec: EnvSpec,
    pos: [usize; 2],
    goal: usize,
    time: usize,
    /// Pay a NaN reward every step (to test non-finite-loss detection).
    poisoned: bool,
}

const LEN: usize = 7;
const START: usize = LEN / 2;
const LIMIT: usize = 16;

impl Corridor {
    pub fn new(poisoned: bool) -> Self {
        Corridor {
            spec: EnvSpec {
                name: "test/corridor".into(),
                n_agents: 2,
                obs_dim: LEN + 1,
                state_dim: 2 * LEN + 2,
                n_actions: 3,
                episode_limit: LIMIT,
            },
            pos: [START; 2],
            goal: LEN - 1,
            time: 0,
            poisoned,
        }
    }

    fn write(&self, out: Views<'_>) {
        out.obs.fill(0.0);
        out.state.fill(0.0);
        let right = f32::from(u8::from(self.goal > 0));
        for (i, &p) in self.pos.iter().enumerate() {
            let obs = &mut out.obs[i * (LEN + 1)..(i + 1) * (LEN + 1)];
            obs[p] = 1.0;
            obs[LEN] = right;
            out.state[i * LEN + p] = 1.0;
            out.avail[i * 3..i * 3 + 3].copy_from_slice(&[p > 0, p + 1 < LEN, true]);
        }
        out.state[2 * LEN] = right;
        out.state[2 * LEN + 1] = self.time as f32 / LIMIT as f32;
    }
}

impl MultiAgentEnv for Corridor {
    fn spec(&self) -> &EnvSpec {
        &self.spec
    }
    fn metric_names(&self) -> &'static [&'static str] {
        &["steps_at_end"]
    }
    fn reset(&mut self, seed: u64, out: Views<'_>) {
        self.pos = [START; 2];
        // A bit of the episode seed (the vector env draws it at random).
        self.goal = if (seed >> 23) & 1 == 1 { LEN - 1 } else { 0 };
        self.time = 0;
        self.write(out);
    }
    fn step(&mut self, actions: &[usize], out: Views<'_>) -> StepOutcome {
        for (p, &a) in self.pos.iter_mut().zip(actions) {
            match a {
                0 => *p = p.saturating_sub(1),
                1 => *p = (*p + 1).min(LEN - 1),
                _ => {}
            }
        }
        self.time += 1;
        let success = self.pos.iter().all(|&p| p == self.goal);
        let truncated = !success && self.time >= LIMIT;
        self.write(out);
        let reward = if self.poisoned {
            f32::NAN
        } else if success {
            1.0
        } else {
            0.0
        };
        let mut out = outcome(reward, success, truncated, success, self.time);
        if let Some(m) = &mut out.metrics {
            m.extra[0] = self.time as f32;
        }
        out
    }
    fn scripted_actions(&mut self, _rng: &mut EnvRng, actions: &mut [usize]) {
        actions.fill(usize::from(self.goal > 0));
    }
    fn render(&self) -> image::RgbImage {
        image::RgbImage::new(1, 1)
    }
}

/// A factory of corridors (`poisoned`: with NaN rewards).
pub fn corridor(poisoned: bool) -> EnvFactory {
    std::sync::Arc::new(move || Ok(Box::new(Corridor::new(poisoned)) as Box<dyn MultiAgentEnv>))
}
