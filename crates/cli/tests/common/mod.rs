//! What the CLI tests share: running the binary, scratch folders, a tiny sweep, and run
//! directories made by hand (a resolved `config.toml` from `evagen config`, an `eval.csv`, a
//! summary).
#![allow(dead_code)] // each test binary uses its own part

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

/// A fresh, empty folder `evagen-NAME-PID` under the system's temporary folder.
pub fn scratch(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("evagen-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

/// A tiny sweep of 8 runs: pass/CRB and pass/PFS × MAPPO and IPPO × seeds 0 and 1 (tests cut it
/// down with `replace`), 100 env steps each, evaluations (3 episodes) and checkpoints every 50.
pub const TINY_SWEEP: &str = r#"
name = "tiny"
steps = 100
seeds = [0, 1]
envs = ["pass/CRB", "pass/PFS"]
out = "runs"
set = ["n_envs=2", "rollout_len=25", "eval_interval=50", "eval_episodes=3", "checkpoint_interval=50", "ppo.epochs=1"]
[[algos]]
algo = "mappo"
[[algos]]
algo = "ippo"
"#;

/// `evagen ARGS` in `dir`.
pub fn evagen(args: &[&str], dir: &Path) -> Output {
    Command::new(env!("CARGO_BIN_EXE_evagen")).args(args).current_dir(dir).output().expect("evagen runs")
}

/// Its stdout, asserting that it succeeded.
pub fn ok(out: &Output) -> String {
    assert!(
        out.status.success(),
        "{}\n{}",
        String::from_utf8_lossy(&out.stdout),
        String::from_utf8_lossy(&out.stderr)
    );
    String::from_utf8_lossy(&out.stdout).to_string()
}

/// Its stderr, asserting that it failed.
pub fn fails(out: &Output) -> String {
    assert!(!out.status.success(), "succeeded: {}", String::from_utf8_lossy(&out.stdout));
    String::from_utf8_lossy(&out.stderr).to_string()
}

/// A run directory `dir` made by hand: the config `sets` resolve to, an `eval.csv` of (env
/// steps, SR, return) rows and, with a `status`, a summary at the last row's env steps.
pub fn fixture_run(dir: &Path, sets: &[&str], status: Option<&str>, rows: &[(u64, f64, f64)]) {
    std::fs::create_dir_all(dir).unwrap();
    let mut args = vec!["config"];
    for s in sets {
        args.extend(["--set", s]);
    }
    let config = ok(&evagen(&args, dir));
    std::fs::write(dir.join("config.toml"), config).unwrap();
    let mut csv = String::from("env_steps,eval/episodes,eval/success_rate,eval/return,eval/length\n");
    for (steps, sr, ret) in rows {
        csv.push_str(&format!("{steps},2,{sr},{ret},100\n"));
    }
    std::fs::write(dir.join("eval.csv"), csv).unwrap();
    if let Some(status) = status {
        let steps = rows.last().unwrap().0;
        let summary = format!("{{\"status\": \"{status}\", \"env_steps\": {steps}}}");
        std::fs::write(dir.join("summary.json"), summary).unwrap();
    }
}
