//! `evagen report`: tables over finished runs, every seed listed, with mean ± std and AUC, and
//! optionally a sampled-action evaluation of each run's newest checkpoint.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use anyhow::{Context, bail};
use evagen::run::{auc, read_eval_curve, steps_to};

/// Arguments of `evagen report`.
#[derive(clap::Args)]
pub struct ReportArgs {
    /// Directories searched (recursively) for run directories (those holding `summary.json`).
    #[arg(required = true)]
    dirs: Vec<PathBuf>,
    /// Success-rate threshold for the "steps to SR" column.
    #[arg(long, default_value_t = 0.95)]
    threshold: f64,
    /// Also evaluate each run's newest checkpoint with actions sampled from the policy (its
    /// `eval_episodes`, fixed streams) and add those SR and ER columns.
    #[arg(long)]
    sampled: bool,
}

/// What the report needs from one run.
struct RunRow {
    env: String,
    algo: String,
    seed: u64,
    env_steps: f64,
    final_sr: f64,
    final_return: f64,
    /// Area under the greedy success curve over the run's budget, in [0, 1].
    auc: f64,
    /// First evaluated env step with SR ≥ threshold.
    steps_to_threshold: Option<u64>,
    /// SR and return of the newest checkpoint under sampled actions (with `--sampled`).
    sampled: Option<(f64, f64)>,
    /// How the run ended (`summary.json`'s `status`).
    status: String,
}

/// `mean ± std` over seeds, or the one value alone: one seed has no spread to show.
fn mean_pm(values: &[f64]) -> String {
    let (mean, sd) = mean_std(values);
    if values.len() > 1 { format!("{mean:.1} ± {sd:.1}") } else { format!("{mean:.1}") }
}

/// "completed" when every seed is, else each seed's status.
fn statuses(rows: &[RunRow]) -> String {
    if rows.iter().all(|r| r.status == "completed") {
        return "completed".into();
    }
    rows.iter().map(|r| format!("s{}: {}", r.seed, r.status)).collect::<Vec<_>>().join(", ")
}

/// Runs `evagen report`.
pub fn run(args: &ReportArgs) -> anyhow::Result<()> {
    let summaries = run_summaries(&args.dirs)?;
    let mut groups: BTreeMap<(String, String), Vec<RunRow>> = BTreeMap::new();
    for path in summaries {
        let dir = path.parent().expect("a file has a parent");
        let mut row = read_run(dir, args.threshold)?;
        if args.sampled {
            let (_, _, e) = evagen::run::evaluate(
                dir,
                &evagen::run::EvalOptions { policy: Some(evagen::EvalPolicy::Sample), ..Default::default() },
            )
            .with_context(|| format!("evaluating {}", dir.display()))?;
            row.sampled = Some((f64::from(e.success_rate), f64::from(e.mean_return)));
        }
        groups.entry((row.env.clone(), row.algo.clone())).or_default().push(row);
    }
    let pct = |v: f64| 100.0 * v;
    let extra = if args.sampled { " sampled SR % (mean ± std) | sampled ER (mean ± std) |" } else { "" };
    println!(
        "| env | algo | seeds | status | budget | final SR % (mean ± std) | final ER (mean ± std) | AUC % (mean ± std) | steps to SR ≥ {:.0}% per seed |{extra}",
        pct(args.threshold)
    );
    println!("|---|---|---|---|---|---|---|---|---|{}", if args.sampled { "---|---|" } else { "" });
    for ((env, algo), mut rows) in groups {
        rows.sort_by_key(|r| r.seed);
        let stat = |f: &dyn Fn(&RunRow) -> f64| mean_pm(&rows.iter().map(f).collect::<Vec<_>>());
        let (sr, er, auc) = (stat(&|r| pct(r.final_sr)), stat(&|r| r.final_return), stat(&|r| pct(r.auc)));
        let per_seed: Vec<String> = rows
            .iter()
            .map(|r| {
                let steps =
                    r.steps_to_threshold.map_or("never".to_string(), |s| format!("{:.0}k", s as f64 / 1e3));
                format!("s{}: {steps}", r.seed)
            })
            .collect();
        let budget = rows.iter().map(|r| r.env_steps).fold(0.0, f64::max);
        let sampled = if args.sampled {
            let sr = stat(&|r| pct(r.sampled.map_or(0.0, |s| s.0)));
            let er = stat(&|r| r.sampled.map_or(0.0, |s| s.1));
            format!(" {sr} | {er} |")
        } else {
            String::new()
        };
        println!(
            "| {env} | {algo} | {} | {} | {:.0}k | {sr} | {er} | {auc} | {} |{sampled}",
            rows.len(),
            statuses(&rows),
            budget / 1e3,
            per_seed.join(", ")
        );
    }
    Ok(())
}

/// Mean and sample standard deviation (0 for a single value).
fn mean_std(values: &[f64]) -> (f64, f64) {
    let n = values.len() as f64;
    let mean = values.iter().sum::<f64>() / n;
    let var = if values.len() > 1 {
        values.iter().map(|v| (v - mean).powi(2)).sum::<f64>() / (n - 1.0)
    } else {
        0.0
    };
    (mean, var.sqrt())
}

