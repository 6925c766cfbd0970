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
    std::fs::remove_dir_all(&out).unwrap();
}
