//! `evagen table`: a sweep's results as the paper's table layout — one row per env, one
//! column per method, each cell the mean ± std over the seeds found of the suite's two metrics
//! (GridWorld: SR %, AUC %; combat: WR %, ER; UAV-MEC: SR = LS success %, VR_LS %), the best
//! primary value per row in bold, missing runs as "–"; then the IQM of the primary metric over
//! every (task, seed) per method with its stratified bootstrap CI and the probability that
//! EVA-Gen improves on each other method (`evagen::statistics`). `--json` writes the same
//! numbers in marl-eval's nesting (suite → task → method → seed → step and absolute metrics).

use std::collections::BTreeMap;
use std::path::PathBuf;

use anyhow::{Context, Result, bail};
use evagen::run::{auc, read_eval_columns, read_eval_curve};
use evagen::statistics::{iqm, mean_std, probability_of_improvement, stratified_bootstrap_ci};
use evagen::sweep::Sweep;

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

/// `mean ± std` (one seed: the value alone), with `[lo, hi]` when asked.
fn cell_text(xs: &[f64], ci: bool, k: usize) -> String {
    let (mean, std) = mean_std(xs);
    let mut s = match std {
        Some(sd) => format!("{mean:.1} ± {sd:.1}"),
        None => format!("{mean:.1}"),
    };
    if ci && xs.len() > 1 {
        let (lo, hi) = stratified_bootstrap_ci(&[xs.to_vec()], |v| mean_std(v).0, 2000, 0.95, k as u64);
        s.push_str(&format!(" [{lo:.1}, {hi:.1}]"));
    }
    s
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
    let protocol = args.protocol.as_str();
    let text = match args.format.as_str() {
        "md" => markdown(&sweep, &algos, &cells, args.ci, protocol),
        "tex" => latex(&sweep, &algos, &cells, args.ci, protocol),
        "csv" => csv(&sweep, &algos, &cells),
        other => bail!("--format must be md, tex or csv, not `{other}`"),
    };
    print!("{text}");
    if let Some(path) = &args.json {
        let json = marl_eval(&sweep, &algos, &cells);
        std::fs::write(path, serde_json::to_string_pretty(&json)?)
            .with_context(|| format!("writing {}", path.display()))?;
    }
    Ok(())
}

/// The caption: budget, seeds, protocol, and which cells lack seeds.
fn caption(sweep: &Sweep, cells: &BTreeMap<(usize, usize), Cell>, protocol: &str) -> String {
    let want = sweep.seeds.len();
    let short = cells.values().filter(|c| c.seeds.len() < want).count();
    let mut s = format!(
        "`{}`: final {protocol} evaluation, mean ± std over seeds {:?} at {} env steps per run",
        sweep.name, sweep.seeds, sweep.steps
    );
    if short > 0 {
        s.push_str(&format!(
            "; {short} of {} cells have fewer than {want} completed seeds (n shown, – for none)",
            cells.len()
        ));
    }
    s
}

/// Every row's cell texts and the index of the best primary value.
fn rows(
    sweep: &Sweep,
    algos: &[String],
    cells: &BTreeMap<(usize, usize), Cell>,
    ci: bool,
) -> Vec<(String, Vec<String>, Vec<usize>)> {
    sweep
        .envs
        .iter()
        .enumerate()
        .map(|(e, env)| {
            let (_, m) = suite(env);
            let mut means = Vec::new();
            let texts = (0..algos.len())
                .map(|a| {
                    let cell = &cells[&(e, a)];
                    if cell.seeds.is_empty() {
                        return "–".to_string();
                    }
                    let col = |k: usize| cell.seeds.iter().map(|s| s.2[k]).collect::<Vec<f64>>();
                    means.push((a, mean_std(&col(0)).0));
                    let n = if cell.seeds.len() < sweep.seeds.len() {
                        format!(" (n={})", cell.seeds.len())
                    } else {
                        String::new()
                    };
                    format!(
                        "{} / {}{n}",
                        cell_text(&col(0), ci, e * 100 + a),
                        cell_text(&col(1), ci, e * 100 + a + 50)
                    )
                })
                .collect();
            (format!("{env} ({}, {})", m[0].name, m[1].name), texts, best(&means, m[0].higher_is_better))
        })
        .collect()
}

