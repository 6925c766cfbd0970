//! The experiment runner: run directories, CSV logs, the evaluation and checkpoint schedule,
//! interruption and resumption.
//!
//! A run directory `runs/<task>/<preset>/<label>/seed<k>/` ([`run_dir`]) holds `config.toml` (resolved),
//! `meta.json` (commit, crate version, command, machine, start/end, resumptions),
//! `train.csv` (one row per iteration; identical for identical seeds), `perf.csv` (wall-clock
//! throughput per iteration, which is not reproducible and so kept apart), `eval.csv`,
//! `checkpoints/step<env_steps>.ckpt` and `summary.json`.

use std::fs::OpenOptions;
use std::io::Write;
use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Instant, SystemTime, UNIX_EPOCH};

use serde::Serialize;
use serde_json::{Value, json};

use crate::config::{Config, EvalPolicy};
use crate::error::Error;
use crate::nn::kernels::gemm;
use crate::trainer::{EpisodeSummary, IterStats, Timing, Trainer, registry_factory};

/// How a run is driven.
#[derive(Clone, Default)]
pub struct RunOptions {
    /// The command line that started it (for `meta.json`).
    pub command: String,
    /// Set from outside (Ctrl-C) to checkpoint and stop after the current iteration.
    pub stop: Arc<AtomicBool>,
}

/// Progress of a run after one iteration.
pub struct Progress<'a> {
    /// The iteration's statistics.
    pub stats: &'a IterStats,
    /// The run's total env-step budget.
    pub total_steps: u64,
    /// Env steps per second in this process so far.
    pub sps: f64,
    /// The latest greedy evaluation.
    pub last_eval: Option<&'a EpisodeSummary>,
}

