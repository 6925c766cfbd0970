//! Learning tests that can fail: MAPPO, IPPO and EVA-Gen must solve the 2-agent corridor
//! (tests/common) to ≥ 90% greedy success within a small budget, for 3 seeds each.

mod common;

use evagen::{Config, Trainer};

/// Env-step budget per seed.
const BUDGET: u64 = 24_000;

/// Env steps until greedy SR ≥ 0.9 (evaluated after every iteration) within `budget`, or `None`.
fn steps_to_solve(algo: &str, seed: u64, extra: &[&str], budget: u64) -> Option<u64> {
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
    let config = Config::resolve(None, &sets).expect("valid config");
    let mut trainer = Trainer::new(config, common::corridor(false)).expect("trainer");
    while trainer.env_steps() < budget {
        trainer.iterate().expect("finite losses");
        if trainer.evaluate(32).expect("eval").success_rate >= 0.9 {
            return Some(trainer.env_steps());
        }
    }
    None
}

fn check(algo: &str, extra: &[&str]) {
    check_within(algo, extra, BUDGET);
}

fn check_within(algo: &str, extra: &[&str], budget: u64) {
    let results: Vec<Option<u64>> = (0..3).map(|seed| steps_to_solve(algo, seed, extra, budget)).collect();
    eprintln!("{algo} {extra:?}: env steps to SR ≥ 0.9 per seed: {results:?}");
    assert!(results.iter().all(Option::is_some), "{algo} {extra:?} failed: {results:?}");
}

#[test]
fn mappo_solves_the_corridor() {
    check("mappo", &[]);
}

#[test]
fn ippo_solves_the_corridor() {
    check("ippo", &[]);
}

#[test]
fn recurrent_mappo_solves_the_corridor() {
    check("mappo", &["network.gru=true", "network.chunk_len=10"]);
}

/// burn's autodiff (`fused = false`), the reference path the fused kernels are checked against,
/// still trains a feed-forward and a recurrent policy.
#[test]
fn mappo_on_the_autodiff_path_solves_the_corridor() {
    check("mappo", &["fused=false"]);
    check("mappo", &["fused=false", "network.gru=true", "network.chunk_len=10"]);
}

/// Measured (fused learner): 1280, 1280 and 960 env steps, fewer than MAPPO's 5120, 1600 and
/// 3840: "greedy" EVA-Gen still acts on a sampled belief, so an untrained actor is already a
/// randomised policy (greedy SR 0.44, 0, 0 before any update, measured on burn's autodiff),
/// which un-sticks agents that a deterministic MAPPO policy leaves stuck.
#[test]
fn eva_gen_solves_the_corridor() {
    check("eva-gen", &[]);
}

/// The actor sees only [ẑ_i, id]. The corridor's optimal policy is "always right", so this
/// checks that a belief-only actor learns, not that the belief is informative (that is
/// `tests/eva.rs`, the falling belief error). Twice the budget: measured 2880, 5440 and 2560
/// env steps with the fused learner (5760, 5760 and 23680 on burn's autodiff before it).
#[test]
fn eva_gen_solves_the_corridor_from_its_belief_alone() {
    check_within(
        "eva-gen",
        &["eva.latent_dim=16", "eva.aux_batch=128", "eva.actor_input=belief"],
        2 * BUDGET,
    );
}
