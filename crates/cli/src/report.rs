//! `evagen report`: a table over runs, one row per group of comparable runs ([`crate::runs`]),
//! every seed listed, with mean ± std and AUC, the status of each seed (a run killed without a
//! summary shows as interrupted), and optionally a sampled-action evaluation of each run's
//! newest checkpoint.

use std::path::PathBuf;

use anyhow::{Context, bail};
use evagen::EvalPolicy;
use evagen::run::{EvalOptions, auc, evaluate, steps_to};

use crate::runs::{self, Group};

/// Arguments of `evagen report`.
#[derive(clap::Args)]
pub struct ReportArgs {
    /// Directories searched (recursively) for run directories (those holding `config.toml`).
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

/// `mean ± std` over seeds, or the one value alone: one seed has no spread to show.
fn mean_pm(values: &[f64]) -> String {
    let (mean, sd) = mean_std(values);
    if values.len() > 1 { format!("{mean:.1} ± {sd:.1}") } else { format!("{mean:.1}") }
}

/// "completed" when every seed is, else each seed's status; with the note when the seeds'
/// curves end at different steps.
fn statuses(group: &Group) -> String {
    let mut text = if group.runs.iter().all(|r| r.status == "completed") {
        "completed".to_string()
    } else {
        group.runs.iter().map(|r| format!("s{}: {}", r.config.seed, r.status)).collect::<Vec<_>>().join(", ")
    };
    if let Some(note) = group.length_note() {
        text.push_str(&format!("; {note}"));
    }
    text
}

/// Runs `evagen report`.
pub fn run(args: &ReportArgs) -> anyhow::Result<()> {
    if !(args.threshold > 0.0 && args.threshold <= 1.0) {
        bail!("--threshold {}: a success rate in (0, 1], e.g. 0.95", args.threshold);
    }
    let groups = runs::group(runs::find(&args.dirs)?);
    let pct = |v: f64| 100.0 * v;
    let extra = if args.sampled { " sampled SR % (mean ± std) | sampled ER (mean ± std) |" } else { "" };
    println!(
        "| env | algo | seeds | status | budget | final SR % (mean ± std) | final ER (mean ± std) | AUC % (mean ± std) | steps to SR ≥ {:.0}% per seed |{extra}",
        pct(args.threshold)
    );
    println!("|---|---|---|---|---|---|---|---|---|{}", if args.sampled { "---|---|" } else { "" });
    for group in &groups {
        let rows = &group.runs;
        let last = |r: &runs::Found| r.curve.last().copied();
        let stat = |f: &dyn Fn(&runs::Found) -> f64| mean_pm(&rows.iter().map(f).collect::<Vec<_>>());
        let sr = stat(&|r| pct(last(r).map_or(0.0, |p| f64::from(p.success_rate))));
        let er = stat(&|r| last(r).map_or(0.0, |p| f64::from(p.mean_return)));
        let auc = stat(&|r| pct(auc(&r.curve, r.config.steps)));
        let per_seed: Vec<String> = rows
            .iter()
            .map(|r| {
                let steps = steps_to(&r.curve, args.threshold as f32)
                    .map_or("never".to_string(), |s| format!("{:.0}k", s as f64 / 1e3));
                format!("s{}: {steps}", r.config.seed)
            })
            .collect();
        let sampled = if args.sampled {
            let mut values = Vec::new();
            for r in rows {
                let opts = EvalOptions { policy: Some(EvalPolicy::Sample), ..Default::default() };
                let (_, _, e) =
                    evaluate(&r.dir, &opts).with_context(|| format!("evaluating {}", r.dir.display()))?;
                values.push((pct(f64::from(e.success_rate)), f64::from(e.mean_return)));
            }
            let (sr, er): (Vec<f64>, Vec<f64>) = values.into_iter().unzip();
            format!(" {} | {} |", mean_pm(&sr), mean_pm(&er))
        } else {
            String::new()
        };
        println!(
            "| {} | {} | {} | {} | {} | {sr} | {er} | {auc} | {} |{sampled}",
            group.env,
            group.label,
            rows.len(),
            statuses(group),
            runs::steps_text(rows[0].config.steps),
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

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn mean_and_sample_std() {
        let (m, s) = mean_std(&[1.0, 2.0, 3.0]);
        assert!((m - 2.0).abs() < 1e-12 && (s - 1.0).abs() < 1e-12);
        assert_eq!(mean_std(&[5.0]), (5.0, 0.0));
        assert_eq!((mean_pm(&[5.0]), mean_pm(&[1.0, 3.0])), ("5.0".to_string(), "2.0 ± 1.4".to_string()));
    }
}
