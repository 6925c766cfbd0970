//! `evagen table`: a sweep's results as the paper's table layout — one row per env, one
//! column per method, each cell the mean ± std over the seeds found of the suite's two metrics
//! (GridWorld: SR %, AUC %; combat: WR %, ER; UAV-MEC: SR = LS success %, VR_LS %), the best
//! primary value per row in bold, missing runs as "–"; then the IQM of the primary metric over
//! every (task, seed) per method with its stratified bootstrap CI and the probability that
//! EVA-Gen improves on each other method (`evagen::statistics`). `--json` writes the same
//! numbers in marl-eval's nesting (suite → task → method → seed → step and absolute metrics);
//! `--paper` prints the paper's numbers from a file beside ours. This file reads the runs into
//! cells; its module `write` writes them and `paper` reads the paper's numbers.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use anyhow::{Context, Result, bail};
use evagen::EvalPolicy;
use evagen::error::Error;
use evagen::run::{EvalOptions, auc, evaluate, read_eval_columns, read_eval_curve};
use evagen::sweep::{Planned, Progress, Sweep, progress_of};

mod marl;
mod paper;
mod write;

use paper::Paper;
use write::Filled;

/// Arguments of `evagen table`.
#[derive(clap::Args)]
pub struct TableArgs {
    /// The sweep file whose runs fill the table (e.g. `configs/tables/table1_gridworld.toml`).
    file: PathBuf,
    /// Root of the run directories (default: the sweep's `out`); repeat it to join archives,
    /// each run read from the first root that holds its `summary.json`.
    #[arg(long)]
    runs: Vec<PathBuf>,
    /// Output: md | tex | csv.
    #[arg(long, default_value = "md")]
    format: String,
    /// Add the 95% bootstrap CI over seeds to every cell.
    #[arg(long)]
    ci: bool,
    /// Also write the numbers as marl-eval JSON to this file.
    #[arg(long, value_name = "FILE")]
    json: Option<PathBuf>,
    /// Evaluation protocol of the final values: greedy (the runs' own `eval.csv`) or sampled
    /// (each run's newest checkpoint evaluated now with actions sampled from the policy, its
    /// `eval_episodes` on fixed streams; AUC stays the greedy curve's).
    #[arg(long, default_value = "greedy")]
    protocol: String,
    /// The paper's own numbers, printed beside ours in every cell that has one: a CSV
    /// `env,algo,primary,secondary` in the table's units (e.g. `3m/CBC,mappo,36.7,` for WR %
    /// and no ER), an empty field where the paper gives none.
    #[arg(long, value_name = "FILE")]
    paper: Option<PathBuf>,
    /// The probability of improvement for every pair of methods (P(A > B) for A left of B),
    /// not only EVA-Gen against each other method.
    #[arg(long)]
    all_pairs: bool,
}