/// The methods with the best mean (all of them on a tie at the top), none when every method
/// has the same mean.
fn best(means: &[(usize, f64)], higher_is_better: bool) -> Vec<usize> {
    let key = |m: f64| if higher_is_better { m } else { -m };
    let Some(top) = means.iter().map(|&(_, m)| key(m)).reduce(f64::max) else { return Vec::new() };
    let at_top: Vec<usize> = means.iter().filter(|&&(_, m)| key(m) == top).map(|&(a, _)| a).collect();
    if at_top.len() == means.len() && means.len() > 1 { Vec::new() } else { at_top }
}

/// Per method: the primary metric's (task × seed) scores.
fn scores(sweep: &Sweep, algos: &[String], cells: &BTreeMap<(usize, usize), Cell>) -> Vec<Vec<Vec<f64>>> {
    (0..algos.len())
        .map(|a| {
            (0..sweep.envs.len()).map(|e| cells[&(e, a)].seeds.iter().map(|s| s.2[0]).collect()).collect()
        })
        .collect()
}

/// The aggregate lines: IQM with its CI per method, and P(EVA-Gen > X) (one suite's metric
/// direction: the first env's).
fn aggregate(sweep: &Sweep, algos: &[String], cells: &BTreeMap<(usize, usize), Cell>) -> Vec<String> {
    let per_algo = scores(sweep, algos, cells);
    let mut lines = Vec::new();
    for (a, s) in algos.iter().zip(&per_algo) {
        let tasks: Vec<Vec<f64>> = s.iter().filter(|t| !t.is_empty()).cloned().collect();
        if tasks.is_empty() {
            lines.push(format!("{a}: no runs"));
            continue;
        }
        let flat: Vec<f64> = tasks.iter().flatten().copied().collect();
        let (lo, hi) = stratified_bootstrap_ci(&tasks, iqm, 2000, 0.95, 7);
        lines.push(format!(
            "{a}: IQM {:.1} [{lo:.1}, {hi:.1}] over {} runs on {} tasks",
            iqm(&flat),
            flat.len(),
            tasks.len()
        ));
    }
    if let Some(eva) = algos.iter().position(|a| a == "eva-gen") {
        let higher = suite(&sweep.envs[0]).1[0].higher_is_better;
        for (b, name) in algos.iter().enumerate().filter(|(b, _)| *b != eva) {
            let (x, y) = if higher { (&per_algo[eva], &per_algo[b]) } else { (&per_algo[b], &per_algo[eva]) };
            if let Some(p) = probability_of_improvement(x, y) {
                lines.push(format!("P(eva-gen > {name}) = {p:.2}"));
            }
        }
    }
    lines
}

fn markdown(
    sweep: &Sweep,
    algos: &[String],
    cells: &BTreeMap<(usize, usize), Cell>,
    ci: bool,
    protocol: &str,
) -> String {
    let mut s = format!(
        "{}\n\n| env (metrics) | {} |\n|---|{}\n",
        caption(sweep, cells, protocol),
        algos.join(" | "),
        "---|".repeat(algos.len())
    );
    for (label, texts, best) in rows(sweep, algos, cells, ci) {
        let texts: Vec<String> = texts
            .into_iter()
            .enumerate()
            .map(|(a, t)| if best.contains(&a) { format!("**{t}**") } else { t })
            .collect();
        s.push_str(&format!("| {label} | {} |\n", texts.join(" | ")));
    }
    s.push('\n');
    for line in aggregate(sweep, algos, cells) {
        s.push_str(&format!("- {line}\n"));
    }
    s
}

