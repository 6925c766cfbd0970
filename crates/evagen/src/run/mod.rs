//! The experiment runner: run directories, CSV logs, the evaluation and checkpoint schedule,
//! interruption and resumption.
//!
//! A run directory `runs/<task>/<preset>/<label>/seed<k>/` ([`run_dir`]) holds `config.toml` (resolved),
//! `meta.json` (commit, crate version, command, machine, start/end, resumptions),
//! `train.csv` (one row per iteration; identical for identical seeds), `perf.csv` (wall-clock
//! throughput per iteration, which is not reproducible and so kept apart), `eval.csv`,
//! `eval_episodes.csv` (every evaluation episode: its seed, success, return, length and metrics;
//! the three begin with a `# written by:` line naming the command and build),
//! `metrics.jsonl` (the rows of train.csv and eval.csv as JSON lines),
//! `checkpoints/step<env_steps>.ckpt` and `summary.json`.

use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::Instant;

use serde::Serialize;
use serde_json::{Value, json};

mod bench;
mod curve;
mod dir;
mod logs;
mod provenance;
pub mod tensorboard;

pub use bench::{BenchReport, bench};
pub use curve::{EvalPoint, auc, read_eval_columns, read_eval_curve, read_train_columns, steps_to};
use dir::{
    RunLock, checkpoint_path, checkpoints, lock, prune_checkpoints, read_json, read_run_config, write_file,
    write_json,
};
pub use dir::{checkpoint_at, is_locked, latest_checkpoint, move_aside, read_config, run_dir, steps_done};
use logs::{
    append_episodes, append_jsonl, append_row, episodes_header, eval_header, eval_row, train_header,
    train_row, truncate_jsonl, truncated_csv,
};
pub use provenance::shell_quoted;
use provenance::{build_commit, new_meta, unix_now, written_by};

use crate::config::{Config, EVAL_KEYS, EvalPolicy, RESUME_KEYS};
use crate::envs::{EpisodeMetrics, MultiAgentEnv};
use crate::error::Error;
use crate::trainer::{EpisodeSummary, IterStats, Trainer, registry_factory};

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

/// `summary.json`.
#[derive(Debug, Clone, Serialize)]
pub struct Summary {
    /// Environment name.
    pub env: String,
    /// The env options that change how it plays, where they differ from the defaults (e.g.
    /// combat's `enemy_ai=attack_move`); `None` under the defaults.
    pub env_options: Option<String>,
    /// Algorithm name, with any added bonus ([`Config::label`]).
    pub algo: String,
    /// Run seed.
    pub seed: u64,
    /// The step budget (`steps` of the config).
    pub budget_env_steps: u64,
    /// The command line of the process that wrote this summary (the run's first command, or the
    /// resume that finished it; `meta.json` lists them all).
    pub command: String,
    /// The commit the binary that wrote it was built from, if the build could read it.
    pub build_commit: Option<&'static str>,
    /// How the run ended.
    pub status: Status,
    /// Env steps done.
    pub env_steps: u64,
    /// Iterations done.
    pub iterations: u64,
    /// Wall seconds of this process's part of the run.
    pub wall_s: f64,
    /// Wall seconds of every process of the run that wrote a summary: `wall_s` plus the total
    /// of the summary this process resumed from (a process killed outright wrote none).
    pub total_wall_s: f64,
    /// Env steps per second of this process's part of the run.
    pub sps: f64,
    /// The last evaluation.
    pub final_eval: Option<EvalPoint>,
    /// A run that completed under greedy evaluation: its final checkpoint evaluated with
    /// actions sampled from the policy (its `eval_episodes`, fixed streams), so that the
    /// sampled protocol can be read without the checkpoint.
    pub final_sampled_eval: Option<SampledEval>,
    /// The best evaluated success rate.
    pub best_success_rate: Option<f32>,
    /// First evaluated env-step count with SR ≥ 0.9.
    pub steps_to_sr_90: Option<u64>,
    /// First evaluated env-step count with SR ≥ 0.95.
    pub steps_to_sr_95: Option<u64>,
}

