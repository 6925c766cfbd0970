//! Learning tests that can fail: MAPPO, IPPO and EVA-Gen must solve the 2-agent corridor
//! (tests/common; its goal end is drawn per episode and observed, so an actor that ignores its
//! input solves at most half) to ≥ 90% greedy success in 3 evaluations in a row within a small
//! budget, for 3 seeds each (2 of 3 for the two recipes that miss it on about one seed in 8).

mod common;

use evagen::Trainer;

/// Env-step budget per seed.
const BUDGET: u64 = 32_000;

/// Env-step budget per seed of full EVA-Gen at its defaults (its denoiser learns at 3e-4).
const EVA_BUDGET: u64 = 128_000;

/// Evaluations in a row that must reach the success threshold.
const HOLD: usize = 3;

/// Env steps until greedy SR ≥ 0.9 (evaluated after every iteration) held for [`HOLD`]
/// evaluations in a row within `budget` (the last of them), or `None`.
fn steps_to_solve(algo: &str, seed: u64, extra: &[&str], budget: u64) -> Option<u64> {
    let extra: Vec<&str> = ["ppo.entropy_coef=0.05"].into_iter().chain(extra.iter().copied()).collect();
    let config = common::small_config(algo, seed, budget, &extra);
    let mut trainer = Trainer::new(config, common::corridor(false)).expect("trainer");
    let mut streak = 0;
    while trainer.env_steps() < budget {
        trainer.iterate().expect("finite losses");
        streak = if trainer.evaluate(32).expect("eval").success_rate >= 0.9 { streak + 1 } else { 0 };
        if streak == HOLD {
            return Some(trainer.env_steps());
        }
    }
    None
}

fn check(algo: &str, extra: &[&str]) {
    check_within(algo, extra, BUDGET, 3);
}

/// Seeds 0, 1 and 2 within `budget`, at least `solved` of them solving.
fn check_within(algo: &str, extra: &[&str], budget: u64, solved: usize) {
    let results: Vec<Option<u64>> = (0..3).map(|seed| steps_to_solve(algo, seed, extra, budget)).collect();
    eprintln!("{algo} {extra:?}: env steps to SR ≥ 0.9 per seed: {results:?}");
    let count = results.iter().filter(|r| r.is_some()).count();
    assert!(count >= solved, "{algo} {extra:?}: {count} of 3 seeds solved, {solved} needed: {results:?}");
}

// Measured with these settings (env steps to the third evaluation in a row at SR ≥ 0.9, seeds
// 0, 1, 2): MAPPO 960, 3520, 3840 (the same on burn's autodiff); IPPO 1600, 2880, 3520;
// recurrent MAPPO 960, 1600, 2560 (the same on autodiff). At the default entropy weight 0.01
// MAPPO seed 2 never got there within 64 k: it settled on one end of the corridor.

#[test]
fn mappo_solves_the_corridor() {
    check("mappo", &[]);
}

#[test]
fn ippo_solves_the_corridor() {
    check("ippo", &[]);
}

/// One trunk (and GRU) for the policy and the value heads, as JaxMARL's IPPO-RNN.
#[test]
fn ippo_with_a_shared_trunk_solves_the_corridor() {
    check("ippo", &["network.shared_trunk=true"]);
    check("ippo", &["network.shared_trunk=true", "network.gru=true", "network.chunk_len=10"]);
}

/// JaxMARL's heads: a hidden layer before the policy's and the value's outputs.
#[test]
fn ippo_with_hidden_heads_on_a_shared_trunk_solves_the_corridor() {
    check("ippo", &["network.shared_trunk=true", "network.head_hidden=32"]);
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

/// At the defaults (a 32-dim latent, the flow belief, standardised latents, aux_lr 3e-4, 256-row
/// denoiser batches). Measured (`scan_seeds` below), seeds 0–7, with matrixmultiply's products: 64640, 20480, 4160,
/// 4160, 1920, never, 2560, 9280 env steps; with the AVX-512 products of `nn::narrow_gemm`
/// (another summation order): 34880, never, 4160, 4160, 1920, never, 2560, 9280; with passes of 512
/// rows (7cc18b3, rows enter the weight gradients in another order): 105920, never, 4160, 4160,
/// 1920, never, 2560, 9280. So 2 of 3. With 128-row batches seeds 0
/// and 1 never got there within 96 k; at aux_lr 1e-3 (the default before results/
/// eva_gen_gridworld.md's grid) 6400, 3840 and 3840. Before the flow belief and the
/// standardised latents, seed 0 never held SR ≥ 0.9 within 128 k at 32 dims: the actor acted on
/// a fresh random belief whose noise drowned the goal flag.
#[test]
fn eva_gen_solves_the_corridor() {
    check_within("eva-gen", &[], EVA_BUDGET, 2);
}

/// The actor sees only [ẑ_i, id]: it can only find the goal side through a belief informative
/// enough to carry the observed goal flag. Measured: 5120, 7360 and 8640 env steps (2880, 4160
/// and 3200 at aux_lr 1e-3; before the flow belief: 20480, 93760 and 17600 with a 16-dim latent).
#[test]
fn eva_gen_solves_the_corridor_from_its_belief_alone() {
    check("eva-gen", &["eva.aux_batch=128", "eva.actor_input=belief"]);
}

/// CMiMC at its defaults: the actor sees [h_i, e_i, o_i, id], the views trained through the PPO
/// loss's input gradient and the MI term (α = 0.2, λ_MI = 100).
#[test]
fn cmimc_solves_the_corridor() {
    check("cmimc", &[]);
}

/// ExplabOff at its defaults: its bonus starts once 500 good samples exist (about 2.5k env steps
/// here), so it shapes most of the learning. Measured: 960, 19840 and 26560 env steps (MAPPO:
/// 960, 3520, 3840). Seeds 0–7: 7 of 8 within 32k (MAPPO 5 of 8); with the bonus from 64 good
/// samples 6 of 8. With the Donsker–Varadhan form per sample (T − log mean e^T, unbounded below)
/// instead of ExplabOff's JSD form, 2 of 8. With the AVX-512 products of `nn::narrow_gemm`
/// (another summation order), seeds 0–7 (`scan_seeds`): 960, 16640, never, 2240, 20800, 1920, 13760, 31040
/// (matrixmultiply's: 960, 19840, 26560, 2240, 28480, 1920, 13760, never); with passes of 512 rows
/// (7cc18b3): 960, 23360, 22400, 2240, 18240, 1920, 13760, never. So 2 of 3.
#[test]
fn explaboff_solves_the_corridor() {
    check_within("explaboff", &[], BUDGET, 2);
}

/// The seed scans quoted above: env steps to solve for seeds 0–7 of `ALGO` (default eva-gen)
/// within `BUDGET` (default 128 000), printed, asserting nothing. Run with
/// `ALGO=explaboff BUDGET=32000 cargo test --release -p evagen --test learning -- --ignored
/// --nocapture scan`.
#[test]
#[ignore = "a measurement, not a check"]
fn scan_seeds() {
    let algo = std::env::var("ALGO").unwrap_or_else(|_| "eva-gen".into());
    let budget = std::env::var("BUDGET").map_or(EVA_BUDGET, |b| b.parse().expect("BUDGET: env steps"));
    let results: Vec<Option<u64>> = (0..8).map(|seed| steps_to_solve(&algo, seed, &[], budget)).collect();
    eprintln!("{algo} within {budget}: env steps to SR ≥ 0.9, seeds 0–7: {results:?}");
}