/// Receives a run's progress (the CLI draws a progress bar).
pub trait Observer {
    /// The run starts (or resumes) in `dir` at `env_steps` of `total`.
    fn started(&mut self, dir: &Path, env_steps: u64, total: u64);
    /// An iteration finished.
    fn iteration(&mut self, progress: &Progress<'_>);
}

/// An observer that ignores everything.
pub struct Silent;

impl Observer for Silent {
    fn started(&mut self, _dir: &Path, _env_steps: u64, _total: u64) {}
    fn iteration(&mut self, _progress: &Progress<'_>) {}
}

/// How a run ended.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "lowercase")]
pub enum Status {
    /// The step budget was reached.
    Completed,
    /// Stopped on request after writing a checkpoint.
    Interrupted,
}

/// One evaluation point.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct EvalPoint {
    /// Env steps when it was taken.
    pub env_steps: u64,
    /// Greedy success rate.
    pub success_rate: f32,
    /// Greedy mean team return.
    pub mean_return: f32,
}

/// `summary.json`.
#[derive(Debug, Clone, Serialize)]
pub struct Summary {
    /// Environment name.
    pub env: String,
    /// Algorithm name, with any added bonus ([`Config::label`]).
    pub algo: String,
    /// Run seed.
    pub seed: u64,
    /// How the run ended.
    pub status: Status,
    /// Env steps done.
    pub env_steps: u64,
    /// Iterations done.
    pub iterations: u64,
    /// Wall seconds of this process's part of the run.
    pub wall_s: f64,
    /// Env steps per second of this process's part of the run.
    pub sps: f64,
    /// The last evaluation.
    pub final_eval: Option<EvalPoint>,
    /// The best evaluated success rate.
    pub best_success_rate: Option<f32>,
    /// First evaluated env-step count with SR ≥ 0.9.
    pub steps_to_sr_90: Option<u64>,
    /// First evaluated env-step count with SR ≥ 0.95.
    pub steps_to_sr_95: Option<u64>,
}

/// What a finished (or interrupted) run left.
#[derive(Debug, Clone)]
pub struct RunOutcome {
    /// Its run directory.
    pub dir: PathBuf,
    /// Its summary.
    pub summary: Summary,
}

/// `out/<task>/<preset>/<label>/seed<k>`, the label being the algorithm with any added bonus
/// ([`Config::label`], e.g. `mappo+mace`).
pub fn run_dir(out: &Path, config: &Config) -> PathBuf {
    let mut dir = out.to_path_buf();
    for part in config.env.split('/') {
        dir.push(part);
    }
    dir.join(config.label()).join(format!("seed{}", config.seed))
}

fn unix_now() -> f64 {
    SystemTime::now().duration_since(UNIX_EPOCH).map_or(0.0, |d| d.as_secs_f64())
}

fn git(args: &[&str]) -> Option<String> {
    let out = std::process::Command::new("git").args(args).output().ok()?;
    out.status.success().then(|| String::from_utf8_lossy(&out.stdout).trim().to_string())
}

fn machine() -> Value {
    let read = |p: &str| std::fs::read_to_string(p).ok();
    let cpu = read("/proc/cpuinfo").and_then(|s| {
        s.lines()
            .find(|l| l.starts_with("model name"))
            .and_then(|l| l.split_once(':'))
            .map(|(_, v)| v.trim().to_string())
    });
    json!({
        "hostname": read("/proc/sys/kernel/hostname").map(|s| s.trim().to_string()),
        "os": std::env::consts::OS,
        "arch": std::env::consts::ARCH,
        "cpus": std::thread::available_parallelism().map_or(0, |n| n.get()),
        "cpu": cpu,
    })
}

fn write_file(path: &Path, text: &str) -> Result<(), Error> {
    let tmp = crate::checkpoint::temp_path(path);
    std::fs::write(&tmp, text).map_err(Error::io("writing", &tmp))?;
    std::fs::rename(&tmp, path).map_err(Error::io("renaming into place", path))
}

fn write_json(path: &Path, value: &impl Serialize) -> Result<(), Error> {
    write_file(path, &(serde_json::to_string_pretty(value).expect("JSON") + "\n"))
}

fn read_json(path: &Path) -> Result<Value, Error> {
    let text = std::fs::read_to_string(path).map_err(Error::io("reading", path))?;
    serde_json::from_str(&text)
        .map_err(|e| Error::Parse { origin: path.display().to_string(), message: e.to_string() })
}

fn append_row(path: &Path, fields: &[String]) -> Result<(), Error> {
    let mut f =
        OpenOptions::new().create(true).append(true).open(path).map_err(Error::io("opening", path))?;
    writeln!(f, "{}", fields.join(",")).map_err(Error::io("writing", path))
}

/// Drops the rows of a CSV log past `env_steps` (its first column) and any partial row (fewer
/// fields than the header: a write cut short by a kill), keeping the header.
fn truncate_csv(path: &Path, env_steps: u64) -> Result<(), Error> {
    let text = std::fs::read_to_string(path).map_err(Error::io("reading", path))?;
    let fields = text.lines().next().map_or(0, |h| h.split(',').count());
    let mut kept = String::new();
    for (k, line) in text.lines().enumerate() {
        let step = line.split(',').next().and_then(|s| s.parse::<u64>().ok());
        let whole = line.split(',').count() == fields;
        if k == 0 || (whole && step.is_some_and(|s| s <= env_steps)) {
            kept.push_str(line);
            kept.push('\n');
        }
    }
    write_file(path, &kept)
}

fn opt(x: Option<f32>) -> String {
    x.map_or(String::new(), |v| v.to_string())
}

fn train_header(metrics: &[&str]) -> Vec<String> {
    let mut h: Vec<String> =
        ["env_steps", "iteration", "train/episodes", "train/success_rate", "train/return", "train/length"]
            .map(String::from)
            .to_vec();
    h.extend(metrics.iter().map(|m| format!("train/{m}")));
    h.extend(
        ["loss/policy", "loss/value", "loss/entropy", "loss/approx_kl", "loss/clip_frac", "loss/grad_norm"]
            .map(String::from),
    );
    h.extend(EVA_COLUMNS.map(String::from));
    h.extend(BONUS_COLUMNS.map(String::from));
    h
}

/// The bonus's per-step reward means (empty for runs without one): the env's reward and the
/// two intrinsic terms, per agent and step, and the distinct keys counted so far.
const BONUS_COLUMNS: [&str; 4] =
    ["reward/extrinsic", "reward/novelty", "reward/hindsight", "bonus/keys_seen"];

/// EVA-Gen's per-iteration means (empty for other algorithms).
const EVA_COLUMNS: [&str; 10] = [
    "eva/g",
    "eva/w",
    "eva/rho_raw",
    "eva/rho_min",
    "eva/rho_small",
    "eva/sigma",
    "eva/kl",
    "eva/diffusion_loss",
    "eva/belief_error",
    "eva/belief_error_top10",
];

fn train_row(s: &IterStats, n_metrics: usize) -> Vec<String> {
    let t = s.train.as_ref();
    let mut row = vec![
        s.env_steps.to_string(),
        s.iteration.to_string(),
        t.map_or(0, |t| t.episodes).to_string(),
        opt(t.map(|t| t.success_rate)),
        opt(t.map(|t| t.mean_return)),
        opt(t.map(|t| t.mean_length)),
    ];
    row.extend((0..n_metrics).map(|k| opt(t.map(|t| t.metrics[k].1))));
    let l = &s.losses;
    row.extend([l.policy, l.value, l.entropy, l.approx_kl, l.clip_frac, l.grad_norm].map(|v| v.to_string()));
    let eva = s.eva.map(|e| {
        [
            e.g,
            e.w,
            e.rho_raw,
            e.rho_min,
            e.rho_small,
            e.sigma,
            e.kl,
            e.diffusion_loss,
            e.belief_error,
            e.belief_error_top,
        ]
    });
    row.extend((0..EVA_COLUMNS.len()).map(|k| opt(eva.map(|e| e[k]))));
    let bonus = s.bonus.map(|b| [b.extrinsic, b.novelty, b.hindsight, b.keys_seen]);
    row.extend((0..BONUS_COLUMNS.len()).map(|k| opt(bonus.map(|b| b[k]))));
    row
}

fn eval_header(metrics: &[&str]) -> Vec<String> {
    let mut h: Vec<String> =
        ["env_steps", "eval/episodes", "eval/success_rate", "eval/return", "eval/length"]
            .map(String::from)
            .to_vec();
    h.extend(metrics.iter().map(|m| format!("eval/{m}")));
    h
}

fn eval_row(env_steps: u64, e: &EpisodeSummary) -> Vec<String> {
    let mut row = vec![
        env_steps.to_string(),
        e.episodes.to_string(),
        e.success_rate.to_string(),
        e.mean_return.to_string(),
        e.mean_length.to_string(),
    ];
    row.extend(e.metrics.iter().map(|(_, v)| v.to_string()));
    row
}

/// The evaluation curve of a run directory: `eval.csv`'s env steps, success rate and return,
/// found by their column names; a malformed row is an error naming the file and the row.
pub fn read_eval_curve(dir: &Path) -> Result<Vec<EvalPoint>, Error> {
    let path = dir.join("eval.csv");
    let text = std::fs::read_to_string(&path).map_err(Error::io("reading", &path))?;
    let bad = |message: String| Error::Parse { origin: path.display().to_string(), message };
    let mut lines = text.lines();
    let header: Vec<&str> = lines.next().unwrap_or_default().split(',').collect();
    let col =
        |name: &str| header.iter().position(|h| *h == name).ok_or_else(|| bad(format!("no column `{name}`")));
    let (steps, sr, er) = (col("env_steps")?, col("eval/success_rate")?, col("eval/return")?);
    lines
        .map(|line| {
            let cells: Vec<&str> = line.split(',').collect();
            let cell = |i: usize| cells.get(i).copied().unwrap_or_default();
            let row = || bad(format!("bad row `{line}`"));
            Ok(EvalPoint {
                env_steps: cell(steps).parse().map_err(|_| row())?,
                success_rate: cell(sr).parse().map_err(|_| row())?,
                mean_return: cell(er).parse().map_err(|_| row())?,
            })
        })
        .collect()
}

/// The first evaluated env-step count with success rate ≥ `threshold`.
pub fn steps_to(curve: &[EvalPoint], threshold: f32) -> Option<u64> {
    curve.iter().find(|p| p.success_rate >= threshold).map(|p| p.env_steps)
}

/// Trapezoidal area under the success curve, normalised by `budget` env steps, in [0, 1] (the
/// last point's SR is held to the end of the budget).
pub fn auc(curve: &[EvalPoint], budget: u64) -> f64 {
    let (Some(last), true) = (curve.last(), budget > 0) else {
        return 0.0;
    };
    let point = |p: &EvalPoint| (p.env_steps as f64, f64::from(p.success_rate));
    let area: f64 = curve
        .windows(2)
        .map(|w| {
            let ((x0, y0), (x1, y1)) = (point(&w[0]), point(&w[1]));
            (x1 - x0) * (y0 + y1) / 2.0
        })
        .sum();
    let (x, y) = point(last);
    ((area + (budget as f64 - x).max(0.0) * y) / budget as f64).clamp(0.0, 1.0)
}

fn checkpoint_path(dir: &Path, env_steps: u64) -> PathBuf {
    dir.join("checkpoints").join(format!("step{env_steps:012}.ckpt"))
}

/// Deletes all but the newest `keep` checkpoints of a run directory (`keep = 0`: none).
fn prune_checkpoints(dir: &Path, keep: usize) -> Result<(), Error> {
    if keep == 0 {
        return Ok(());
    }
    let mut names = checkpoints(dir)?;
    names.truncate(names.len().saturating_sub(keep));
    for old in names {
        std::fs::remove_file(&old).map_err(Error::io("removing", &old))?;
    }
    Ok(())
}

/// The checkpoints of a run directory, oldest first.
fn checkpoints(dir: &Path) -> Result<Vec<PathBuf>, Error> {
    let ckpts = dir.join("checkpoints");
    let mut names: Vec<PathBuf> = std::fs::read_dir(&ckpts)
        .map_err(|_| Error::NotARun(dir.to_path_buf()))?
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| p.extension().is_some_and(|x| x == "ckpt"))
        .collect();
    names.sort();
    Ok(names)
}

