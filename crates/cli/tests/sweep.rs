//! `evagen sweep`: expansion and index addressing, skipping completed runs, resuming started
//! ones exactly, the local pool, the SLURM script and the shipped table sweeps.

use std::path::{Path, PathBuf};

mod common;
use common::{TINY_SWEEP, evagen, ok, scratch};

/// A scratch directory with a 4-run sweep (pass/CRB, MAPPO and IPPO, seeds 0 and 1, 100 env
/// steps each, checkpoints at 50 and 100).
fn tiny() -> PathBuf {
    let dir = scratch("sweep");
    std::fs::write(dir.join("tiny.toml"), TINY_SWEEP.replace(r#", "pass/PFS""#, "")).unwrap();
    dir
}

fn progress(dir: &Path) -> Vec<String> {
    let text = ok(&evagen(&["sweep", "plan", "tiny.toml", "--json"], dir));
    text.lines()
        .map(|l| {
            serde_json::from_str::<serde_json::Value>(l).unwrap()["progress"].as_str().unwrap().to_string()
        })
        .collect()
}

#[test]
fn runs_by_index_skip_completed_resume_started_and_pool_the_rest() {
    let dir = tiny();
    let text = ok(&evagen(&["sweep", "plan", "tiny.toml", "--json"], &dir));
    let rows: Vec<serde_json::Value> = text.lines().map(|l| serde_json::from_str(l).unwrap()).collect();
    let keys: Vec<(String, u64)> =
        rows.iter().map(|r| (r["algo"].as_str().unwrap().to_string(), r["seed"].as_u64().unwrap())).collect();
    assert_eq!(keys, [("mappo".into(), 0), ("mappo".into(), 1), ("ippo".into(), 0), ("ippo".into(), 1)]);
    assert_eq!(progress(&dir), ["new"; 4]);

    ok(&evagen(&["sweep", "run", "tiny.toml", "--index", "1", "--quiet"], &dir));
    let run1 = dir.join("runs/pass/CRB/mappo/seed1");
    let (train, summary) = (
        std::fs::read_to_string(run1.join("train.csv")).unwrap(),
        std::fs::read_to_string(run1.join("summary.json")).unwrap(),
    );
    assert_eq!(progress(&dir), ["new", "completed", "new", "new"]);
    let again = ok(&evagen(&["sweep", "run", "tiny.toml", "--index", "1"], &dir));
    assert!(again.contains("completed already"), "{again}");
    assert_eq!(
        std::fs::read_to_string(run1.join("summary.json")).unwrap(),
        summary,
        "a completed run is left alone"
    );

    // A kill after the 50-step checkpoint: the pool resumes it and runs the other three.
    std::fs::remove_file(run1.join("summary.json")).unwrap();
    std::fs::remove_file(run1.join("checkpoints/step000000000100.ckpt")).unwrap();
    assert_eq!(progress(&dir)[1], "started");
    let pool = evagen(&["sweep", "run", "tiny.toml", "--workers", "2"], &dir);
    ok(&pool);
    assert!(String::from_utf8_lossy(&pool.stderr).contains("4 of 4 runs to do"));
    assert_eq!(progress(&dir), ["completed"; 4]);
    assert_eq!(
        std::fs::read_to_string(run1.join("train.csv")).unwrap(),
        train,
        "the resumed run continued exactly"
    );

    let bad = evagen(&["sweep", "run", "tiny.toml", "--index", "4"], &dir);
    let err = String::from_utf8_lossy(&bad.stderr);
    assert!(!bad.status.success() && err.contains("--index") && err.contains("4 runs"), "{err}");
    let script =
        ok(&evagen(&["sweep", "slurm", "tiny.toml", "--partition", "cpu", "--time", "01:00:00"], &dir));
    assert!(
        script.contains("#SBATCH --array=0-3") && script.contains("--index \"$SLURM_ARRAY_TASK_ID\""),
        "{script}"
    );
    std::fs::remove_dir_all(dir).unwrap();
}

/// The paper's four tables as sweeps: every run resolves (configs, envs and algorithms exist)
/// and the counts are the tables' rows × methods × 3 seeds.
#[test]
fn the_shipped_table_sweeps_expand_to_the_papers_tables() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("../..");
    for (file, runs) in [
        ("table1_gridworld", 216),
        ("table2_smac", 216),
        ("table3_uavmec", 180),
        ("table4_ablation", 108),
        ("holddoor_20m", 24),
    ] {
        let text = ok(&evagen(&["sweep", "plan", &format!("configs/tables/{file}.toml"), "--json"], &root));
        assert_eq!(text.lines().count(), runs, "{file}");
    }
}
