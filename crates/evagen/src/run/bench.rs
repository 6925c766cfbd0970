//! `evagen bench train`: the throughput of whole training iterations and where their time
//! goes, against this machine's measured matmul rate.

use std::time::Instant;

use serde::Serialize;

use crate::config::Config;
use crate::error::Error;
use crate::nn::kernels::gemm;
use crate::trainer::{Timing, Trainer, registry_factory};

/// Throughput of the whole training loop (rollout + update).
#[derive(Debug, Clone, Serialize)]
pub struct BenchReport {
    /// Environment.
    pub env: String,
    /// Algorithm.
    pub algo: String,
    /// Parallel envs.
    pub n_envs: usize,
    /// Steps per rollout.
    pub rollout_len: usize,
    /// Hidden width.
    pub hidden: usize,
    /// Recurrent networks.
    pub gru: bool,
    /// PPO epochs per rollout.
    pub epochs: usize,
    /// Worker threads.
    pub threads: usize,
    /// Whether the fused CPU path ran the actor-critic.
    pub fused: bool,
    /// Timed iterations (after one warm-up iteration).
    pub iterations: usize,
    /// Env steps timed.
    pub env_steps: u64,
    /// Wall seconds timed.
    pub seconds: f64,
    /// Env steps per second of the whole loop.
    pub env_steps_per_s: f64,
    /// Agent steps per second of the whole loop.
    pub agent_steps_per_s: f64,
    /// Fraction of the time spent collecting rollouts.
    pub rollout_fraction: f64,
    /// The actor-critic's matmul FLOPs per env step: acting plus the update's epochs (see
    /// [`Trainer::flops_per_env_step`]).
    pub flops_per_env_step: u64,
    /// `flops_per_env_step` × env-steps/s, in GFLOP/s.
    pub gflops: f64,
    /// This machine's single-thread f32 matmul rate (a 256³ product through the fused path's
    /// kernel), GFLOP/s: the ceiling is this times `threads`.
    pub matmul_gflops_per_thread: f64,
    /// `gflops` over the ceiling.
    pub ceiling_fraction: f64,
    /// Seconds of the timed iterations, by phase.
    pub timing: Timing,
    /// EVA-Gen's DDIM matmul FLOPs per belief sample of one agent (the compute budget C_comp).
    pub belief_flops_per_decision: Option<u64>,
}

/// Single-thread GFLOP/s of a 256 × 256 × 256 f32 product through [`gemm`], best of 5.
fn matmul_gflops() -> f64 {
    let n = 256;
    let a: Vec<f32> = (0..n * n).map(|k| (k % 7) as f32 * 0.1).collect();
    let mut c = vec![0.0; n * n];
    let best = (0..5)
        .map(|_| {
            let start = Instant::now();
            for _ in 0..8 {
                gemm(n, n, n, &a, false, &a, false, 0.0, &mut c);
            }
            start.elapsed().as_secs_f64() / 8.0
        })
        .fold(f64::INFINITY, f64::min);
    2.0 * (n * n * n) as f64 / best / 1e9
}

/// Times `iterations` training iterations of `config` (no run directory is written).
pub fn bench(config: Config, iterations: usize) -> Result<BenchReport, Error> {
    config.validate()?;
    let mut trainer = Trainer::new(config.clone(), registry_factory(&config))?;
    trainer.iterate()?;
    let start = Instant::now();
    let mut timing = Timing::default();
    for _ in 0..iterations {
        timing.add(&trainer.iterate()?.timing);
    }
    let seconds = start.elapsed().as_secs_f64();
    let env_steps = iterations as u64 * config.batch_steps();
    let sps = env_steps as f64 / seconds;
    let flops = trainer.flops_per_env_step();
    let gflops = flops as f64 * sps / 1e9;
    let per_thread = matmul_gflops();
    Ok(BenchReport {
        env: config.env.clone(),
        algo: config.label(),
        n_envs: config.n_envs,
        rollout_len: config.rollout_len,
        hidden: config.network.hidden,
        gru: config.network.gru,
        epochs: config.ppo.epochs,
        threads: config.threads,
        fused: trainer.is_fused(),
        iterations,
        env_steps,
        seconds,
        env_steps_per_s: sps,
        belief_flops_per_decision: trainer.belief_flops_per_decision(),
        agent_steps_per_s: sps * trainer.spec().n_agents as f64,
        rollout_fraction: timing.rollout_s() / seconds,
        flops_per_env_step: flops,
        gflops,
        matmul_gflops_per_thread: per_thread,
        ceiling_fraction: gflops / (per_thread * config.threads as f64),
        timing,
    })
}
