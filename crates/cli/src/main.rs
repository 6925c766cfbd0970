//! `evagen`: train, evaluate, compare and benchmark MARL methods on evagen's environments.

mod bench;
mod envs;
mod render;
mod report;
mod train;

use clap::{Parser, Subcommand};

/// Decentralised multi-agent RL under partial observation: EVA-Gen and its baselines.
/// mimalloc keeps freed pages for reuse: with the system allocator a third of training time
/// went to page faults from the tensor backend's large short-lived buffers (perf, this repo's
/// `bench train`; results/ppo_gridworld.md).
#[global_allocator]
static ALLOCATOR: mimalloc::MiMalloc = mimalloc::MiMalloc;

#[derive(Parser)]
#[command(name = "evagen", version, about)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// List every registered environment and preset with its sizes.
    Envs(envs::EnvsArgs),
    /// Measure throughput.
    #[command(subcommand)]
    Bench(BenchCommand),
    /// Render one episode of an environment as an animated GIF.
    Render(render::RenderArgs),
    /// Markdown table over finished runs: every seed, mean ± std, AUC, steps to a success rate.
    Report(report::ReportArgs),
    /// Train an algorithm on an environment (or resume a run).
    Train(train::TrainArgs),
    /// Greedy evaluation of a run's newest checkpoint.
    Eval(train::EvalArgs),
}

#[derive(Subcommand)]
enum BenchCommand {
    /// Env-steps/s and agent-steps/s of a vectorised env under random legal actions.
    Env(bench::BenchEnvArgs),
    /// Env-steps/s of the whole training loop (rollout + PPO update).
    Train(train::BenchTrainArgs),
}

/// Runs the CLI; errors are printed with their causes (no backtrace) and exit with status 1.
fn main() -> std::process::ExitCode {
    match run(Cli::parse()) {
        Ok(()) => std::process::ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("error: {e:#}");
            std::process::ExitCode::FAILURE
        }
    }
}

fn run(cli: Cli) -> anyhow::Result<()> {
    match cli.command {
        Command::Envs(args) => envs::run(&args),
        Command::Bench(BenchCommand::Env(args)) => bench::run_env(&args),
        Command::Render(args) => render::run(&args),
        Command::Report(args) => report::run(&args),
        Command::Train(args) => train::run_train(&args),
        Command::Eval(args) => train::run_eval(&args),
        Command::Bench(BenchCommand::Train(args)) => train::run_bench_train(&args),
    }
}
