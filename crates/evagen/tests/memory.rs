//! Memory: a recurrent policy solves a task that needs it and a feed-forward one cannot.

mod common;

use evagen::Trainer;
use evagen::envs::{EnvRng, EnvSpec, MultiAgentEnv, StepOutcome, Views};
use evagen::trainer::EnvFactory;

/// Steps between the cue and the decision.
const DELAY: usize = 4;

/// Each of 2 agents sees its own random cue (one of 2) at t = 0 only, then blank observations,
/// then a "decide now" flag at t = [`DELAY`]; choosing its cue then earns the team 0.5. The
/// episode ends at the decision; it succeeds when both agents chose right. Without memory an
/// agent guesses (success ≤ 1/4); with it, success is 1. Observation `[cue one-hot, decide]`;
/// state `[both cues one-hot, t / DELAY]`.
struct Cue {
    spec: EnvSpec,
    cues: [usize; 2],
    time: usize,
}

impl Cue {
    fn new() -> Self {
        Cue {
            spec: EnvSpec {
                name: "test/cue".into(),
                n_agents: 2,
                obs_dim: 3,
                state_dim: 5,
                n_actions: 2,
                episode_limit: DELAY + 1,
            },
            cues: [0; 2],
            time: 0,
        }
    }

    fn write(&self, out: Views<'_>) {
        out.obs.fill(0.0);
        out.state.fill(0.0);
        for (i, &cue) in self.cues.iter().enumerate() {
            if self.time == 0 {
                out.obs[i * 3 + cue] = 1.0;
            }
            out.obs[i * 3 + 2] = f32::from(u8::from(self.time == DELAY));
            out.state[2 * i + cue] = 1.0;
        }
        out.state[4] = self.time as f32 / DELAY as f32;
        out.avail.fill(true);
    }
}

impl MultiAgentEnv for Cue {
    fn spec(&self) -> &EnvSpec {
        &self.spec
    }
    fn metric_names(&self) -> &'static [&'static str] {
        &[]
    }
    fn reset(&mut self, seed: u64, out: Views<'_>) {
        // Two bits of the episode seed (the vector env draws it at random).
        self.cues = [(seed >> 11) as usize & 1, (seed >> 37) as usize & 1];
        self.time = 0;
        self.write(out);
    }
    fn step(&mut self, actions: &[usize], out: Views<'_>) -> StepOutcome {
        let decided = self.time == DELAY;
        let right = if decided { actions.iter().zip(&self.cues).filter(|(a, c)| a == c).count() } else { 0 };
        self.time += 1;
        self.write(out);
        common::outcome(0.5 * right as f32, decided, false, right == 2, self.time)
    }
    fn scripted_actions(&mut self, _rng: &mut EnvRng, actions: &mut [usize]) {
        actions.copy_from_slice(&self.cues);
    }
    fn render(&self) -> image::RgbImage {
        image::RgbImage::new(1, 1)
    }
}

fn cue() -> EnvFactory {
    std::sync::Arc::new(|| Ok(Box::new(Cue::new()) as Box<dyn MultiAgentEnv>))
}

/// Greedy success rates (64 episodes) after each of the last `last` iterations of a
/// `budget`-step MAPPO run.
fn final_success(extra: &[&str], seed: u64, budget: u64, last: usize) -> Vec<f32> {
    let config = common::small_config("mappo", seed, budget, extra);
    let mut trainer = Trainer::new(config, cue()).expect("trainer");
    let iterations = budget / (16 * 20);
    let mut rates = Vec::new();
    for k in 0..iterations {
        trainer.iterate().expect("finite losses");
        if k + last as u64 >= iterations {
            rates.push(trainer.evaluate(64).expect("eval").success_rate);
        }
    }
    rates
}

#[test]
fn a_gru_remembers_the_cue_and_an_mlp_cannot() {
    let budget = 25_600;
    for seed in 0..2 {
        let gru = final_success(&["network.gru=true", "network.chunk_len=10"], seed, budget, 3);
        let mlp = final_success(&[], seed, budget, 3);
        eprintln!("seed {seed}: greedy SR of the last 3 evaluations: GRU {gru:?}, MLP {mlp:?}");
        assert!(gru.iter().all(|&sr| sr >= 0.9), "seed {seed}: the GRU did not learn the cue: {gru:?}");
        assert!(mlp.iter().all(|&sr| sr < 0.5), "seed {seed}: an MLP cannot remember, yet {mlp:?}");
    }
}
