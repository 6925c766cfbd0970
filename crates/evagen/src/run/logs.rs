//! The run's logs: `train.csv` and `eval.csv` headers and rows, the same rows as JSON lines
//! (`metrics.jsonl`, one object per row with its `log` and every column, empty cells as null),
//! appending, and truncation to a checkpoint on resume.

use std::fs::OpenOptions;
use std::io::Write;
use std::path::Path;

use super::write_file;
use crate::error::Error;
use crate::trainer::{EpisodeSummary, IterStats};

pub(super) fn append_row(path: &Path, fields: &[String]) -> Result<(), Error> {
    let mut f =
        OpenOptions::new().create(true).append(true).open(path).map_err(Error::io("opening", path))?;
    writeln!(f, "{}", fields.join(",")).map_err(Error::io("writing", path))
}

/// Appends one row of the log named `log` (`train`, `eval`) to `metrics.jsonl` in `dir`, as
/// an object of its `header`'s columns (integers and floats as JSON numbers, empty cells as null).
pub(super) fn append_jsonl(dir: &Path, log: &str, header: &[String], row: &[String]) -> Result<(), Error> {
    let mut record = serde_json::Map::new();
    record.insert("log".into(), log.into());
    for (name, cell) in header.iter().zip(row) {
        let value = match cell.parse::<u64>() {
            Ok(n) => Some(serde_json::Number::from(n)),
            Err(_) => cell.parse::<f64>().ok().and_then(serde_json::Number::from_f64),
        };
        record.insert(name.clone(), value.map_or(serde_json::Value::Null, serde_json::Value::Number));
    }
    let line = serde_json::Value::Object(record).to_string();
    append_row(&dir.join("metrics.jsonl"), &[line])
}

/// Drops the records of `metrics.jsonl` past `env_steps` and any partial line.
pub(super) fn truncate_jsonl(path: &Path, env_steps: u64) -> Result<(), Error> {
    let Ok(text) = std::fs::read_to_string(path) else {
        return Ok(()); // a run from before the JSON log
    };
    let mut kept = String::new();
    for line in text.lines() {
        let steps =
            serde_json::from_str::<serde_json::Value>(line).ok().and_then(|v| v["env_steps"].as_f64());
        if steps.is_some_and(|s| s <= env_steps as f64) {
            kept.push_str(line);
            kept.push('\n');
        }
    }
    write_file(path, &kept)
}

/// A CSV log cut back to a checkpoint: its text with the rows past `env_steps` (its first
/// column) dropped, with the header and `#` lines kept. A damaged row (a field count other than
/// the header's, or no step) is dropped only as the last line of the file and only when it
/// cannot hold a row the checkpoint's logs need — the last whole row is at the checkpoint
/// already, or is past it, or no row was due between them (`due`, given the last whole row's
/// step, `None` for no row yet); anywhere else it is an error naming the line, so that a resume
/// never loses a logged row. `None` for a log the run does not have.
pub(super) fn truncated_csv(
    path: &Path,
    env_steps: u64,
    due: impl Fn(Option<u64>) -> bool,
) -> Result<Option<String>, Error> {
    let text = match std::fs::read_to_string(path) {
        Ok(t) => t,
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Ok(None),
        Err(e) => return Err(Error::io("reading", path)(e)),
    };
    let comment = |l: &str| l.starts_with('#');
    let header = text.lines().find(|l| !comment(l));
    let fields = header.map_or(0, |h| h.split(',').count());
    let lines: Vec<&str> = text.lines().collect();
    let mut kept = String::new();
    let mut last_step = None;
    for (k, line) in lines.iter().enumerate() {
        if comment(line) || Some(*line) == header {
            kept.push_str(line);
            kept.push('\n');
            continue;
        }
        let step = line.split(',').next().and_then(|s| s.parse::<u64>().ok());
        match step.filter(|_| line.split(',').count() == fields) {
            Some(s) => {
                if s <= env_steps {
                    kept.push_str(line);
                    kept.push('\n');
                }
                last_step = Some(s);
            }
            None if k + 1 == lines.len()
                && (last_step.is_some_and(|s| s >= env_steps) || !due(last_step)) => {}
            None => {
                return Err(Error::Parse {
                    origin: format!("{} line {}", path.display(), k + 1),
                    message: format!(
                        "a damaged row `{line}` among the rows up to the checkpoint at {env_steps} env steps; \
                         repair or remove it (metrics.jsonl and the TensorBoard events hold the same rows) and resume again"
                    ),
                });
            }
        }
    }
    Ok(Some(kept))
}

fn opt(x: Option<f32>) -> String {
    x.map_or(String::new(), |v| v.to_string())
}

pub(super) fn train_header(metrics: &[&str], extension: &[&str]) -> Vec<String> {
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
    h.extend(extension.iter().map(|c| c.to_string()));
    h
}

/// The bonus's per-step reward means (empty for runs without one): the env's reward and the
/// two intrinsic terms, per agent and step, and the distinct keys counted so far.
const BONUS_COLUMNS: [&str; 4] =
    ["reward/extrinsic", "reward/novelty", "reward/hindsight", "bonus/keys_seen"];

/// EVA-Gen's per-iteration means (empty for other algorithms).
const EVA_COLUMNS: [&str; 16] = [
    "eva/g",
    "eva/w",
    "eva/rho_raw",
    "eva/rho_min",
    "eva/rho_small",
    "eva/rho_tiny",
    "eva/ess",
    "eva/sigma",
    "eva/kl",
    "eva/diffusion_loss",
    "eva/belief_error",
    "eva/belief_error_top10",
    "eva/heldout_error",
    "eva/heldout_error_top10",
    "eva/heldout_error_uniform",
    "eva/heldout_error_uniform_top10",
];

