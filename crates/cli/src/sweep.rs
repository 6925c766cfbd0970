//! `evagen sweep plan|run|slurm`: a sweep file's runs by index (see `evagen::sweep`).

use std::os::unix::process::CommandExt;
use std::path::{Path, PathBuf};
use std::process::Command;
use std::sync::{Arc, Mutex};

use anyhow::{Context, Result, bail};
use clap::{Args, Subcommand};
use evagen::sweep::{Planned, Progress, SlurmOptions, Sweep, slurm_script};
use nix::sys::signal::{Signal, kill};
use nix::unistd::Pid;

use crate::signals;
use crate::train::{exit_code, interactive, print_outcome};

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
    /// Replace runs whose directories hold other settings than the sweep's: each is moved aside
    /// to `<dir>.replaced<k>` (nothing is deleted) and started afresh.
    #[arg(long)]
    force: bool,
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
    /// Seconds before the time limit at which SLURM sends SIGTERM: the run checkpoints and the
    /// task requeues itself to resume (`--signal=B:TERM@SECONDS`).
    #[arg(long, default_value_t = 300)]
    signal_before: u32,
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
            (None, Some(workers)) => pool(args, workers),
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
        let progress = p.progress()?;
        let differs = match &progress {
            Progress::Differs(keys) => keys.clone(),
            _ => Vec::new(),
        };
        if args.json {
            let row = serde_json::json!({
                "index": p.index, "env": c.env, "algo": c.label(), "seed": c.seed,
                "steps": c.steps, "progress": progress.name(), "dir": p.dir, "differs": differs,
            });
            writeln!(out, "{row}")?;
        } else {
            writeln!(
                out,
                "{:>5}  {:<22} {:<16} seed {:<3} {:<9} {}{}",
                p.index,
                c.env,
                c.label(),
                c.seed,
                progress.name(),
                p.dir.display(),
                if differs.is_empty() { String::new() } else { format!("  ({})", differs.join("; ")) }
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
        planned.progress()?.name()
    );
    let (opts, mut bar, interrupt) = interactive(args.quiet)?;
    let outcome = planned
        .execute(&opts, &mut bar, args.force)
        .with_context(|| format!("run {index} of {}", args.file.display()))?;
    bar.clear();
    Ok(match outcome {
        None => {
            println!("completed already: {}", planned.dir.display());
            std::process::ExitCode::SUCCESS
        }
        Some(o) => {
            print_outcome(&o);
            exit_code(o.summary.status, &interrupt)
        }
    })
}

/// Every run that is not completed, `workers` child processes at a time, in index order. The
/// children run in their own process group, so a terminal's Ctrl-C reaches this process only:
/// it forwards every SIGINT and SIGTERM it gets to the running children, starts no more runs,
/// waits until each has written its checkpoint and exited, and exits with 128 + the signal, so
/// that a restart right after resumes them. A run that fails stops nothing; the others finish.
fn pool(args: &RunArgs, workers: usize) -> Result<std::process::ExitCode> {
    anyhow::ensure!(workers >= 1, "--workers must be at least 1");
    let sweep = read(&args.file)?;
    let mut todo = Vec::new();
    let mut differ = Vec::new();
    for p in sweep.plan()? {
        match p.progress()? {
            Progress::Completed => {}
            Progress::Differs(keys) if !args.force => differ.push(p.differs_error(&keys).to_string()),
            _ => todo.push(p),
        }
    }
    if !differ.is_empty() {
        bail!("{} runs of the sweep differ from their directories:\n{}", differ.len(), differ.join("\n"));
    }
    eprintln!("sweep `{}`: {} of {} runs to do, {workers} at a time", sweep.name, todo.len(), sweep.len());
    let exe = std::env::current_exe().context("locating the evagen executable")?;
    let children: Arc<Mutex<Vec<u32>>> = Arc::default();
    let forward_to = children.clone();
    let interrupt = signals::install(move |signal, first| {
        let pids = forward_to.lock().expect("the pid list").clone();
        eprintln!(
            "\n{}: passed to the {} running run{}{}",
            signals::name(signal),
            pids.len(),
            if pids.len() == 1 { "" } else { "s" },
            if first { "; waiting for their checkpoints (no new runs start)" } else { "" }
        );
        for pid in pids {
            let sig = Signal::try_from(signal).unwrap_or(Signal::SIGTERM);
            let _ = kill(Pid::from_raw(pid as i32), sig);
        }
    })?;
    let mut queue = todo.iter();
    let mut running: Vec<(usize, std::process::Child)> = Vec::new();
    let mut failed = Vec::new();
    loop {
        while !interrupt.requested() && running.len() < workers {
            let Some(p) = queue.next() else { break };
            let mut command = Command::new(&exe);
            command.args(["sweep", "run"]).arg(&args.file).args(["--index", &p.index.to_string(), "--quiet"]);
            if args.force {
                command.arg("--force");
            }
            let child =
                command.process_group(0).spawn().with_context(|| format!("starting run {}", p.index))?;
            children.lock().expect("the pid list").push(child.id());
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
                    let (index, child) = running.swap_remove(k);
                    children.lock().expect("the pid list").retain(|&p| p != child.id());
                    eprintln!("run {index} ended: {status}");
                    if !status.success() && !matches!(status.code(), Some(130 | 143)) {
                        failed.push(index);
                    }
                }
                None => k += 1,
            }
        }
    }
    if !failed.is_empty() {
        failed.sort_unstable();
        bail!(
            "runs {} failed; `evagen sweep run {} --index I` reruns one",
            list(&failed),
            args.file.display()
        );
    }
    if interrupt.requested() {
        eprintln!(
            "interrupted: every started run wrote its checkpoint; `evagen sweep run {} --workers {workers}` resumes the sweep",
            args.file.display()
        );
        return Ok(std::process::ExitCode::from(interrupt.exit_code()));
    }
    Ok(std::process::ExitCode::SUCCESS)
}

/// `1, 4, 7`.
fn list(indices: &[usize]) -> String {
    indices.iter().map(usize::to_string).collect::<Vec<_>>().join(", ")
}

fn slurm(args: &SlurmArgs) -> Result<()> {
    let sweep = read(&args.file)?;
    let workdir = std::env::current_dir().context("reading the working directory")?;
    let exe = std::env::current_exe().context("locating the evagen executable")?;
    let opts = SlurmOptions {
        partition: args.partition.clone(),
        time: args.time.clone(),
        cpus: args.cpus,
        signal_before: args.signal_before,
    };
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
