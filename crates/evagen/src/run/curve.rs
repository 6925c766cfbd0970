//! A run's evaluation curve (`eval.csv`) and its statistics: steps to a success rate, AUC; the
//! columns of its logs (`eval.csv`, `train.csv`).

use std::path::Path;

use serde::Serialize;

use crate::error::Error;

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

/// The evaluation curve of a run directory: `eval.csv`'s env steps, success rate and return,
/// found by their column names; a malformed row is an error naming the file and the row.
pub fn read_eval_curve(dir: &Path) -> Result<Vec<EvalPoint>, Error> {
    let rows = read_eval_columns(dir, &["eval/success_rate", "eval/return"])?;
    Ok(rows
        .into_iter()
        .map(|(env_steps, v)| EvalPoint { env_steps, success_rate: v[0], mean_return: v[1] })
        .collect())
}

/// The env steps and the named columns (e.g. `eval/vr_ls`) of every row of a run directory's
/// `eval.csv` (lines starting with `#`, the provenance line, skipped); a missing column, a row
/// with another number of fields than the header (cut short), a value that is not a finite
/// number or steps that do not increase is an error naming the file and the row.
pub fn read_eval_columns(dir: &Path, names: &[&str]) -> Result<Vec<(u64, Vec<f32>)>, Error> {
    read_columns(&dir.join("eval.csv"), names, false)
}

/// [`read_eval_columns`] of a run directory's `train.csv` (one row per iteration), e.g.
/// `loss/entropy` or `reward/novelty`; rows where the named cells are empty (a column that
/// some iterations do not log) are left out.
pub fn read_train_columns(dir: &Path, names: &[&str]) -> Result<Vec<(u64, Vec<f32>)>, Error> {
    read_columns(&dir.join("train.csv"), names, true)
}

/// The env steps and the named columns of every row of the log at `path`; with `skip_empty`,
/// rows whose named cells are all empty are left out.
fn read_columns(path: &Path, names: &[&str], skip_empty: bool) -> Result<Vec<(u64, Vec<f32>)>, Error> {
    let text = std::fs::read_to_string(path).map_err(Error::io("reading", path))?;
    let bad = |message: String| Error::Parse { origin: path.display().to_string(), message };
    let mut lines = text.lines().filter(|l| !l.starts_with('#'));
    let header: Vec<&str> = lines.next().unwrap_or_default().split(',').collect();
    let mut last_step = None;
    let col = |name: &str| {
        header
            .iter()
            .position(|h| *h == name)
            .ok_or_else(|| bad(format!("no column `{name}` (it has {})", header.join(", "))))
    };
    let steps = col("env_steps")?;
    let cols = names.iter().map(|n| col(n)).collect::<Result<Vec<_>, _>>()?;
    let mut rows = Vec::new();
    for line in lines {
        let cells: Vec<&str> = line.split(',').collect();
        let cell = |i: usize| cells.get(i).copied().unwrap_or_default();
        let row = |why: &str| bad(format!("bad row `{line}`: {why}"));
        if cells.len() != header.len() {
            return Err(row(&format!("{} fields, the header has {}", cells.len(), header.len())));
        }
        let step: u64 = cell(steps).parse().map_err(|_| row("no env step"))?;
        if last_step.is_some_and(|s| s >= step) {
            return Err(row("its env steps do not follow the previous row's"));
        }
        last_step = Some(step);
        if skip_empty && cols.iter().all(|&c| cell(c).is_empty()) {
            continue;
        }
        let values = cols
            .iter()
            .map(|&c| match cell(c).parse::<f32>() {
                Ok(v) if v.is_finite() => Ok(v),
                _ => Err(row(&format!("`{}` is not a finite number", cell(c)))),
            })
            .collect::<Result<_, _>>()?;
        rows.push((step, values));
    }
    Ok(rows)
}

/// The first evaluated env-step count with success rate ≥ `threshold`.
pub fn steps_to(curve: &[EvalPoint], threshold: f32) -> Option<u64> {
    curve.iter().find(|p| p.success_rate >= threshold).map(|p| p.env_steps)
}