/// An evaluation with sampled actions of a run's checkpoint at `env_steps`.
#[derive(Debug, Clone, Serialize, serde::Deserialize)]
pub struct SampledEval {
    /// The checkpoint's env steps.
    pub env_steps: u64,
    /// Success rate.
    pub success_rate: f32,
    /// Mean team return.
    pub mean_return: f32,
    /// Means of the env's own metrics, by name.
    pub metrics: std::collections::BTreeMap<String, f32>,
}

/// The final sampled evaluation recorded in the summary of the run in `dir`, if it has one.
pub fn final_sampled_eval(dir: &Path) -> Result<Option<SampledEval>, Error> {
    let path = dir.join("summary.json");
    let value = read_json(&path)?;
    match value.get("final_sampled_eval") {
        None | Some(Value::Null) => Ok(None),
        Some(v) => serde_json::from_value(v.clone())
            .map(Some)
            .map_err(|e| Error::Parse { origin: path.display().to_string(), message: e.to_string() }),
    }
}

/// The wall seconds that the summary in `dir` records over all its processes (`wall_s` in a
/// summary from before `total_wall_s`); 0 without a summary.
fn recorded_wall_s(dir: &Path) -> Result<f64, Error> {
    let path = dir.join("summary.json");
    if !path.is_file() {
        return Ok(0.0);
    }
    let value = read_json(&path)?;
    Ok(value.get("total_wall_s").or(value.get("wall_s")).and_then(Value::as_f64).unwrap_or(0.0))
}

/// What a finished (or interrupted) run left.
#[derive(Debug, Clone)]
pub struct RunOutcome {
    /// Its run directory.
    pub dir: PathBuf,
    /// Its summary.
    pub summary: Summary,
}

/// How [`evaluate`] evaluates a trained run (every field optional).
#[derive(Debug, Clone, Default)]
pub struct EvalOptions {
    /// Episodes (default: the run's `eval_episodes`).
    pub episodes: Option<usize>,
    /// How to act (default: the run's `eval_policy`).
    pub policy: Option<EvalPolicy>,
    /// `key=value` overrides of [`EVAL_KEYS`], e.g. `eva.ddim_steps=1`.
    pub overrides: Vec<String>,
    /// The checkpoint's env steps (default: the newest).
    pub checkpoint: Option<u64>,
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
    let trainer = Trainer::new(config.clone(), registry_factory(&config))?;
    write_file(&dir.join("config.toml"), &config.to_toml())?;
    write_json(&dir.join("meta.json"), &new_meta(&opts.command))?;
    let metrics = trainer.metric_names();
    append_row(&dir.join("train.csv"), &train_header(metrics, trainer.extension_columns()))?;
    let perf_header = ["env_steps", "perf/sps", "perf/rollout_s", "perf/update_s"].map(String::from);
    for (name, header) in [
        ("eval.csv", eval_header(metrics)),
        ("eval_episodes.csv", episodes_header(metrics)),
        ("perf.csv", perf_header.into()),
    ] {
        append_row(&dir.join(name), &[written_by(&opts.command)])?;
        append_row(&dir.join(name), &header)?;
    }
    drive(trainer, dir, opts, observer, lock)
}

/// Continues the run in `dir` from its newest checkpoint, optionally with a new step budget.
pub fn resume(
    dir: &Path,
    steps: Option<u64>,
    opts: &RunOptions,
    observer: &mut dyn Observer,
) -> Result<RunOutcome, Error> {
    resume_at(dir, steps, None, opts, observer)
}

/// Continues the run in `dir` from its checkpoint at `checkpoint` env steps instead of the
/// newest: the logs are cut back to it and every later checkpoint is moved to
/// `checkpoints/superseded/` (kept, never deleted; `meta.json` lists them).
pub fn resume_from(
    dir: &Path,
    steps: Option<u64>,
    checkpoint: u64,
    opts: &RunOptions,
    observer: &mut dyn Observer,
) -> Result<RunOutcome, Error> {
    resume_at(dir, steps, Some(checkpoint), opts, observer)
}

