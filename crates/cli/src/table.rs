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
use std::path::PathBuf;

use anyhow::{Context, Result, bail};
use evagen::run::{auc, read_eval_columns, read_eval_curve};
use evagen::sweep::Sweep;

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

/// Whether the run in `dir` finished its `budget` (its summary says completed): a run still
/// going, interrupted or from a smaller budget is not a table entry.
fn completed(dir: &std::path::Path, budget: u64) -> bool {
    let summary = std::fs::read_to_string(dir.join("summary.json")).ok();
    let summary = summary.and_then(|t| serde_json::from_str::<serde_json::Value>(&t).ok());
    summary
        .is_some_and(|s| s["status"] == "completed" && s["env_steps"].as_u64().is_some_and(|n| n >= budget))
}

/// One (env, method) cell: per seed found, its final env steps and the two metrics.
struct Cell {
    seeds: Vec<(u64, u64, [f64; 2])>,
}

fn read_cell(
    dir_of: impl Fn(u64) -> PathBuf,
    seeds: &[u64],
    metrics: &[Metric; 2],
    budget: u64,
    sampled: bool,
) -> Result<Cell> {
    let mut found = Vec::new();
    for &seed in seeds {
        let dir = dir_of(seed);
        if !completed(&dir, budget) {
            continue;
        }
        let evaluation = if sampled {
            let opts =
                evagen::run::EvalOptions { policy: Some(evagen::EvalPolicy::Sample), ..Default::default() };
            Some(
                evagen::run::evaluate(&dir, &opts)
                    .with_context(|| format!("evaluating {}", dir.display()))?,
            )
        } else {
            None
        };
        let mut values = [0.0; 2];
        let mut steps = 0;
        for (v, m) in values.iter_mut().zip(metrics) {
            let (at, x) = match (m.source, &evaluation) {
                (Source::Column(c), Some((at, _, e))) => {
                    let x = match c {
                        "eval/success_rate" => e.success_rate,
                        "eval/return" => e.mean_return,
                        _ => e
                            .metrics
                            .iter()
                            .find(|(n, _)| c.strip_prefix("eval/") == Some(n))
                            .map_or(f32::NAN, |m| m.1),
                    };
                    (*at, f64::from(x))
                }
                (Source::Column(c), None) => {
                    let rows = read_eval_columns(&dir, &[c])?;
                    let (at, v) = rows.last().with_context(|| format!("{}: no evaluation", dir.display()))?;
                    (*at, f64::from(v[0]))
                }
                (Source::Auc, _) => {
                    let curve = read_eval_curve(&dir)?;
                    (curve.last().map_or(0, |p| p.env_steps), auc(&curve, budget))
                }
            };
            steps = at;
            *v = x * m.scale;
        }
        found.push((seed, steps, values));
    }
    Ok(Cell { seeds: found })
}

/// Runs `evagen table`.
pub fn run(args: &TableArgs) -> Result<()> {
    let sweep = Sweep::read(&args.file).with_context(|| format!("reading sweep {}", args.file.display()))?;
    let roots = if args.runs.is_empty() { vec![sweep.out.clone()] } else { args.runs.clone() };
    let sampled = match args.protocol.as_str() {
        "greedy" => false,
        "sampled" => true,
        other => bail!("--protocol must be greedy or sampled, not `{other}`"),
    };
    let plan = sweep.plan()?;
    let algos: Vec<String> = sweep.algos.iter().map(|a| a.algo.clone()).collect();
    let mut cells: BTreeMap<(usize, usize), Cell> = BTreeMap::new();
    let per_env = sweep.algos.len() * sweep.seeds.len();
    for (e, env) in sweep.envs.iter().enumerate() {
        let (_, metrics) = suite(env);
        for a in 0..algos.len() {
            let first = &plan[e * per_env + a * sweep.seeds.len()];
            let relative = first.dir.strip_prefix(&sweep.out).unwrap_or(&first.dir).to_path_buf();
            let seed_dir = |seed: u64| {
                let dirs: Vec<PathBuf> =
                    roots.iter().map(|r| r.join(relative.with_file_name(format!("seed{seed}")))).collect();
                dirs.iter().find(|d| d.join("summary.json").exists()).unwrap_or(&dirs[0]).clone()
            };
            cells.insert((e, a), read_cell(seed_dir, &sweep.seeds, &metrics, sweep.steps, sampled)?);
        }
    }
    let paper = args.paper.as_deref().map(Paper::read).transpose()?;
    let table = Filled { sweep: &sweep, algos, cells, ci: args.ci, protocol: &args.protocol, paper };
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
