//! `evagen`: train, evaluate, compare and benchmark MARL methods on evagen's environments.

mod baseline;
mod bench;
mod envs;
mod plot;
mod render;
mod report;
mod runs;
mod signals;
mod sweep;
mod table;
mod train;

use std::process::ExitCode;

use clap::{Parser, Subcommand};

/// Decentralised multi-agent RL under partial observation: EVA-Gen and its baselines.
/// mimalloc keeps freed pages for reuse: with the system allocator a third of training time
/// went to page faults from the tensor backend's large short-lived buffers (perf, this repo's
/// `bench train`; results/ppo_gridworld.md).
#[global_allocator]
static ALLOCATOR: mimalloc::MiMalloc = mimalloc::MiMalloc;

/// evagen: decentralised multi-agent RL under partial observation — train, evaluate, compare and
/// benchmark EVA-Gen, its ablations and baselines (IPPO, MAPPO, MACE, CMiMC, ExplabOff) on
/// MACE's GridWorld, SMAC-style combat and UAV mobile-edge computing. Start with `evagen envs` and `evagen train --help`.
#[derive(Parser)]
#[command(name = "evagen", version)]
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
    /// Random and scripted policies over fixed-seed episodes: every episode metric, mean ± std.
    Baseline(baseline::BaselineArgs),
    /// Evaluation curves of runs (mean over seeds, 95% band) as a PNG or SVG.
    Plot(plot::PlotArgs),
    /// Markdown table over finished runs: every seed, mean ± std, AUC, steps to a success rate.
    Report(report::ReportArgs),
    /// Train an algorithm on an environment (or resume a run).
    Train(train::TrainArgs),
    /// Greedy evaluation of a run's newest checkpoint.
    Eval(train::EvalArgs),
    /// Print the config that `--config` files and `--set` overrides resolve to (every key; none
    /// given: the defaults).
    Config(train::ConfigCmdArgs),
    /// Grids of runs from a sweep file: list them, run one by index or all in a pool, or write a
    /// SLURM array script.
    #[command(subcommand)]
    Sweep(sweep::SweepCommand),
    /// A sweep's results in the paper's table layout (Markdown, LaTeX or CSV), with IQM,
    /// bootstrap CIs and the probability of improvement; marl-eval JSON export.
    Table(table::TableArgs),
}

#[derive(Subcommand)]
enum BenchCommand {
    /// Env-steps/s and agent-steps/s of a vectorised env under random legal actions.
    Env(bench::BenchEnvArgs),
    /// Env-steps/s of the whole training loop (rollout + PPO update).
    Train(train::BenchTrainArgs),
}

/// Runs the CLI; errors are printed with their causes (no backtrace) and exit with status 1; a
/// training run stopped by Ctrl-C or SIGTERM exits with 130 or 143, as shells expect of an
/// interrupted command.
fn main() -> ExitCode {
    match run(Cli::parse()) {
        Ok(code) => code,
        Err(e) => {
            eprintln!("error: {e:#}");
            ExitCode::FAILURE
        }
    }
}

fn run(cli: Cli) -> anyhow::Result<ExitCode> {
    let done = |r: anyhow::Result<()>| r.map(|()| ExitCode::SUCCESS);
    match cli.command {
        Command::Envs(args) => done(envs::run(&args)),
        Command::Bench(BenchCommand::Env(args)) => done(bench::run_env(&args)),
        Command::Render(args) => done(render::run(&args)),
        Command::Baseline(args) => done(baseline::run(&args)),
        Command::Report(args) => done(report::run(&args)),
        Command::Plot(args) => done(plot::run(&args)),
        Command::Train(args) => train::run_train(&args),
        Command::Eval(args) => done(train::run_eval(&args)),
        Command::Config(args) => done(train::run_config(&args)),
        Command::Bench(BenchCommand::Train(args)) => done(train::run_bench_train(&args)),
        Command::Sweep(command) => sweep::run(&command),
        Command::Table(args) => done(table::run(&args)),
    }
}
