//! MACE explores where independent PPO does not: a small hold-door task that `mace` solves
//! greedily within a budget at which `ippo`, the same learner without the bonus, never sees a
//! success.

mod common;

use evagen::envs::{CountKey, EnvRng, EnvSpec, MultiAgentEnv, StepOutcome, Views};
use evagen::trainer::EnvFactory;
use evagen::{Config, Trainer};

/// Left room: rows 0..3 × columns 0..3; the door at (1, 3); the corridor: row 1, columns 4.. .
const ROWS: usize = 3;
const COLS: usize = 24;
const WALL: usize = 3;
const DOOR_ROW: usize = 1;
/// Standing here holds the door open.
const SWITCH: (usize, usize) = (0, 0);
const START: (usize, usize) = (2, 0);
const LIMIT: usize = 40;

/// Two agents start in a 3 × 3 room whose door opens exactly while an agent stands on the
/// switch in the far corner; behind the door a 12-cell corridor leads to the goal. The team
/// gets +100 and the episode ends when an agent reaches the corridor's end: one agent must hold
/// the door for the other, who must then walk the corridor, which a random walk of 40 steps
/// almost never does. Agents move in index order against the previous step's door (MACE's
/// rule). Observation: `[row / ROWS, col / COLS, door open]`.
struct HoldDoor {
    spec: EnvSpec,
    pos: [(usize, usize); 2],
    door_open: bool,
    time: usize,
}

impl HoldDoor {
    fn new() -> Self {
        HoldDoor {
            spec: EnvSpec {
                name: "test/hold-door".into(),
                n_agents: 2,
                obs_dim: 3,
                state_dim: 5,
                n_actions: 4,
                episode_limit: LIMIT,
            },
            pos: [START; 2],
            door_open: false,
            time: 0,
        }
    }

    fn passable(&self, (r, c): (usize, usize)) -> bool {
        r < ROWS
            && (c < WALL
                || (c == WALL && r == DOOR_ROW && self.door_open)
                || (c > WALL && c < COLS && r == DOOR_ROW))
    }

    fn write(&self, out: Views<'_>) {
        let door = f32::from(u8::from(self.door_open));
        for (i, &(r, c)) in self.pos.iter().enumerate() {
            out.obs[i * 3..i * 3 + 3].copy_from_slice(&[
                r as f32 / ROWS as f32,
                c as f32 / COLS as f32,
                door,
            ]);
            out.state[2 * i] = r as f32 / ROWS as f32;
            out.state[2 * i + 1] = c as f32 / COLS as f32;
        }
        out.state[4] = door;
        out.avail.fill(true);
    }
}

impl MultiAgentEnv for HoldDoor {
    fn spec(&self) -> &EnvSpec {
        &self.spec
    }
    fn metric_names(&self) -> &'static [&'static str] {
        &[]
    }
    fn reset(&mut self, _seed: u64, out: Views<'_>) {
        self.pos = [START; 2];
        self.door_open = false;
        self.time = 0;
        self.write(out);
    }
    fn step(&mut self, actions: &[usize], out: Views<'_>) -> StepOutcome {
        for (i, &action) in actions.iter().enumerate() {
            let (r, c) = self.pos[i];
            let next = match action {
                0 => (r.wrapping_sub(1), c),
                1 => (r + 1, c),
                2 => (r, c.wrapping_sub(1)),
                _ => (r, c + 1),
            };
            if self.passable(next) {
                self.pos[i] = next;
            }
        }
        self.door_open = self.pos.contains(&SWITCH);
        self.time += 1;
        let success = self.pos.iter().any(|&(_, c)| c == COLS - 1);
        let truncated = !success && self.time >= LIMIT;
        self.write(out);
        common::outcome(if success { 100.0 } else { 0.0 }, success, truncated, success, self.time)
    }
    fn count_keys(&self, out: &mut [CountKey]) -> bool {
        for (key, &(r, c)) in out.iter_mut().zip(&self.pos) {
            *key = CountKey { cell: (r * COLS + c) as u32, flags: u32::from(self.door_open) };
        }
        true
    }
    fn scripted_actions(&mut self, _rng: &mut EnvRng, actions: &mut [usize]) {
        actions.fill(3);
    }
    fn render(&self) -> image::RgbImage {
        image::RgbImage::new(1, 1)
    }
}

fn hold_door() -> EnvFactory {
    std::sync::Arc::new(|| Ok(Box::new(HoldDoor::new()) as Box<dyn MultiAgentEnv>))
}

/// Trains `algo` for `budget` env steps (stopping once greedy SR ≥ 0.9, checked every
/// 16 k steps): (env steps to that point or `None`, training episodes that succeeded).
///
/// Advantages are not normalised (configs/ppo_gridworld.toml's sparse-reward setting): with no
/// reward the policy then stays uniform instead of drifting on normalised critic noise, so
/// `ippo` is a fair random-walk explorer and every bit of direction `mace` shows comes from its
/// bonus.
fn train(algo: &str, seed: u64, budget: u64) -> (Option<u64>, usize) {
    let sets: Vec<String> = [
        format!("algo={algo}"),
        format!("seed={seed}"),
        format!("steps={budget}"),
        "n_envs=16".into(),
        "rollout_len=40".into(),
        "ppo.epochs=4".into(),
        "ppo.lr=1e-3".into(),
        "ppo.entropy_coef=0.05".into(),
        "ppo.value_norm=false".into(),
        "ppo.advantage_norm=false".into(),
        "ppo.gae_lambda=0.97".into(),
        "network.activation=tanh".into(),
    ]
    .into();
    let config = Config::resolve(&[], &sets).expect("valid config");
    let mut trainer = Trainer::new(config, hold_door()).expect("trainer");
    let mut successes = 0;
    while trainer.env_steps() < budget {
        let stats = trainer.iterate().expect("finite losses");
        successes += stats.train.map_or(0, |t| (t.success_rate * t.episodes as f32).round() as usize);
        if trainer.env_steps().is_multiple_of(16_000)
            && trainer.evaluate(16).expect("eval").success_rate >= 0.9
        {
            return (Some(trainer.env_steps()), successes);
        }
    }
    (None, successes)
}

/// Measured (seeds 0, 1, 2): `mace` at greedy SR ≥ 0.9 after 64 k, 48 k and 48 k env steps;
/// `ippo` saw 0 successful episodes in 160 k on every seed.
#[test]
fn mace_solves_a_hold_door_task_on_which_ippo_never_succeeds() {
    let budget = 160_000;
    for seed in 0..3 {
        let (_, ippo_successes) = train("ippo", seed, budget);
        let (mace_solved, mace_successes) = train("mace", seed, budget);
        eprintln!(
            "seed {seed}: ippo successes {ippo_successes}; mace solved at {mace_solved:?} ({mace_successes} successes)"
        );
        assert_eq!(ippo_successes, 0, "seed {seed}: ippo found the goal without a bonus");
        assert!(mace_solved.is_some(), "seed {seed}: mace did not solve the task in {budget} env steps");
    }
}
