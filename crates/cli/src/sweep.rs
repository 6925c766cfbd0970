//! `evagen sweep plan|run|slurm`: a sweep file's runs by index (see `evagen::sweep`).

use std::path::{Path, PathBuf};
use std::process::Command;

use anyhow::{Context, Result, bail};
use clap::{Args, Subcommand};
use evagen::run::Status;
use evagen::sweep::{Planned, Progress, SlurmOptions, Sweep, slurm_script};

use crate::train::{interactive, print_outcome};

/// What `evagen sweep` does.
#[derive(Subcommand)]
pub enum SweepCommand {
    /// List every run of a sweep: index, env, algorithm, seed, progress and directory.
    Plan(PlanArgs),
    /// Run one run by index (a SLURM array task, a Kubernetes Indexed Job) or all of them in a
    /// local pool; completed runs are skipped and started ones resumed.
    Run(RunArgs),
    /// Write a SLURM batch script that runs the sweep as a job array, one task per run.
    Slurm(SlurmArgs),
}

/// Arguments of `evagen sweep plan`.
#[derive(Args)]
pub struct PlanArgs {
    /// The sweep file (e.g. `configs/tables/table1_gridworld.toml`).
    file: PathBuf,
    /// Print one JSON object per run.
    #[arg(long)]
    json: bool,
}

/// Arguments of `evagen sweep run`.
#[derive(Args)]
pub struct RunArgs {
    /// The sweep file.
    file: PathBuf,
    /// The run to do (0-based; `$SLURM_ARRAY_TASK_ID`, `$JOB_COMPLETION_INDEX`).
    #[arg(long, conflicts_with = "workers")]
    index: Option<usize>,
    /// Run every run that is not completed, this many at a time (each a child process).
    #[arg(long)]
    workers: Option<usize>,
    /// No progress bar.
    #[arg(long)]
    quiet: bool,
}

/// Arguments of `evagen sweep slurm`.
#[derive(Args)]
pub struct SlurmArgs {
    /// The sweep file (the script reads it from the directory it is written in).
    file: PathBuf,
    /// SLURM partition.
    #[arg(long)]
    partition: Option<String>,
    /// Wall-time limit per task.
    #[arg(long, default_value = "24:00:00")]
    time: String,
    /// CPUs per task (set the sweep's `threads` to match).
    #[arg(long, default_value_t = 1)]
    cpus: usize,
    /// Where to write the script (default: stdout).
    #[arg(long)]
    out: Option<PathBuf>,
}

/// Runs `evagen sweep`; returns the exit code.
pub fn run(command: &SweepCommand) -> Result<std::process::ExitCode> {
    match command {
        SweepCommand::Plan(args) => plan(args).map(|()| std::process::ExitCode::SUCCESS),
        SweepCommand::Run(args) => match (args.index, args.workers) {
            (Some(index), None) => run_index(args, index),
            (None, Some(workers)) => pool(args, workers).map(|()| std::process::ExitCode::SUCCESS),
            _ => bail!("give --index I (one run) or --workers N (all of them)"),
        },
        SweepCommand::Slurm(args) => slurm(args).map(|()| std::process::ExitCode::SUCCESS),
    }
}

fn read(file: &Path) -> Result<Sweep> {
    Sweep::read(file).with_context(|| format!("reading sweep {}", file.display()))
}

/// Prints the plan; a closed pipe (`| head`) ends it quietly.
fn plan(args: &PlanArgs) -> Result<()> {
    match write_plan(args, &mut std::io::stdout().lock()) {
        Err(e)
            if e.downcast_ref::<std::io::Error>()
                .is_some_and(|e| e.kind() == std::io::ErrorKind::BrokenPipe) =>
        {
            Ok(())
        }
        other => other,
    }
}

fn write_plan(args: &PlanArgs, out: &mut impl std::io::Write) -> Result<()> {
    let sweep = read(&args.file)?;
    let plan = sweep.plan()?;
    if !args.json {
        writeln!(
            out,
            "sweep `{}`: {} runs ({} envs × {} algorithms × {} seeds), {} env steps each",
            sweep.name,
            plan.len(),
            sweep.envs.len(),
            sweep.algos.len(),
            sweep.seeds.len(),
            sweep.steps
        )?;
    }
    for p in &plan {
        let c = &p.config;
        if args.json {
            let row = serde_json::json!({
                "index": p.index, "env": c.env, "algo": c.label(), "seed": c.seed,
                "steps": c.steps, "progress": p.progress().name(), "dir": p.dir,
            });
            writeln!(out, "{row}")?;
        } else {
            writeln!(
                out,
                "{:>5}  {:<22} {:<16} seed {:<3} {:<9} {}",
                p.index,
                c.env,
                c.label(),
                c.seed,
                p.progress().name(),
                p.dir.display()
            )?;
        }
    }
    Ok(())
}

