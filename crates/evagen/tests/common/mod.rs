//! A tiny cooperative task for fast learning tests.

use evagen::envs::{EnvRng, EnvSpec, EpisodeMetrics, MultiAgentEnv, StepOutcome, Views};
use evagen::trainer::EnvFactory;

/// Corridor: 2 agents start at cell 0 of a corridor of `LEN` cells; actions 0 = left
/// (unavailable at cell 0), 1 = right (unavailable at the end), 2 = stay. The team gets +1 and
/// the episode terminates when both agents stand on the last cell; it is truncated after
/// `LIMIT` steps. An agent observes the one-hot of its own cell; the state is both one-hots
/// and the time.
pub struct Corridor {
    spec: EnvSpec,
    pos: [usize; 2],
    time: usize,
    /// Pay a NaN reward every step (to test non-finite-loss detection).
    poisoned: bool,
}

const LEN: usize = 6;
const LIMIT: usize = 16;

impl Corridor {
    pub fn new(poisoned: bool) -> Self {
        Corridor {
            spec: EnvSpec {
                name: "test/corridor".into(),
                n_agents: 2,
                obs_dim: LEN,
                state_dim: 2 * LEN + 1,
                n_actions: 3,
                episode_limit: LIMIT,
            },
            pos: [0; 2],
            time: 0,
            poisoned,
        }
    }

    fn write(&self, out: Views<'_>) {
        out.obs.fill(0.0);
        out.state.fill(0.0);
        for (i, &p) in self.pos.iter().enumerate() {
            out.obs[i * LEN + p] = 1.0;
            out.state[i * LEN + p] = 1.0;
            out.avail[i * 3..i * 3 + 3].copy_from_slice(&[p > 0, p + 1 < LEN, true]);
        }
        out.state[2 * LEN] = self.time as f32 / LIMIT as f32;
    }
}

impl MultiAgentEnv for Corridor {
    fn spec(&self) -> &EnvSpec {
        &self.spec
    }
    fn metric_names(&self) -> &'static [&'static str] {
        &["steps_at_end"]
    }
    fn reset(&mut self, _seed: u64, out: Views<'_>) {
        self.pos = [0; 2];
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
        let success = self.pos.iter().all(|&p| p == LEN - 1);
        let truncated = !success && self.time >= LIMIT;
        self.write(out);
        let reward = if self.poisoned {
            f32::NAN
        } else if success {
            1.0
        } else {
            0.0
        };
        let mut extra = [0.0; EpisodeMetrics::MAX_EXTRA];
        extra[0] = self.time as f32;
        StepOutcome {
            reward,
            terminated: success,
            truncated,
            metrics: (success || truncated).then_some(EpisodeMetrics {
                success,
                episode_return: reward,
                length: self.time as u32,
                extra,
            }),
        }
    }
    fn scripted_actions(&mut self, _rng: &mut EnvRng, actions: &mut [usize]) {
        actions.fill(1);
    }
    fn render(&self) -> image::RgbImage {
        image::RgbImage::new(1, 1)
    }
}

/// A factory of corridors (`poisoned`: with NaN rewards).
pub fn corridor(poisoned: bool) -> EnvFactory {
    std::sync::Arc::new(move || Ok(Box::new(Corridor::new(poisoned)) as Box<dyn MultiAgentEnv>))
}
