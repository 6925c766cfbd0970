//! `evagen bench env`: throughput of a vectorised environment under random legal actions.

use std::time::Instant;

use evagen_envs::env::random_legal_actions;
use evagen_envs::{VecEnv, env_rng, make_env};

/// Arguments of `evagen bench env`.
#[derive(clap::Args)]
pub struct BenchEnvArgs {
    /// Registered environment name, e.g. `pass/TCB`.
    name: String,
    /// Number of parallel envs E.
    #[arg(long, default_value_t = 64)]
    envs: usize,
    /// Vectorised steps to time (after a warm-up of a tenth as many).
    #[arg(long, default_value_t = 20_000)]
    steps: usize,
    /// Stepping threads (1 = the calling thread only).
    #[arg(long, default_value_t = 1)]
    threads: usize,
    /// Seed of envs and actions.
    #[arg(long, default_value_t = 0)]
    seed: u64,
    /// Print JSON instead of text.
    #[arg(long)]
    json: bool,
}

/// Result of one environment benchmark.
#[derive(serde::Serialize)]
struct EnvBench<'a> {
    env: &'a str,
    envs: usize,
    threads: usize,
    steps: usize,
    seconds: f64,
    env_steps_per_s: f64,
    agent_steps_per_s: f64,
    agent_steps_per_s_per_thread: f64,
    episodes: usize,
}

/// Runs `evagen bench env`.
pub fn run_env(args: &BenchEnvArgs) -> anyhow::Result<()> {
    anyhow::ensure!(
        args.envs > 0 && args.steps > 0 && args.threads > 0,
        "--envs, --steps and --threads must be positive"
    );
    let envs = (0..args.envs).map(|_| make_env(&args.name)).collect::<Result<Vec<_>, _>>()?;
    let mut venv = VecEnv::new(envs, args.seed, args.threads);
    let spec = venv.spec().clone();
    let mut rng = env_rng(args.seed, u64::MAX);
    let mut actions = vec![0; args.envs * spec.n_agents];
    let mut run = |venv: &mut VecEnv, steps: usize| {
        let mut episodes = 0;
        for _ in 0..steps {
            random_legal_actions(venv.avail(), spec.n_actions, &mut rng, &mut actions);
            episodes += venv.step(&actions).len();
        }
        episodes
    };
    run(&mut venv, args.steps / 10);
    let start = Instant::now();
    let episodes = run(&mut venv, args.steps);
    let seconds = start.elapsed().as_secs_f64();
    let env_steps = (args.steps * args.envs) as f64;
    let result = EnvBench {
        env: &args.name,
        envs: args.envs,
        threads: args.threads,
        steps: args.steps,
        seconds,
        env_steps_per_s: env_steps / seconds,
        agent_steps_per_s: env_steps * spec.n_agents as f64 / seconds,
        agent_steps_per_s_per_thread: env_steps * spec.n_agents as f64 / seconds / args.threads as f64,
        episodes,
    };
    if args.json {
        println!("{}", serde_json::to_string(&result)?);
    } else {
        println!(
            "{}: {} envs x {} steps, {} thread(s): {:.2} M env-steps/s, {:.2} M agent-steps/s ({:.2} M per thread), {} episodes in {:.3} s",
            result.env,
            result.envs,
            result.steps,
            result.threads,
            result.env_steps_per_s / 1e6,
            result.agent_steps_per_s / 1e6,
            result.agent_steps_per_s_per_thread / 1e6,
            result.episodes,
            result.seconds
        );
    }
    Ok(())
}
