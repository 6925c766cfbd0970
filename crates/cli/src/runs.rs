//! Run directories found under the directories `report` and `plot` are given, and their
//! grouping: runs are one group only when everything that defines a run is the same — env (with
//! its options), method, budget and the whole config — seeds aside. Groups that share an env and
//! a method are labelled by the keys they differ in, so incomparable runs are never merged.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use anyhow::{Context, Result, bail};
use evagen::Config;
use evagen::run::{EvalPoint, is_locked, read_config, read_eval_curve};

/// One run directory as found.
pub(crate) struct Found {
    /// Its directory.
    pub(crate) dir: PathBuf,
    /// Its resolved config (`config.toml`).
    pub(crate) config: Config,
    /// How it stands: its summary's status, `running` while a process holds its lock, or
    /// `interrupted (killed: no summary)` when its process died without one.
    pub(crate) status: String,
    /// Its greedy evaluation curve.
    pub(crate) curve: Vec<EvalPoint>,
}

/// Runs of one identity: the same config but for the seed.
pub(crate) struct Group {
    /// `env (options)`, e.g. `3m/CBC (enemy_ai=attack_move)`.
    pub(crate) env: String,
    /// The method, with the keys this group differs in from others of its env and method, e.g.
    /// `mappo [steps=100000]`.
    pub(crate) label: String,
    /// Its runs, by seed.
    pub(crate) runs: Vec<Found>,
}

impl Group {
    /// A note when its seeds' curves end at different env steps (`None` when they agree).
    pub(crate) fn length_note(&self) -> Option<String> {
        let ends: Vec<u64> = self.runs.iter().map(|r| r.curve.last().map_or(0, |p| p.env_steps)).collect();
        (ends.iter().min() != ends.iter().max()).then(|| {
            let each: Vec<String> = self
                .runs
                .iter()
                .zip(&ends)
                .map(|(r, e)| format!("s{} {}", r.config.seed, steps_text(*e)))
                .collect();
            format!("seeds end at different steps: {}", each.join(", "))
        })
    }
}

/// `120k`, `1.5M`.
pub(crate) fn steps_text(steps: u64) -> String {
    if steps >= 1_000_000 {
        format!("{:.1}M", steps as f64 / 1e6)
    } else {
        format!("{:.0}k", steps as f64 / 1e3)
    }
}

/// Every run directory (one holding `config.toml`) under `dirs`, in path order; none is an
/// error naming the directories.
pub(crate) fn find(dirs: &[PathBuf]) -> Result<Vec<Found>> {
    let mut paths = Vec::new();
    for dir in dirs {
        if !dir.is_dir() {
            bail!("{}: no such directory", dir.display());
        }
        walk(dir, &mut paths)?;
    }
    if paths.is_empty() {
        let names: Vec<String> = dirs.iter().map(|d| d.display().to_string()).collect();
        bail!("no run directories (with config.toml) under {}", names.join(", "));
    }
    paths.iter().map(|dir| read(dir)).collect()
}

fn walk(dir: &Path, out: &mut Vec<PathBuf>) -> Result<()> {
    if dir.join("config.toml").is_file() {
        out.push(dir.to_path_buf());
        return Ok(());
    }
    let entries = std::fs::read_dir(dir).with_context(|| format!("reading {}", dir.display()))?;
    let mut subdirs: Vec<PathBuf> =
        entries.filter_map(|e| e.ok().map(|e| e.path())).filter(|p| p.is_dir()).collect();
    subdirs.sort();
    for sub in subdirs {
        walk(&sub, out)?;
    }
    Ok(())
}

fn read(dir: &Path) -> Result<Found> {
    let config = read_config(dir)?.expect("found by its config.toml");
    let summary = dir.join("summary.json");
    let status = if is_locked(dir) {
        "running".to_string()
    } else if summary.is_file() {
        let text =
            std::fs::read_to_string(&summary).with_context(|| format!("reading {}", summary.display()))?;
        let value: serde_json::Value =
            serde_json::from_str(&text).with_context(|| format!("parsing {}", summary.display()))?;
        value["status"].as_str().unwrap_or("unknown").to_string()
    } else {
        "interrupted (killed: no summary)".to_string()
    };
    Ok(Found { dir: dir.to_path_buf(), curve: read_eval_curve(dir)?, config, status })
}

/// The runs grouped by identity, in (env, method) order, seeds sorted within a group. Groups of
/// one env and method are labelled by every key in which any two of them differ, each with its
/// own value, in key order.
pub(crate) fn group(runs: Vec<Found>) -> Vec<Group> {
    let mut by_identity: BTreeMap<(String, String, String), Vec<Found>> = BTreeMap::new();
    for run in runs {
        let c = &run.config;
        let env = match c.env_options().label_for(&c.env) {
            Some(options) => format!("{} ({options})", c.env),
            None => c.env.clone(),
        };
        let identity = Config { seed: 0, keep_checkpoints: 0, ..c.canonical() }.to_toml();
        by_identity.entry((env, c.label(), identity)).or_default().push(run);
    }
    let mut keys: BTreeMap<(String, String), Vec<String>> = BTreeMap::new();
    let firsts: Vec<(&(String, String, String), Config)> =
        by_identity.iter().map(|(k, runs)| (k, runs[0].config.canonical())).collect();
    for (a, ca) in &firsts {
        for (b, cb) in &firsts {
            if (&a.0, &a.1) == (&b.0, &b.1) {
                let family = keys.entry((a.0.clone(), a.1.clone())).or_default();
                for d in ca.differences_except(cb, &["seed", "keep_checkpoints"]) {
                    let key = d.split(": ").next().unwrap_or_default().to_string();
                    if !family.contains(&key) {
                        family.push(key);
                    }
                }
            }
        }
    }
    by_identity
        .into_iter()
        .map(|((env, label, _), mut runs)| {
            runs.sort_by_key(|r| r.config.seed);
            let mut differing = keys.get(&(env.clone(), label.clone())).cloned().unwrap_or_default();
            differing.sort();
            let c = &runs[0].config;
            let label = if differing.is_empty() {
                label
            } else {
                let each: Vec<String> = differing.iter().map(|k| format!("{k}={}", c.value_of(k))).collect();
                format!("{label} [{}]", each.join(", "))
            };
            Group { env, label, runs }
        })
        .collect()
}
