//! Ctrl-C on `evagen train`: the run checkpoints, says `interrupted` in its summary, exits with
//! status 130 (as shells expect of an interrupted command), and `--resume` finishes it.

use std::path::Path;
use std::process::Command;
use std::time::{Duration, Instant};

#[test]
fn sigint_checkpoints_exits_130_and_the_run_resumes() {
    let out = std::env::temp_dir().join(format!("evagen-cli-sigint-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&out);
    let bin = env!("CARGO_BIN_EXE_evagen");
    let mut child = Command::new(bin)
        .args(["train", "--env", "pass/CRB", "--algo", "mappo", "--steps", "100000000", "--quiet"])
        .args(["--set", "n_envs=4", "--set", "rollout_len=25", "--set", "ppo.epochs=1", "--out"])
        .arg(&out)
        .spawn()
        .expect("evagen starts");
    let dir = out.join("pass/CRB/mappo/seed0");
    let rows = |p: &Path| std::fs::read_to_string(p).map_or(0, |t| t.lines().count());
    let start = Instant::now();
    while rows(&dir.join("train.csv")) < 3 {
        assert!(start.elapsed() < Duration::from_secs(120), "no training progress");
        std::thread::sleep(Duration::from_millis(50));
    }
    // The shell's `kill` builtin: no signal crate needed, and no `kill` binary either.
    let kill =
        Command::new("sh").args(["-c", &format!("kill -INT {}", child.id())]).status().expect("sh runs");
    assert!(kill.success());
    let status = child.wait().expect("evagen exits");
    assert_eq!(status.code(), Some(130), "{status}");
    let summary = std::fs::read_to_string(dir.join("summary.json")).expect("a summary");
    assert!(summary.contains("\"status\": \"interrupted\""), "{summary}");
    let first_wall_s = number(&summary, "total_wall_s");
    assert_eq!(first_wall_s, number(&summary, "wall_s"), "one process so far: {summary}");
    let done = rows(&dir.join("train.csv")) as u64 - 1;
    let steps = (done + 2) * 100;
    let resumed = Command::new(bin)
        .args(["train", "--quiet", "--resume"])
        .arg(&dir)
        .args(["--steps", &steps.to_string()])
        .status()
        .expect("evagen resumes");
    assert_eq!(resumed.code(), Some(0));
    let summary = std::fs::read_to_string(dir.join("summary.json")).expect("a summary");
    assert!(summary.contains("\"status\": \"completed\""), "{summary}");
    assert!(summary.contains("--resume"), "the summary names the resume that finished the run: {summary}");
    let total = number(&summary, "total_wall_s");
    assert_eq!(total, first_wall_s + number(&summary, "wall_s"), "both processes' seconds: {summary}");
    std::fs::remove_dir_all(&out).unwrap();
}

/// The number `key` of a JSON object.
fn number(json: &str, key: &str) -> f64 {
    let value: serde_json::Value = serde_json::from_str(json).expect("a JSON summary");
    value[key].as_f64().unwrap_or_else(|| panic!("no number {key} in {json}"))
}

/// Waits until every one of `files` has at least `rows` lines.
fn wait_for_rows(files: &[std::path::PathBuf], rows: usize) {
    let start = Instant::now();
    let count = |p: &Path| std::fs::read_to_string(p).map_or(0, |t| t.lines().count());
    while files.iter().any(|f| count(f) < rows) {
        assert!(start.elapsed() < Duration::from_secs(120), "no training progress");
        std::thread::sleep(Duration::from_millis(50));
    }
}

fn signal(pid: u32, name: &str) {
    let kill = Command::new("sh").args(["-c", &format!("kill -{name} {pid}")]).status().expect("sh runs");
    assert!(kill.success());
}

/// SIGTERM (SLURM's, Kubernetes', `timeout`'s) is Ctrl-C: a checkpoint, then exit 143.
#[test]
fn sigterm_checkpoints_and_exits_143() {
    let out = std::env::temp_dir().join(format!("evagen-cli-sigterm-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&out);
    let mut child = Command::new(env!("CARGO_BIN_EXE_evagen"))
        .args(["train", "--env", "pass/CRB", "--steps", "100000000", "--quiet", "--set", "n_envs=4"])
        .args(["--set", "rollout_len=25", "--set", "ppo.epochs=1", "--out"])
        .arg(&out)
        .spawn()
        .expect("evagen starts");
    let dir = out.join("pass/CRB/mappo/seed0");
    wait_for_rows(&[dir.join("train.csv")], 3);
    signal(child.id(), "TERM");
    signal(child.id(), "TERM"); // a repeated SIGTERM does not cut the checkpoint short
    assert_eq!(child.wait().unwrap().code(), Some(143));
    let summary = std::fs::read_to_string(dir.join("summary.json")).expect("a summary");
    assert!(summary.contains("\"status\": \"interrupted\""), "{summary}");
    let first_wall_s = number(&summary, "total_wall_s");
    assert_eq!(first_wall_s, number(&summary, "wall_s"), "one process so far: {summary}");
    let done: u64 =
        serde_json::from_str::<serde_json::Value>(&summary).unwrap()["env_steps"].as_u64().unwrap();
    assert!(dir.join(format!("checkpoints/step{done:012}.ckpt")).is_file(), "a checkpoint where it stopped");
    std::fs::remove_dir_all(&out).unwrap();
}

/// SIGINT to `sweep run --workers` alone: the pool passes it to its children, waits for their
/// checkpoints, and only then exits 130; a restart right after resumes them (no lock held), and
/// SIGTERM ends it the same way with 143.
#[test]
fn a_sweep_pool_forwards_signals_and_waits_for_its_runs() {
    let dir = std::env::temp_dir().join(format!("evagen-cli-pool-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    let sweep = "name = \"long\"\nsteps = 100000000\nseeds = [0, 1]\nenvs = [\"pass/CRB\"]\nout = \"runs\"\n\
                 set = [\"n_envs=4\", \"rollout_len=25\", \"ppo.epochs=1\"]\n[[algos]]\nalgo = \"mappo\"\n";
    std::fs::write(dir.join("long.toml"), sweep).unwrap();
    let runs: Vec<_> = (0..2).map(|s| dir.join(format!("runs/pass/CRB/mappo/seed{s}"))).collect();
    let pool = || {
        Command::new(env!("CARGO_BIN_EXE_evagen"))
            .args(["sweep", "run", "long.toml", "--workers", "2"])
            .current_dir(&dir)
            .stderr(std::process::Stdio::null())
            .spawn()
            .expect("evagen starts")
    };
    let rows = |p: &Path| std::fs::read_to_string(p).map_or(0, |t| t.lines().count());
    let mut parent = pool();
    wait_for_rows(&runs.iter().map(|r| r.join("train.csv")).collect::<Vec<_>>(), 3);
    signal(parent.id(), "INT");
    assert_eq!(parent.wait().unwrap().code(), Some(130));
    for run in &runs {
        let summary = std::fs::read_to_string(run.join("summary.json")).expect("the child finished first");
        assert!(summary.contains("\"status\": \"interrupted\""), "{summary}");
    }
    let before = rows(&runs[0].join("train.csv"));
    let mut again = pool();
    wait_for_rows(&runs.iter().map(|r| r.join("train.csv")).collect::<Vec<_>>(), before + 3);
    signal(again.id(), "TERM");
    assert_eq!(again.wait().unwrap().code(), Some(143));
    let meta = std::fs::read_to_string(runs[0].join("meta.json")).unwrap();
    assert!(meta.contains("\"from_env_steps\""), "resumed, not restarted: {meta}");
    std::fs::remove_dir_all(&dir).unwrap();
}