pub(super) fn train_row(s: &IterStats, n_metrics: usize) -> Vec<String> {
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
        let h = e.held_out;
        [
            Some(e.g),
            Some(e.w),
            Some(e.rho_raw),
            Some(e.rho_min),
            Some(e.rho_small),
            Some(e.rho_tiny),
            Some(e.ess),
            Some(e.sigma),
            Some(e.kl),
            Some(e.diffusion_loss),
            Some(e.belief_error),
            Some(e.belief_error_top),
            h.map(|h| h.weighted),
            h.map(|h| h.weighted_top),
            h.map(|h| h.uniform),
            h.map(|h| h.uniform_top),
        ]
    });
    row.extend((0..EVA_COLUMNS.len()).map(|k| opt(eva.and_then(|e| e[k]))));
    let bonus = s.bonus.map(|b| [b.extrinsic, b.novelty, b.hindsight, b.keys_seen]);
    row.extend((0..BONUS_COLUMNS.len()).map(|k| opt(bonus.map(|b| b[k]))));
    row.extend(s.extension.iter().map(|v| opt(*v)));
    row
}

pub(super) fn eval_header(metrics: &[&str]) -> Vec<String> {
    let mut h: Vec<String> =
        ["env_steps", "eval/episodes", "eval/success_rate", "eval/return", "eval/length"]
            .map(String::from)
            .to_vec();
    h.extend(metrics.iter().map(|m| format!("eval/{m}")));
    h
}

/// `eval_episodes.csv`'s header: one row per evaluation episode.
pub(super) fn episodes_header(metrics: &[&str]) -> Vec<String> {
    let mut h: Vec<String> =
        ["env_steps", "episode", "seed", "success", "return", "length"].map(String::from).to_vec();
    h.extend(metrics.iter().map(|m| m.to_string()));
    h
}

/// Appends every episode of the evaluation `e` at `env_steps` to `eval_episodes.csv` in `dir`.
pub(super) fn append_episodes(dir: &Path, env_steps: u64, e: &EpisodeSummary) -> Result<(), Error> {
    for (k, r) in e.per_episode.iter().enumerate() {
        let mut row = vec![
            env_steps.to_string(),
            k.to_string(),
            r.seed.to_string(),
            u8::from(r.success).to_string(),
            r.episode_return.to_string(),
            r.length.to_string(),
        ];
        row.extend(r.metrics.iter().map(|(_, v)| v.to_string()));
        append_row(&dir.join("eval_episodes.csv"), &row)?;
    }
    Ok(())
}

pub(super) fn eval_row(env_steps: u64, e: &EpisodeSummary) -> Vec<String> {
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

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn truncation_keeps_whole_rows_up_to_the_checkpoint_and_refuses_to_lose_one() {
        let path = std::env::temp_dir().join(format!("evagen-truncate-{}.csv", std::process::id()));
        let cut = |text: &str, steps: u64, due: bool| {
            std::fs::write(&path, text).unwrap();
            truncated_csv(&path, steps, |_| due).map(Option::unwrap)
        };
        let every = "env_steps,a,b\n100,1,2\n200,3,4\n300,5,6\n400,7";
        assert_eq!(cut(every, 300, true).unwrap(), "env_steps,a,b\n100,1,2\n200,3,4\n300,5,6\n");
        let partial = "env_steps,a,b\n100,1,2\n200,3";
        assert_eq!(
            cut(partial, 100, true).unwrap(),
            "env_steps,a,b\n100,1,2\n",
            "a partial row past it goes"
        );
        assert_eq!(
            cut(partial, 300, false).unwrap(),
            "env_steps,a,b\n100,1,2\n",
            "as one where none was due"
        );
        let e = cut(partial, 300, true).unwrap_err().to_string();
        assert!(e.contains("line 3") && e.contains("`200,3`") && e.contains("repair"), "{e}");
        let e = cut("env_steps,a,b\n100,1\n200,3,4\n", 300, false).unwrap_err().to_string();
        assert!(e.contains("line 2"), "damage inside the file is never dropped: {e}");
        assert!(cut("env_steps,a,b\n100,1,2\n100,NaN,x,y\n", 300, true).is_err());
        let kept = cut("# written by: x,y\nenv_steps,a,b\n100,1,2\n200,3,4\n", 100, true).unwrap();
        assert_eq!(kept, "# written by: x,y\nenv_steps,a,b\n100,1,2\n", "the provenance line stays");
        std::fs::remove_file(&path).unwrap();
    }

    #[test]
    fn json_lines_hold_every_column_and_truncate_like_the_csv() {
        let dir = std::env::temp_dir().join(format!("evagen-jsonl-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let header: Vec<String> = ["env_steps", "loss/policy", "eva/g"].map(String::from).to_vec();
        for (steps, loss) in [("100", "0.5"), ("200", "-1.25")] {
            append_jsonl(&dir, "train", &header, &[steps.into(), loss.into(), String::new()]).unwrap();
        }
        let path = dir.join("metrics.jsonl");
        let text = std::fs::read_to_string(&path).unwrap();
        assert_eq!(
            text.lines().next().unwrap(),
            r#"{"env_steps":100,"eva/g":null,"log":"train","loss/policy":0.5}"#
        );
        std::fs::write(&path, format!("{text}{{\"env_st")).unwrap();
        truncate_jsonl(&path, 100).unwrap();
        assert_eq!(std::fs::read_to_string(&path).unwrap().lines().count(), 1);
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