/// The newest checkpoint of a run directory.
pub fn latest_checkpoint(dir: &Path) -> Result<PathBuf, Error> {
    checkpoints(dir)?.pop().ok_or_else(|| Error::NotARun(dir.to_path_buf()))
}

fn read_run_config(dir: &Path) -> Result<Config, Error> {
    let path = dir.join("config.toml");
    let text = std::fs::read_to_string(&path).map_err(|_| Error::NotARun(dir.to_path_buf()))?;
    Config::from_toml(&text, &path.display().to_string())
}

/// Starts a new run of `config` under `out` (see [`run_dir`]).
pub fn train(
    config: Config,
    out: &Path,
    opts: &RunOptions,
    observer: &mut dyn Observer,
) -> Result<RunOutcome, Error> {
    config.validate()?;
    let dir = run_dir(out, &config);
    if dir.join("config.toml").exists() {
        return Err(Error::RunExists(dir));
    }
    std::fs::create_dir_all(dir.join("checkpoints")).map_err(Error::io("creating", &dir))?;
    let lock = lock(&dir)?;
    let trainer = Trainer::new(config.clone(), registry_factory(&config.env))?;
    write_file(&dir.join("config.toml"), &config.to_toml())?;
    let dirty = git(&["status", "--porcelain"]).map(|s| !s.is_empty());
    write_json(
        &dir.join("meta.json"),
        &json!({
            "git_commit": git(&["rev-parse", "HEAD"]),
            "git_dirty": dirty,
            "build_commit": Some(env!("EVAGEN_BUILD_COMMIT")).filter(|c| !c.is_empty()),
            "crate_version": env!("CARGO_PKG_VERSION"),
            "command": opts.command,
            "machine": machine(),
            "start_unix": unix_now(),
            "end_unix": null,
            "resumes": [],
        }),
    )?;
    let metrics = trainer.metric_names();
    append_row(&dir.join("train.csv"), &train_header(metrics))?;
    append_row(&dir.join("eval.csv"), &eval_header(metrics))?;
    append_row(
        &dir.join("perf.csv"),
        &["env_steps", "perf/sps", "perf/rollout_s", "perf/update_s"].map(String::from),
    )?;
    drive(trainer, dir, opts, observer, lock)
}