fn run_index(args: &RunArgs, index: usize) -> Result<std::process::ExitCode> {
    let sweep = read(&args.file)?;
    let planned: Planned = sweep.planned(index)?;
    let c = &planned.config;
    eprintln!(
        "sweep `{}` run {index}: {} {} seed {} ({})",
        sweep.name,
        c.env,
        c.label(),
        c.seed,
        planned.progress().name()
    );
    let (opts, mut bar) = interactive(args.quiet)?;
    let outcome = planned
        .execute(&opts, &mut bar)
        .with_context(|| format!("run {index} of {}", args.file.display()))?;
    bar.clear();
    Ok(match outcome {
        None => {
            println!("completed already: {}", planned.dir.display());
            std::process::ExitCode::SUCCESS
        }
        Some(o) => {
            print_outcome(&o);
            match o.summary.status {
                Status::Completed => std::process::ExitCode::SUCCESS,
                Status::Interrupted => std::process::ExitCode::from(130),
            }
        }
    })
}

/// Every run that is not completed, `workers` child processes at a time, in index order. A run
/// that ends interrupted (Ctrl-C: exit status 130, its checkpoint written) stops the pool from
/// starting more; the others finish, and the next `sweep run` resumes.
fn pool(args: &RunArgs, workers: usize) -> Result<()> {
    anyhow::ensure!(workers >= 1, "--workers must be at least 1");
    let sweep = read(&args.file)?;
    let todo: Vec<Planned> =
        sweep.plan()?.into_iter().filter(|p| p.progress() != Progress::Completed).collect();
    eprintln!("sweep `{}`: {} of {} runs to do, {workers} at a time", sweep.name, todo.len(), sweep.len());
    let exe = std::env::current_exe().context("locating the evagen executable")?;
    let mut queue = todo.iter();
    let mut running: Vec<(usize, std::process::Child)> = Vec::new();
    let mut failed = Vec::new();
    let mut interrupted = false;
    loop {
        while !interrupted && running.len() < workers {
            let Some(p) = queue.next() else { break };
            let child = Command::new(&exe)
                .args(["sweep", "run"])
                .arg(&args.file)
                .args(["--index", &p.index.to_string(), "--quiet"])
                .spawn()
                .with_context(|| format!("starting run {}", p.index))?;
            eprintln!(
                "started run {} ({} {} seed {})",
                p.index,
                p.config.env,
                p.config.label(),
                p.config.seed
            );
            running.push((p.index, child));
        }
        if running.is_empty() {
            break;
        }
        std::thread::sleep(std::time::Duration::from_millis(200));
        let mut k = 0;
        while k < running.len() {
            match running[k].1.try_wait().context("waiting for a run")? {
                Some(status) => {
                    let (index, _) = running.swap_remove(k);
                    eprintln!("run {index} ended: {status}");
                    if status.code() == Some(130) {
                        interrupted = true;
                    } else if !status.success() {
                        failed.push(index);
                    }
                }
                None => k += 1,
            }
        }
    }
    if !failed.is_empty() {
        failed.sort_unstable();
        bail!("runs {failed:?} failed; `evagen sweep run {} --index I` reruns one", args.file.display());
    }
    if interrupted {
        bail!(
            "interrupted; `evagen sweep run {} --workers {workers}` resumes the sweep",
            args.file.display()
        );
    }
    Ok(())
}

fn slurm(args: &SlurmArgs) -> Result<()> {
    let sweep = read(&args.file)?;
    let workdir = std::env::current_dir().context("reading the working directory")?;
    let exe = std::env::current_exe().context("locating the evagen executable")?;
    let opts = SlurmOptions { partition: args.partition.clone(), time: args.time.clone(), cpus: args.cpus };
    let script = slurm_script(&sweep, &args.file, &workdir, &exe, &opts);
    // SLURM opens each task's log before the task runs: its directory must exist.
    std::fs::create_dir_all(&sweep.out).with_context(|| format!("creating {}", sweep.out.display()))?;
    match &args.out {
        Some(path) => {
            std::fs::write(path, &script).with_context(|| format!("writing {}", path.display()))?;
            eprintln!("wrote {} ({} array tasks): sbatch {}", path.display(), sweep.len(), path.display());
        }
        None => print!("{script}"),
    }
    Ok(())
}