/// Trapezoidal area under the success curve, normalised by `budget` env steps, in [0, 1]: the
/// last point's SR is held to the end of the budget, and a curve that runs past it (a run's last
/// rollout overshoots its budget) is cut at the budget, its SR there interpolated.
pub fn auc(curve: &[EvalPoint], budget: u64) -> f64 {
    let (Some(last), true) = (curve.last(), budget > 0) else {
        return 0.0;
    };
    let end = budget as f64;
    let point = |p: &EvalPoint| (p.env_steps as f64, f64::from(p.success_rate));
    let area: f64 = curve
        .windows(2)
        .filter(|w| (w[0].env_steps as f64) < end)
        .map(|w| {
            let ((x0, y0), (x1, y1)) = (point(&w[0]), point(&w[1]));
            let (x1, y1) = if x1 > end { (end, y0 + (y1 - y0) * (end - x0) / (x1 - x0)) } else { (x1, y1) };
            (x1 - x0) * (y0 + y1) / 2.0
        })
        .sum();
    let (x, y) = point(last);
    ((area + (end - x).max(0.0) * y) / end).clamp(0.0, 1.0)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn point(env_steps: u64, success_rate: f32) -> EvalPoint {
        EvalPoint { env_steps, success_rate, mean_return: 0.0 }
    }

    #[test]
    fn train_columns_leave_out_the_iterations_that_do_not_log_them() {
        let dir = std::env::temp_dir().join(format!("evagen-train-columns-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let log = "env_steps,iteration,loss/entropy,eva/g\n100,1,1.5,\n200,2,1.25,0.5\n300,3,1,\n";
        std::fs::write(dir.join("train.csv"), log).unwrap();
        let entropy = read_train_columns(&dir, &["loss/entropy"]).unwrap();
        assert_eq!(entropy, vec![(100, vec![1.5]), (200, vec![1.25]), (300, vec![1.0])]);
        assert_eq!(read_train_columns(&dir, &["eva/g"]).unwrap(), vec![(200, vec![0.5])]);
        let err = read_train_columns(&dir, &["loss/valeu"]).unwrap_err().to_string();
        assert!(err.contains("train.csv") && err.contains("no column `loss/valeu`"), "{err}");
        std::fs::write(dir.join("train.csv"), "env_steps,loss/entropy\n100,x\n").unwrap();
        let err = read_train_columns(&dir, &["loss/entropy"]).unwrap_err().to_string();
        assert!(err.contains("`x` is not a finite number"), "{err}");
        std::fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn auc_and_steps_to_a_threshold_of_hand_made_curves() {
        // SR jumps from 0 to 1 between 50 and 100 of a 200 budget: area 25 + 100 → 0.625.
        let curve = [point(0, 0.0), point(50, 0.0), point(100, 1.0), point(200, 1.0)];
        assert!((auc(&curve, 200) - 0.625).abs() < 1e-12);
        // The last point is held to the end of the budget.
        assert!((auc(&curve[..3], 200) - 0.625).abs() < 1e-12);
        assert_eq!(auc(&[], 100), 0.0);
        // A curve past the budget is cut there: SR 0.5 → 1 over 0..400, budget 200 (SR 0.75
        // there): area (0.5 + 0.75)/2 · 200 = 125 → 0.625.
        let over = [point(0, 0.5), point(400, 1.0)];
        assert!((auc(&over, 200) - 0.625).abs() < 1e-12, "{}", auc(&over, 200));
        assert_eq!((steps_to(&curve, 0.5), steps_to(&curve[..2], 0.5)), (Some(100), None));
    }

    #[test]
    fn the_eval_curve_is_read_by_column_name_and_a_bad_row_is_an_error() {
        let dir = std::env::temp_dir().join(format!("evagen-eval-curve-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let text = "# written by: evagen train (evagen build abc)\neval/return,env_steps,eval/success_rate\n7.5,100,0.25\n";
        std::fs::write(dir.join("eval.csv"), text).unwrap();
        let curve = read_eval_curve(&dir).unwrap();
        assert_eq!(curve, vec![EvalPoint { env_steps: 100, success_rate: 0.25, mean_return: 7.5 }]);
        std::fs::write(dir.join("eval.csv"), "env_steps,eval/success_rate,eval/return\n100,0.2\n").unwrap();
        let err = read_eval_curve(&dir).unwrap_err().to_string();
        assert!(err.contains("eval.csv") && err.contains("100,0.2"), "{err}");
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