/// An exclusive lock on a run directory (its `.lock` file), released when dropped.
struct RunLock(std::fs::File);

impl Drop for RunLock {
    fn drop(&mut self) {
        // Unlocking explicitly frees the lock even while a child process spawned meanwhile (by
        // any thread) still holds a copy of the descriptor between its fork and exec.
        let _ = self.0.unlock();
    }
}

/// Locks the run directory `dir` for this process.
fn lock(dir: &Path) -> Result<RunLock, Error> {
    let path = dir.join(".lock");
    let file = std::fs::File::create(&path).map_err(Error::io("creating", &path))?;
    match file.try_lock() {
        Ok(()) => Ok(RunLock(file)),
        Err(std::fs::TryLockError::WouldBlock) => Err(Error::RunLocked(dir.to_path_buf())),
        Err(std::fs::TryLockError::Error(e)) => Err(Error::io("locking", &path)(e)),
    }
}

/// Continues the run in `dir` from its newest checkpoint, optionally with a new step budget.
pub fn resume(
    dir: &Path,
    steps: Option<u64>,
    opts: &RunOptions,
    observer: &mut dyn Observer,
) -> Result<RunOutcome, Error> {
    let mut config = read_run_config(dir)?;
    if let Some(steps) = steps {
        config.steps = steps;
        config.validate()?;
    }
    let lock = lock(dir)?;
    let ckpt = latest_checkpoint(dir)?;
    let trainer = Trainer::load(&ckpt, &config, registry_factory(&config.env))?;
    let done = trainer.env_steps();
    if config.steps <= done {
        let reason = if steps.is_some() {
            format!("the run has done {done} env steps already; a new budget must be larger")
        } else {
            format!("the run finished its {done} env steps; pass --steps N with N > {done} to extend it")
        };
        return Err(Error::InvalidValue { key: "steps".into(), value: config.steps.to_string(), reason });
    }
    for log in ["train.csv", "eval.csv", "perf.csv"] {
        truncate_csv(&dir.join(log), trainer.env_steps())?;
    }
    write_file(&dir.join("config.toml"), &config.to_toml())?;
    let meta_path = dir.join("meta.json");
    let mut meta = read_json(&meta_path)?;
    if let Some(list) = meta.get_mut("resumes").and_then(Value::as_array_mut) {
        list.push(json!({
            "command": opts.command,
            "start_unix": unix_now(),
            "from_env_steps": trainer.env_steps(),
            "checkpoint": ckpt.file_name().map(|n| n.to_string_lossy().to_string()),
        }));
    }
    write_json(&meta_path, &meta)?;
    drive(trainer, dir.to_path_buf(), opts, observer, lock)
}