fn resume_at(
    dir: &Path,
    steps: Option<u64>,
    from: Option<u64>,
    opts: &RunOptions,
    observer: &mut dyn Observer,
) -> Result<RunOutcome, Error> {
    let mut config = read_run_config(dir)?;
    if let Some(steps) = steps {
        config.steps = steps;
        config.validate()?;
    }
    let lock = lock(dir)?;
    let ckpt = checkpoint_at(dir, from)?;
    let later: Vec<PathBuf> =
        checkpoints(dir)?.into_iter().filter(|p| p.file_name() > ckpt.file_name()).collect();
    let trainer = Trainer::load(&ckpt, &config, registry_factory(&config), &RESUME_KEYS)?;
    let done = trainer.env_steps();
    if config.steps <= done {
        let reason = if steps.is_some() {
            format!("the run has done {done} env steps already; a new budget must be larger")
        } else {
            format!("the run finished its {done} env steps; pass --steps N with N > {done} to extend it")
        };
        return Err(Error::InvalidValue { key: "steps".into(), value: config.steps.to_string(), reason });
    }
    // Everything that can fail is read and checked first: a resume that does not start leaves
    // the run directory as it was.
    let meta_path = dir.join("meta.json");
    let mut meta = read_json(&meta_path)?;
    let at = trainer.env_steps();
    let interval = config.eval_interval;
    let every_iteration = |last: Option<u64>| last.map_or(at > 0, |s| s < at);
    let an_evaluation = |last: Option<u64>| last.is_none_or(|s| crossed(s, at, interval));
    let mut logs = Vec::new();
    for (name, due) in [
        ("train.csv", &every_iteration as &dyn Fn(Option<u64>) -> bool),
        ("perf.csv", &every_iteration),
        ("eval.csv", &an_evaluation),
        ("eval_episodes.csv", &an_evaluation),
    ] {
        let path = dir.join(name);
        if let Some(text) = truncated_csv(&path, at, due)? {
            logs.push((path, text));
        }
    }
    let superseded = dir.join("checkpoints").join("superseded");
    if !later.is_empty() {
        std::fs::create_dir_all(&superseded).map_err(Error::io("creating", &superseded))?;
    }
    for path in &later {
        let to = superseded.join(path.file_name().expect("a checkpoint file"));
        std::fs::rename(path, &to).map_err(Error::io("moving", path))?;
    }
    for (path, text) in &logs {
        write_file(path, text)?;
    }
    truncate_jsonl(&dir.join("metrics.jsonl"), at)?;
    tensorboard::truncate_events(dir, at)?;
    write_file(&dir.join("config.toml"), &config.to_toml())?;
    if let Some(list) = meta.get_mut("resumes").and_then(Value::as_array_mut) {
        list.push(json!({
            "command": opts.command,
            "build_commit": build_commit(),
            "start_unix": unix_now(),
            "from_env_steps": at,
            "checkpoint": ckpt.file_name().map(|n| n.to_string_lossy().to_string()),
            "superseded": later.iter().filter_map(|p| p.file_name()).map(|n| n.to_string_lossy().to_string()).collect::<Vec<_>>(),
        }));
    }
    write_json(&meta_path, &meta)?;
    drive(trainer, dir.to_path_buf(), opts, observer, lock)
}

/// Evaluation of a checkpoint of the run in `dir` as `opts` say: its env steps, the policy used
/// and the summary.
pub fn evaluate(dir: &Path, opts: &EvalOptions) -> Result<(u64, EvalPolicy, EpisodeSummary), Error> {
    let (mut trainer, episodes) = load_for_eval(dir, opts)?;
    Ok((trainer.env_steps(), trainer.config().eval_policy, trainer.evaluate(episodes)?))
}

/// Plays the first evaluation episode of a trained run ([`Trainer::watch`]) under `opts`
/// (its `episodes` unused), calling `frame` after the reset and every step; returns the
/// checkpoint's env steps, the policy and the episode's metrics.
pub fn watch(
    dir: &Path,
    opts: &EvalOptions,
    frame: impl FnMut(&dyn MultiAgentEnv),
) -> Result<(u64, EvalPolicy, EpisodeMetrics), Error> {
    let (mut trainer, _) = load_for_eval(dir, opts)?;
    Ok((trainer.env_steps(), trainer.config().eval_policy, trainer.watch(frame)?))
}

