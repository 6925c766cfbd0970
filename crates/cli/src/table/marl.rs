//! A run's entry in marl-eval's JSON (Gorsane et al. 2022; the `instadeepai/marl-eval` README's
//! "Data Structure for Raw Experiment data"): `step_<k>` for every evaluation up to the
//! sweep's budget, each `{"step_count": env steps, metric: [one value per evaluation episode]}`,
//! and `absolute_metrics` with the same metrics at the budget. Rates are fractions in [0, 1]
//! and names have no spaces or `%`, so that every step of every run carries one metric set, as
//! marl-eval's `DiagnoseData` requires.

use std::collections::BTreeMap;
use std::path::Path;

use anyhow::{Context, Result, bail};
use evagen::run::read_eval_columns;
use serde_json::{Map, Value, json};

/// The metrics exported for env `env`: (marl-eval name, `eval_episodes.csv` column).
pub(super) fn metrics(env: &str) -> &'static [(&'static str, &'static str)] {
    match super::suite(env).0 {
        "uavmec" => &[("sr_ls", "sr_ls"), ("vr_ls", "vr_ls"), ("return", "return")],
        "combat" => &[("win_rate", "success"), ("return", "return")],
        _ => &[("success_rate", "success"), ("return", "return")],
    }
}

/// The run in `dir`'s entry, up to its evaluation at `at` env steps (the budget's): from its
/// per-episode log `eval_episodes.csv`, or for a run from before that log (with a warning) from
/// `eval.csv`'s means, one value per evaluation.
pub(super) fn run_entry(dir: &Path, names: &[(&str, &str)], at: u64) -> Result<Value> {
    let steps = match per_episode(dir, names)? {
        Some(steps) => steps,
        None => {
            eprintln!(
                "warning: {} has no eval_episodes.csv (a run from before the per-episode log): its marl-eval entry holds each evaluation's mean as the one value",
                dir.display()
            );
            means(dir, names)?
        }
    };
    let mut entry = Map::new();
    let kept: Vec<(&u64, &Vec<Vec<f64>>)> = steps.iter().filter(|(s, _)| **s <= at).collect();
    for (k, (step, values)) in kept.iter().enumerate() {
        let mut m = metrics_object(names, values);
        m.insert("step_count".into(), json!(step));
        entry.insert(format!("step_{k}"), Value::Object(m));
    }
    let last = steps
        .get(&at)
        .with_context(|| format!("{}: no evaluation episodes at {at} env steps", dir.display()))?;
    entry.insert("absolute_metrics".into(), Value::Object(metrics_object(names, last)));
    Ok(Value::Object(entry))
}

fn metrics_object(names: &[(&str, &str)], values: &[Vec<f64>]) -> Map<String, Value> {
    names.iter().zip(values).map(|((name, _), v)| (name.to_string(), json!(v))).collect()
}

/// Per evaluation step, per metric, every episode's value, from `eval_episodes.csv`; `None`
/// when the run has no such log.
fn per_episode(dir: &Path, names: &[(&str, &str)]) -> Result<Option<BTreeMap<u64, Vec<Vec<f64>>>>> {
    let path = dir.join("eval_episodes.csv");
    let Ok(text) = std::fs::read_to_string(&path) else { return Ok(None) };
    // The provenance line (`# written by: …`) is not data.
    let mut lines = text.lines().enumerate().filter(|(_, l)| !l.starts_with('#'));
    let header: Vec<&str> = lines.next().map(|(_, h)| h.split(',').collect()).unwrap_or_default();
    let col = |name: &str| {
        header
            .iter()
            .position(|h| *h == name)
            .with_context(|| format!("{}: no column `{name}`", path.display()))
    };
    let step_col = col("env_steps")?;
    let cols = names.iter().map(|(_, c)| col(c)).collect::<Result<Vec<_>>>()?;
    let mut steps: BTreeMap<u64, Vec<Vec<f64>>> = BTreeMap::new();
    for (k, line) in lines {
        let cells: Vec<&str> = line.split(',').collect();
        let bad = || format!("{} line {}: bad row `{line}`", path.display(), k + 1);
        if cells.len() != header.len() {
            bail!(bad());
        }
        let step: u64 = cells[step_col].parse().with_context(bad)?;
        let values = steps.entry(step).or_insert_with(|| vec![Vec::new(); names.len()]);
        for (v, &c) in values.iter_mut().zip(&cols) {
            let x: f64 = cells[c].parse().with_context(bad)?;
            anyhow::ensure!(x.is_finite(), bad());
            v.push(x);
        }
    }
    Ok(Some(steps))
}

/// Per evaluation step, per metric, the evaluation's mean as its one value, from `eval.csv`.
fn means(dir: &Path, names: &[(&str, &str)]) -> Result<BTreeMap<u64, Vec<Vec<f64>>>> {
    let columns: Vec<String> = names
        .iter()
        .map(|(_, c)| format!("eval/{}", if *c == "success" { "success_rate" } else { c }))
        .collect();
    let refs: Vec<&str> = columns.iter().map(String::as_str).collect();
    Ok(read_eval_columns(dir, &refs)?
        .into_iter()
        .map(|(step, v)| (step, v.into_iter().map(|x| vec![f64::from(x)]).collect()))
        .collect())
}