/// Evaluation of the newest checkpoint of the run in `dir`, acting by `policy` (default: the
/// run's `eval_policy`): its env steps, the policy used and the summary.
pub fn evaluate(
    dir: &Path,
    episodes: Option<usize>,
    policy: Option<EvalPolicy>,
) -> Result<(u64, EvalPolicy, EpisodeSummary), Error> {
    let mut config = read_run_config(dir)?;
    config.eval_policy = policy.unwrap_or(config.eval_policy);
    let episodes = episodes.unwrap_or(config.eval_episodes);
    if episodes == 0 {
        return Err(Error::InvalidValue {
            key: "episodes".into(),
            value: "0".into(),
            reason: "must be at least 1".into(),
        });
    }
    let ckpt = latest_checkpoint(dir)?;
    let mut trainer = Trainer::load(&ckpt, &config, registry_factory(&config.env))?;
    Ok((trainer.env_steps(), config.eval_policy, trainer.evaluate(episodes)?))
}

fn crossed(before: u64, after: u64, interval: u64) -> bool {
    before / interval != after / interval
}

/// Trains to the budget, holding the run directory's `_lock` until it returns.
fn drive(
    mut trainer: Trainer,
    dir: PathBuf,
    opts: &RunOptions,
    observer: &mut dyn Observer,
    _lock: RunLock,
) -> Result<RunOutcome, Error> {
    let config = trainer.config().clone();
    let total = config.steps;
    let n_metrics = trainer.metric_names().len();
    let start = Instant::now();
    let start_steps = trainer.env_steps();
    let mut last_ckpt = latest_checkpoint(&dir).ok();
    let mut last_eval = None;
    observer.started(&dir, start_steps, total);
    // A fresh run (a run resumed from its step-0 checkpoint has both already).
    if start_steps == 0 && last_ckpt.is_none() {
        let e = trainer.evaluate(config.eval_episodes)?;
        append_row(&dir.join("eval.csv"), &eval_row(0, &e))?;
        last_eval = Some(e);
        // A run killed before its first interval still resumes (from the start, exactly).
        let path = checkpoint_path(&dir, 0);
        trainer.save(&path)?;
        last_ckpt = Some(path);
    }
    let mut status = Status::Completed;
    while trainer.env_steps() < total {
        let before = trainer.env_steps();
        let stats = trainer.iterate().map_err(|e| match e {
            Error::NonFiniteLoss { loss, value, step, .. } => {
                Error::NonFiniteLoss { loss, value, step, last_checkpoint: last_ckpt.clone() }
            }
            other => other,
        })?;
        let now = stats.env_steps;
        let sps = (now - start_steps) as f64 / start.elapsed().as_secs_f64().max(1e-9);
        append_row(&dir.join("train.csv"), &train_row(&stats, n_metrics))?;
        append_row(
            &dir.join("perf.csv"),
            &[
                now.to_string(),
                sps.to_string(),
                stats.timing.rollout_s().to_string(),
                stats.timing.update_s.to_string(),
            ],
        )?;
        if crossed(before, now, config.eval_interval) || now >= total {
            let e = trainer.evaluate(config.eval_episodes)?;
            append_row(&dir.join("eval.csv"), &eval_row(now, &e))?;
            last_eval = Some(e);
        }
        observer.iteration(&Progress {
            stats: &stats,
            total_steps: total,
            sps,
            last_eval: last_eval.as_ref(),
        });
        let boundary = crossed(before, now, config.checkpoint_interval) || now >= total;
        let stop = opts.stop.load(Ordering::SeqCst);
        if boundary {
            trainer.reseed_envs()?;
        }
        if boundary || stop {
            let path = checkpoint_path(&dir, now);
            trainer.save(&path)?;
            last_ckpt = Some(path);
            prune_checkpoints(&dir, config.keep_checkpoints)?;
        }
        if stop && now < total {
            status = Status::Interrupted;
            break;
        }
    }
    let curve = read_eval_curve(&dir)?;
    let wall_s = start.elapsed().as_secs_f64();
    let summary = Summary {
        env: config.env.clone(),
        algo: config.label(),
        seed: config.seed,
        status,
        env_steps: trainer.env_steps(),
        iterations: trainer.iteration(),
        wall_s,
        sps: (trainer.env_steps() - start_steps) as f64 / wall_s.max(1e-9),
        final_eval: curve.last().copied(),
        best_success_rate: curve.iter().map(|p| p.success_rate).reduce(f32::max),
        steps_to_sr_90: steps_to(&curve, 0.9),
        steps_to_sr_95: steps_to(&curve, 0.95),
    };
    write_json(&dir.join("summary.json"), &summary)?;
    let meta_path = dir.join("meta.json");
    let mut meta = read_json(&meta_path)?;
    meta["end_unix"] = json!(unix_now());
    write_json(&meta_path, &meta)?;
    Ok(RunOutcome { dir, summary })
}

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
    let mut trainer = Trainer::new(config.clone(), registry_factory(&config.env))?;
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