/// Where a metric comes from.
#[derive(Clone, Copy)]
enum Source {
    /// The final row of an `eval.csv` column.
    Column(&'static str),
    /// The area under the success curve over the budget.
    Auc,
}

/// One of a suite's two metrics.
#[derive(Clone, Copy)]
struct Metric {
    name: &'static str,
    source: Source,
    scale: f64,
    higher_is_better: bool,
}

/// The suite of `env` (its task before `/`) and its metrics, primary first.
fn suite(env: &str) -> (&'static str, [Metric; 2]) {
    let pct =
        |name, column| Metric { name, source: Source::Column(column), scale: 100.0, higher_is_better: true };
    match env.split('/').next().unwrap_or_default() {
        "urban" | "emergency" | "dense" => (
            "uavmec",
            [pct("SR %", "eval/sr_ls"), Metric { higher_is_better: false, ..pct("VR_LS %", "eval/vr_ls") }],
        ),
        "2m_vs_1z" | "3m" | "8m" => (
            "combat",
            [
                pct("WR %", "eval/success_rate"),
                Metric {
                    name: "ER",
                    source: Source::Column("eval/return"),
                    scale: 1.0,
                    higher_is_better: true,
                },
            ],
        ),
        _ => (
            "gridworld",
            [
                pct("SR %", "eval/success_rate"),
                Metric { name: "AUC %", source: Source::Auc, scale: 100.0, higher_is_better: true },
            ],
        ),
    }
}

/// One (env, method) cell: per seed found, its evaluated env steps at the budget, the two
/// metrics there and (with `--json`) its marl-eval entry.
pub(super) struct Cell {
    pub(super) seeds: Vec<(u64, u64, [f64; 2])>,
    pub(super) marl_eval: Vec<(u64, serde_json::Value)>,
}

/// The evaluation of the run in `dir` at the sweep's `budget`: the first row at or past it,
/// which must lie within one rollout batch (`batch` env steps) of it — the final evaluation of
/// a run of that budget, or the interval evaluation where a longer run crossed it. A run
/// evaluated only further on has no value at the budget: an error that says so.
fn row_at_budget(dir: &Path, budget: u64, batch: u64) -> Result<u64> {
    let curve = read_eval_curve(dir)?;
    match curve.iter().find(|p| p.env_steps >= budget) {
        Some(p) if p.env_steps < budget + batch => Ok(p.env_steps),
        _ => bail!(
            "{} has no evaluation at the sweep's budget of {budget} env steps (evaluated at {}); \
             give the sweep a budget it was evaluated at",
            dir.display(),
            curve.iter().map(|p| p.env_steps.to_string()).collect::<Vec<_>>().join(", ")
        ),
    }
}

/// The value of metric `m` for the run in `dir` at the budget: the eval row at `at` (greedy),
/// or `sampled`'s evaluation of the checkpoint there; AUC from the greedy curve cut at `budget`.
fn metric_value(dir: &Path, m: &Metric, at: u64, budget: u64, sampled: Option<&Sampled>) -> Result<f64> {
    let x = match (m.source, sampled) {
        (Source::Auc, _) => auc(&read_eval_curve(dir)?, budget),
        (Source::Column(c), Some(e)) => f64::from(match c {
            "eval/success_rate" => e.success_rate,
            "eval/return" => e.mean_return,
            _ => *c
                .strip_prefix("eval/")
                .and_then(|n| e.metrics.get(n))
                .with_context(|| format!("{}: no metric `{c}`", dir.display()))?,
        }),
        (Source::Column(c), None) => {
            let rows = read_eval_columns(dir, &[c])?;
            let row = rows.iter().find(|(s, _)| *s == at).expect("the row at the budget exists");
            f64::from(row.1[0])
        }
    };
    Ok(x * m.scale)
}

/// The run in `dir` evaluated with sampled actions at `at` env steps: its checkpoint there
/// evaluated now, or without that checkpoint (an archive) the final sampled evaluation its
/// summary recorded at that step.
fn sampled_at(dir: &Path, at: u64) -> Result<Sampled> {
    if evagen::run::checkpoint_at(dir, Some(at)).is_ok() {
        let opts =
            EvalOptions { policy: Some(EvalPolicy::Sample), checkpoint: Some(at), ..Default::default() };
        let (_, _, e) = evaluate(dir, &opts).with_context(|| format!("evaluating {}", dir.display()))?;
        return Ok(Sampled {
            success_rate: e.success_rate,
            mean_return: e.mean_return,
            metrics: e.metrics.into_iter().collect(),
        });
    }
    match evagen::run::final_sampled_eval(dir)? {
        Some(e) if e.env_steps == at => {
            Ok(Sampled { success_rate: e.success_rate, mean_return: e.mean_return, metrics: e.metrics })
        }
        _ => bail!(
            "{}: no checkpoint at {at} env steps to evaluate with sampled actions, and no final sampled evaluation there in its summary",
            dir.display()
        ),
    }
}

/// A sampled-action evaluation's values.
struct Sampled {
    success_rate: f32,
    mean_return: f32,
    metrics: BTreeMap<String, f32>,
}

fn read_cell(
    planned: &[&Planned],
    roots: &[PathBuf],
    out: &Path,
    metrics: &[Metric; 2],
    budget: u64,
    sampled: bool,
    json: Option<&[(&'static str, &'static str)]>,
) -> Result<Cell> {
    let mut cell = Cell { seeds: Vec::new(), marl_eval: Vec::new() };
    for p in planned {
        let relative = p.dir.strip_prefix(out).unwrap_or(&p.dir);
        let dirs: Vec<PathBuf> = roots.iter().map(|r| r.join(relative)).collect();
        let dir = dirs.iter().find(|d| d.join("config.toml").is_file()).unwrap_or(&dirs[0]);
        match progress_of(dir, &p.config)? {
            Progress::Completed => {}
            Progress::Differs(keys) => {
                return Err(Error::RunDiffers { dir: dir.clone(), keys }).with_context(|| {
                    format!("the runs under {} are not all of this sweep as it stands", roots_text(roots))
                });
            }
            Progress::Started | Progress::New => continue,
        }
        let at = row_at_budget(dir, budget, p.config.batch_steps())?;
        let evaluation = if sampled { Some(sampled_at(dir, at)?) } else { None };
        let mut values = [0.0; 2];
        for (v, m) in values.iter_mut().zip(metrics) {
            *v = metric_value(dir, m, at, budget, evaluation.as_ref())?;
        }
        cell.seeds.push((p.config.seed, at, values));
        if let Some(names) = json {
            cell.marl_eval.push((p.config.seed, marl::run_entry(dir, names, at)?));
        }
    }
    Ok(cell)
}

fn roots_text(roots: &[PathBuf]) -> String {
    roots.iter().map(|r| r.display().to_string()).collect::<Vec<_>>().join(", ")
}

/// Runs `evagen table`.
pub fn run(args: &TableArgs) -> Result<()> {
    let sweep = Sweep::read(&args.file).with_context(|| format!("reading sweep {}", args.file.display()))?;
    let roots = if args.runs.is_empty() { vec![sweep.out.clone()] } else { args.runs.clone() };
    for root in &roots {
        if !root.is_dir() {
            bail!(
                "{}: no such directory of runs ({}); run the sweep first (`evagen sweep run {}`) or point --runs at its archive",
                root.display(),
                if args.runs.is_empty() { "the sweep's `out`" } else { "--runs" },
                args.file.display()
            );
        }
    }
    let sampled = match args.protocol.as_str() {
        "greedy" => false,
        "sampled" => true,
        other => bail!("--protocol must be greedy or sampled, not `{other}`"),
    };
    let plan = sweep.plan()?;
    let algos: Vec<String> =
        (0..sweep.algos.len()).map(|a| plan[a * sweep.seeds.len()].config.label()).collect();
    let mut cells: BTreeMap<(usize, usize), Cell> = BTreeMap::new();
    let (per_env, seeds) = (sweep.algos.len() * sweep.seeds.len(), sweep.seeds.len());
    for (e, env) in sweep.envs.iter().enumerate() {
        let (_, metrics) = suite(env);
        let json = args.json.as_ref().map(|_| marl::metrics(env));
        for a in 0..algos.len() {
            let first = e * per_env + a * seeds;
            let planned: Vec<&Planned> = plan[first..first + seeds].iter().collect();
            let cell = read_cell(&planned, &roots, &sweep.out, &metrics, sweep.steps, sampled, json)?;
            cells.insert((e, a), cell);
        }
    }
    let found: usize = cells.values().map(|c| c.seeds.len()).sum();
    if found == 0 {
        eprintln!("no run of the sweep has reached its budget under {} yet", roots_text(&roots));
    }
    let paper = args.paper.as_deref().map(Paper::read).transpose()?;
    let table = Filled {
        sweep: &sweep,
        algos,
        cells,
        ci: args.ci,
        protocol: &args.protocol,
        paper,
        all_pairs: args.all_pairs,
    };
    let text = match args.format.as_str() {
        "md" => table.markdown(),
        "tex" => table.latex(),
        "csv" => table.csv(),
        other => bail!("--format must be md, tex or csv, not `{other}`"),
    };
    print!("{text}");
    if let Some(path) = &args.json {
        let json = table.marl_eval();
        std::fs::write(path, serde_json::to_string_pretty(&json)?)
            .with_context(|| format!("writing {}", path.display()))?;
    }
    Ok(())
}