fn latex(
    sweep: &Sweep,
    algos: &[String],
    cells: &BTreeMap<(usize, usize), Cell>,
    ci: bool,
    protocol: &str,
) -> String {
    let esc = |t: &str| t.replace('%', "\\%").replace('_', "\\_").replace('±', "$\\pm$").replace('–', "--");
    let mut s = format!(
        "\\begin{{table}}[t]\n\\centering\n\\caption{{{}}}\n\\begin{{tabular}}{{l{}}}\n\\hline\nenv (metrics) & {} \\\\\n\\hline\n",
        esc(&caption(sweep, cells, protocol).replace('`', "")),
        "c".repeat(algos.len()),
        algos.iter().map(|a| esc(a)).collect::<Vec<_>>().join(" & ")
    );
    for (label, texts, best) in rows(sweep, algos, cells, ci) {
        let texts: Vec<String> = texts
            .iter()
            .enumerate()
            .map(|(a, t)| if best.contains(&a) { format!("\\textbf{{{}}}", esc(t)) } else { esc(t) })
            .collect();
        s.push_str(&format!("{} & {} \\\\\n", esc(&label), texts.join(" & ")));
    }
    s.push_str("\\hline\n\\end{tabular}\n\\end{table}\n");
    for line in aggregate(sweep, algos, cells) {
        s.push_str(&format!("% {line}\n"));
    }
    s
}

fn csv(sweep: &Sweep, algos: &[String], cells: &BTreeMap<(usize, usize), Cell>) -> String {
    let mut s = String::from("env,metric,algo,seeds,mean,std,values\n");
    for (e, env) in sweep.envs.iter().enumerate() {
        let (_, m) = suite(env);
        for (a, algo) in algos.iter().enumerate() {
            let cell = &cells[&(e, a)];
            for (k, metric) in m.iter().enumerate() {
                let xs: Vec<f64> = cell.seeds.iter().map(|s| s.2[k]).collect();
                let (mean, std) = if xs.is_empty() {
                    (String::new(), String::new())
                } else {
                    let (mu, sd) = mean_std(&xs);
                    (format!("{mu}"), sd.map_or(String::new(), |v| v.to_string()))
                };
                let values: Vec<String> = xs.iter().map(f64::to_string).collect();
                s.push_str(&format!(
                    "{env},{},{algo},{},{mean},{std},{}\n",
                    metric.name,
                    xs.len(),
                    values.join(";")
                ));
            }
        }
    }
    s
}

/// marl-eval's nesting: suite → task → method → `seed_<k>` → {`step_0`: {`step_count`, metrics},
/// `absolute_metrics`: {metrics}}, each metric a one-element list.
fn marl_eval(sweep: &Sweep, algos: &[String], cells: &BTreeMap<(usize, usize), Cell>) -> serde_json::Value {
    let mut root = serde_json::Map::new();
    for (e, env) in sweep.envs.iter().enumerate() {
        let (suite_name, m) = suite(env);
        let task = root.entry(suite_name).or_insert_with(|| serde_json::json!({}));
        let mut methods = serde_json::Map::new();
        for (a, algo) in algos.iter().enumerate() {
            let mut runs = serde_json::Map::new();
            for (seed, steps, v) in &cells[&(e, a)].seeds {
                let metrics: serde_json::Map<String, serde_json::Value> =
                    m.iter().zip(v).map(|(m, x)| (m.name.to_string(), serde_json::json!([x]))).collect();
                let mut step = metrics.clone();
                step.insert("step_count".into(), serde_json::json!(steps));
                runs.insert(
                    format!("seed_{seed}"),
                    serde_json::json!({"step_0": step, "absolute_metrics": metrics}),
                );
            }
            methods.insert(algo.clone(), serde_json::Value::Object(runs));
        }
        task[env.as_str()] = serde_json::Value::Object(methods);
    }
    serde_json::Value::Object(root)
}

#[cfg(test)]
mod tests {
    use super::best;

    #[test]
    fn the_best_are_bold_ties_included_but_not_a_row_where_all_tie() {
        assert_eq!(best(&[(0, 1.0), (1, 3.0), (3, 3.0)], true), vec![1, 3]);
        assert_eq!(best(&[(0, 1.0), (1, 3.0)], false), vec![0], "lower is better (VR_LS)");
        assert_eq!(best(&[(0, 0.0), (2, 0.0)], true), Vec::<usize>::new());
        assert_eq!(best(&[(2, 5.0)], true), vec![2]);
    }
}