#[cfg(test)]
mod tests {
    use super::*;

    fn point(env_steps: u64, success_rate: f32) -> EvalPoint {
        EvalPoint { env_steps, success_rate, mean_return: 0.0 }
    }

    #[test]
    fn auc_and_steps_to_a_threshold_of_hand_made_curves() {
        // SR jumps from 0 to 1 between 50 and 100 of a 200 budget: area 25 + 100 → 0.625.
        let curve = [point(0, 0.0), point(50, 0.0), point(100, 1.0), point(200, 1.0)];
        assert!((auc(&curve, 200) - 0.625).abs() < 1e-12);
        // The last point is held to the end of the budget.
        assert!((auc(&curve[..3], 200) - 0.625).abs() < 1e-12);
        assert_eq!(auc(&[], 100), 0.0);
        assert_eq!((steps_to(&curve, 0.5), steps_to(&curve[..2], 0.5)), (Some(100), None));
    }

    #[test]
    fn truncation_keeps_whole_rows_up_to_the_checkpoint() {
        let path = std::env::temp_dir().join(format!("evagen-truncate-{}.csv", std::process::id()));
        std::fs::write(&path, "env_steps,a,b\n100,1,2\n200,3,4\n300,5,6\n400,7").unwrap();
        truncate_csv(&path, 300).unwrap();
        assert_eq!(std::fs::read_to_string(&path).unwrap(), "env_steps,a,b\n100,1,2\n200,3,4\n300,5,6\n");
        std::fs::write(&path, "env_steps,a,b\n100,1,2\n200,3").unwrap();
        truncate_csv(&path, 300).unwrap();
        assert_eq!(std::fs::read_to_string(&path).unwrap(), "env_steps,a,b\n100,1,2\n", "a partial row goes");
        std::fs::remove_file(&path).unwrap();
    }

    #[test]
    fn the_eval_curve_is_read_by_column_name_and_a_bad_row_is_an_error() {
        let dir = std::env::temp_dir().join(format!("evagen-eval-curve-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        std::fs::write(dir.join("eval.csv"), "eval/return,env_steps,eval/success_rate\n7.5,100,0.25\n")
            .unwrap();
        let curve = read_eval_curve(&dir).unwrap();
        assert_eq!(curve, vec![EvalPoint { env_steps: 100, success_rate: 0.25, mean_return: 7.5 }]);
        std::fs::write(dir.join("eval.csv"), "env_steps,eval/success_rate,eval/return\n100,0.2\n").unwrap();
        let err = read_eval_curve(&dir).unwrap_err().to_string();
        assert!(err.contains("eval.csv") && err.contains("100,0.2"), "{err}");
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
