//! Where a run came from: the build and checkout that made it, the machine, the command line as
//! a shell can take it back, and the time.

use std::time::{SystemTime, UNIX_EPOCH};

use serde_json::{Value, json};

/// `arg` as a POSIX shell word: unchanged if it holds only safe characters, else in single
/// quotes (each `'` written as `'\''`), so that a command (`meta.json`'s, a batch script's) can be pasted back.
pub fn shell_quoted(arg: &str) -> String {
    let safe = |c: char| c.is_ascii_alphanumeric() || "-_./=:,+@%".contains(c);
    if !arg.is_empty() && arg.chars().all(safe) {
        arg.to_string()
    } else {
        format!("'{}'", arg.replace('\'', "'\\''"))
    }
}

/// The commit the binary was built from, if the build could read it.
pub(super) fn build_commit() -> Option<&'static str> {
    Some(env!("EVAGEN_BUILD_COMMIT")).filter(|c| !c.is_empty())
}

/// Seconds since the Unix epoch.
pub(super) fn unix_now() -> f64 {
    SystemTime::now().duration_since(UNIX_EPOCH).map_or(0.0, |d| d.as_secs_f64())
}

fn git(args: &[&str]) -> Option<String> {
    let out = std::process::Command::new("git").args(args).output().ok()?;
    out.status.success().then(|| String::from_utf8_lossy(&out.stdout).trim().to_string())
}

fn machine() -> Value {
    let read = |p: &str| std::fs::read_to_string(p).ok();
    let cpu = read("/proc/cpuinfo").and_then(|s| {
        s.lines()
            .find(|l| l.starts_with("model name"))
            .and_then(|l| l.split_once(':'))
            .map(|(_, v)| v.trim().to_string())
    });
    json!({
        "hostname": read("/proc/sys/kernel/hostname").map(|s| s.trim().to_string()),
        "os": std::env::consts::OS,
        "arch": std::env::consts::ARCH,
        "cpus": std::thread::available_parallelism().map_or(0, |n| n.get()),
        "cpu": cpu,
    })
}

/// A new run's `meta.json`: the checkout (commit and whether it differs from it), the binary's
/// build, the crate version, the command, the machine and the start time.
pub(super) fn new_meta(command: &str) -> Value {
    json!({
        "git_commit": git(&["rev-parse", "HEAD"]),
        "git_dirty": git(&["status", "--porcelain"]).map(|s| !s.is_empty()),
        "build_commit": build_commit(),
        "crate_version": env!("CARGO_PKG_VERSION"),
        "command": command,
        "machine": machine(),
        "start_unix": unix_now(),
        "end_unix": null,
        "resumes": [],
    })
}

/// The first line of a run's `eval.csv`, `eval_episodes.csv` and `perf.csv`: the command and
/// build that wrote it.
pub(super) fn written_by(command: &str) -> String {
    format!("# written by: {command} (evagen build {})", build_commit().unwrap_or("unknown"))
}