/// Every run's `summary.json` under `dirs`; none is an error naming the directories.
pub(crate) fn run_summaries(dirs: &[PathBuf]) -> anyhow::Result<Vec<PathBuf>> {
    let mut summaries = Vec::new();
    for dir in dirs {
        find_summaries(dir, &mut summaries)?;
    }
    if summaries.is_empty() {
        bail!("no run directories (with summary.json) under {dirs:?}");
    }
    Ok(summaries)
}

/// Every `summary.json` under `dir` (recursively, in path order; a run directory's own
/// subdirectories are not searched).
fn find_summaries(dir: &Path, out: &mut Vec<PathBuf>) -> anyhow::Result<()> {
    let summary = dir.join("summary.json");
    if summary.is_file() {
        out.push(summary);
        return Ok(());
    }
    let entries = std::fs::read_dir(dir).with_context(|| format!("reading {}", dir.display()))?;
    let mut subdirs: Vec<PathBuf> =
        entries.filter_map(|e| e.ok().map(|e| e.path())).filter(|p| p.is_dir()).collect();
    subdirs.sort();
    for sub in subdirs {
        find_summaries(&sub, out)?;
    }
    Ok(())
}

/// A run directory's `summary.json`.
fn summary(dir: &Path) -> anyhow::Result<serde_json::Value> {
    let text = std::fs::read_to_string(dir.join("summary.json"))
        .with_context(|| format!("reading {}/summary.json", dir.display()))?;
    serde_json::from_str(&text).with_context(|| format!("parsing {}/summary.json", dir.display()))
}

/// A summary's field `k`, or an error naming the run and the field.
fn field<'a>(s: &'a serde_json::Value, dir: &Path, k: &str) -> anyhow::Result<&'a serde_json::Value> {
    s.get(k).with_context(|| format!("{}/summary.json has no `{k}`", dir.display()))
}

/// A run's env and algorithm label, from its summary.
pub(crate) fn read_label(dir: &Path) -> anyhow::Result<(String, String)> {
    let s = summary(dir)?;
    Ok((env_label(&s, dir)?, field(&s, dir, "algo")?.as_str().unwrap_or_default().to_string()))
}

/// A summary's env, with the options it ran under where they are not the defaults (e.g.
/// `3m/CBC (collisions=push)`), so runs of different rules are never grouped together.
fn env_label(s: &serde_json::Value, dir: &Path) -> anyhow::Result<String> {
    let env = field(s, dir, "env")?.as_str().unwrap_or_default();
    Ok(match s.get("env_options").and_then(serde_json::Value::as_str) {
        Some(options) => format!("{env} ({options})"),
        None => env.to_string(),
    })
}

fn read_run(dir: &Path, threshold: f64) -> anyhow::Result<RunRow> {
    let s = summary(dir)?;
    let field = |k: &str| field(&s, dir, k);
    let curve = read_eval_curve(dir)?;
    let env_steps = field("env_steps")?.as_u64().unwrap_or(0);
    let (final_sr, final_return) =
        curve.last().map_or((0.0, 0.0), |p| (f64::from(p.success_rate), f64::from(p.mean_return)));
    Ok(RunRow {
        env: env_label(&s, dir)?,
        algo: field("algo")?.as_str().unwrap_or_default().to_string(),
        seed: field("seed")?.as_u64().unwrap_or_default(),
        env_steps: env_steps as f64,
        final_sr,
        final_return,
        auc: auc(&curve, env_steps),
        steps_to_threshold: steps_to(&curve, threshold as f32),
        sampled: None,
        status: field("status")?.as_str().unwrap_or("unknown").to_string(),
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn env_label_keeps_runs_of_other_rules_apart() {
        let dir = Path::new("run");
        let push = serde_json::json!({"env": "3m/CBC", "env_options": "collisions=push"});
        assert_eq!(env_label(&push, dir).unwrap(), "3m/CBC (collisions=push)");
        let default = serde_json::json!({"env": "3m/CBC", "env_options": null});
        assert_eq!(env_label(&default, dir).unwrap(), "3m/CBC");
        let older = serde_json::json!({"env": "3m/CBC"});
        assert_eq!(env_label(&older, dir).unwrap(), "3m/CBC", "summaries from before the field");
        assert!(env_label(&serde_json::json!({}), dir).unwrap_err().to_string().contains("no `env`"));
    }

    #[test]
    fn mean_and_sample_std() {
        let (m, s) = mean_std(&[1.0, 2.0, 3.0]);
        assert!((m - 2.0).abs() < 1e-12 && (s - 1.0).abs() < 1e-12);
        assert_eq!(mean_std(&[5.0]), (5.0, 0.0));
        assert_eq!((mean_pm(&[5.0]), mean_pm(&[1.0, 3.0])), ("5.0".to_string(), "2.0 ± 1.4".to_string()));
    }
}