/// The trainer of `dir`'s chosen checkpoint under `opts`' overrides and policy, and the
/// number of episodes to play.
pub fn load_for_eval(dir: &Path, opts: &EvalOptions) -> Result<(Trainer, usize), Error> {
    let trained = read_run_config(dir)?;
    let mut config = trained.with_overrides(&opts.overrides)?;
    if let Some(changed) = trained.differences_except(&config, &EVAL_KEYS).first() {
        return Err(Error::InvalidValue {
            key: changed.split(':').next().unwrap_or_default().into(),
            value: changed.clone(),
            reason: format!(
                "cannot change at evaluation: it shapes what the run trained (keys that can: {})",
                EVAL_KEYS.join(", ")
            ),
        });
    }
    config.eval_policy = opts.policy.unwrap_or(config.eval_policy);
    let episodes = opts.episodes.unwrap_or(config.eval_episodes);
    if episodes == 0 {
        return Err(Error::InvalidValue {
            key: "episodes".into(),
            value: "0".into(),
            reason: "must be at least 1".into(),
        });
    }
    let ckpt = checkpoint_at(dir, opts.checkpoint)?;
    let may_change: Vec<&str> = RESUME_KEYS.iter().chain(&EVAL_KEYS).copied().collect();
    Ok((Trainer::load(&ckpt, &config, registry_factory(&config), &may_change)?, episodes))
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
    let train_cols = train_header(trainer.metric_names(), trainer.extension_columns());
    let eval_cols = eval_header(trainer.metric_names());
    let mut events = tensorboard::EventWriter::create(&dir)?;
    let log_eval =
        |at: u64, e: &EpisodeSummary, events: &mut tensorboard::EventWriter| -> Result<(), Error> {
            let row = eval_row(at, e);
            append_row(&dir.join("eval.csv"), &row)?;
            if dir.join("eval_episodes.csv").is_file() {
                append_episodes(&dir, at, e)?; // runs from before the per-episode log go on without it
            }
            append_jsonl(&dir, "eval", &eval_cols, &row)?;
            events.row(&eval_cols, &row)
        };
    let start = Instant::now();
    let earlier_wall_s = recorded_wall_s(&dir)?;
    let start_steps = trainer.env_steps();
    let mut last_ckpt = latest_checkpoint(&dir).ok();
    let mut last_eval = None;
    observer.started(&dir, start_steps, total);
    // A fresh run (a run resumed from its step-0 checkpoint has both already).
    if start_steps == 0 && last_ckpt.is_none() {
        let e = trainer.evaluate(config.eval_episodes)?;
        log_eval(0, &e, &mut events)?;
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
        let row = train_row(&stats, n_metrics);
        append_row(&dir.join("train.csv"), &row)?;
        append_jsonl(&dir, "train", &train_cols, &row)?;
        events.row(&train_cols, &row)?;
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
            log_eval(now, &e, &mut events)?;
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
    let final_sampled_eval = match (status, config.eval_policy) {
        (Status::Completed, EvalPolicy::Greedy) => {
            let e = trainer.evaluate_as(EvalPolicy::Sample, config.eval_episodes)?;
            Some(SampledEval {
                env_steps: trainer.env_steps(),
                success_rate: e.success_rate,
                mean_return: e.mean_return,
                metrics: e.metrics.into_iter().collect(),
            })
        }
        _ => None,
    };
    let curve = read_eval_curve(&dir)?;
    let wall_s = start.elapsed().as_secs_f64();
    let summary = Summary {
        env: config.env.clone(),
        env_options: config.env_options().label_for(&config.env),
        algo: config.label(),
        seed: config.seed,
        budget_env_steps: config.steps,
        command: opts.command.clone(),
        build_commit: build_commit(),
        status,
        env_steps: trainer.env_steps(),
        iterations: trainer.iteration(),
        wall_s,
        total_wall_s: earlier_wall_s + wall_s,
        sps: (trainer.env_steps() - start_steps) as f64 / wall_s.max(1e-9),
        final_eval: curve.last().copied(),
        final_sampled_eval,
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
