//! A run directory on disk: where it is, its checkpoints, its lock, its config and how far it
//! got, and the atomic writes every file of it goes through.

use std::path::{Path, PathBuf};

use serde::Serialize;
use serde_json::Value;

use crate::config::Config;
use crate::error::Error;

/// `out/<task>/<preset>/<label>/seed<k>`, the label being the algorithm with any added bonus
/// ([`Config::label`], e.g. `mappo+mace`).
pub fn run_dir(out: &Path, config: &Config) -> PathBuf {
    let mut dir = out.to_path_buf();
    for part in config.env.split('/') {
        dir.push(part);
    }
    dir.join(config.label()).join(format!("seed{}", config.seed))
}

pub(super) fn write_file(path: &Path, text: &str) -> Result<(), Error> {
    let tmp = crate::checkpoint::temp_path(path);
    std::fs::write(&tmp, text).map_err(Error::io("writing", &tmp))?;
    std::fs::rename(&tmp, path).map_err(Error::io("renaming into place", path))
}

pub(super) fn write_json(path: &Path, value: &impl Serialize) -> Result<(), Error> {
    write_file(path, &(serde_json::to_string_pretty(value).expect("JSON") + "\n"))
}

pub(super) fn read_json(path: &Path) -> Result<Value, Error> {
    let text = std::fs::read_to_string(path).map_err(Error::io("reading", path))?;
    serde_json::from_str(&text)
        .map_err(|e| Error::Parse { origin: path.display().to_string(), message: e.to_string() })
}

pub(super) fn checkpoint_path(dir: &Path, env_steps: u64) -> PathBuf {
    dir.join("checkpoints").join(format!("step{env_steps:012}.ckpt"))
}

/// Deletes all but the newest `keep` checkpoints of a run directory (`keep = 0`: none).
pub(super) fn prune_checkpoints(dir: &Path, keep: usize) -> Result<(), Error> {
    if keep == 0 {
        return Ok(());
    }
    let mut names = checkpoints(dir)?;
    names.truncate(names.len().saturating_sub(keep));
    for old in names {
        std::fs::remove_file(&old).map_err(Error::io("removing", &old))?;
    }
    Ok(())
}

/// The checkpoints of a run directory, oldest first.
pub(super) fn checkpoints(dir: &Path) -> Result<Vec<PathBuf>, Error> {
    let ckpts = dir.join("checkpoints");
    let mut names: Vec<PathBuf> = std::fs::read_dir(&ckpts)
        .map_err(|_| Error::NotARun(dir.to_path_buf()))?
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| p.extension().is_some_and(|x| x == "ckpt"))
        .collect();
    names.sort();
    Ok(names)
}

/// The newest checkpoint of a run directory.
pub fn latest_checkpoint(dir: &Path) -> Result<PathBuf, Error> {
    checkpoints(dir)?.pop().ok_or_else(|| Error::NotARun(dir.to_path_buf()))
}

/// The checkpoint of a run directory at `env_steps`, or its newest with `None`; a step with no
/// checkpoint is an error listing the steps that have one.
pub fn checkpoint_at(dir: &Path, env_steps: Option<u64>) -> Result<PathBuf, Error> {
    let Some(step) = env_steps else { return latest_checkpoint(dir) };
    let path = checkpoint_path(dir, step);
    if path.is_file() {
        return Ok(path);
    }
    let steps: Vec<String> = checkpoints(dir)?
        .iter()
        .filter_map(|p| p.file_stem()?.to_str()?.strip_prefix("step")?.parse::<u64>().ok())
        .map(|s| s.to_string())
        .collect();
    Err(Error::InvalidValue {
        key: "checkpoint".into(),
        value: step.to_string(),
        reason: format!("{} has no checkpoint at that step; it has: {}", dir.display(), steps.join(", ")),
    })
}

/// An exclusive lock on a run directory (its `.lock` file), released when dropped.
pub(super) struct RunLock(std::fs::File);

impl Drop for RunLock {
    fn drop(&mut self) {
        // Unlocking explicitly frees the lock even while a child process spawned meanwhile (by
        // any thread) still holds a copy of the descriptor between its fork and exec.
        let _ = self.0.unlock();
    }
}

/// Locks the run directory `dir` for this process.
pub(super) fn lock(dir: &Path) -> Result<RunLock, Error> {
    let path = dir.join(".lock");
    let file = std::fs::File::create(&path).map_err(Error::io("creating", &path))?;
    match file.try_lock() {
        Ok(()) => Ok(RunLock(file)),
        Err(std::fs::TryLockError::WouldBlock) => Err(Error::RunLocked(dir.to_path_buf())),
        Err(std::fs::TryLockError::Error(e)) => Err(Error::io("locking", &path)(e)),
    }
}

pub(super) fn read_run_config(dir: &Path) -> Result<Config, Error> {
    let path = dir.join("config.toml");
    let text = std::fs::read_to_string(&path).map_err(|_| Error::NotARun(dir.to_path_buf()))?;
    Config::from_toml(&text, &path.display().to_string())
}

/// The config of the run in `dir` (its `config.toml`), `None` when it has none; an unreadable
/// one is an error naming the file.
pub fn read_config(dir: &Path) -> Result<Option<Config>, Error> {
    let path = dir.join("config.toml");
    match std::fs::read_to_string(&path) {
        Ok(text) => Config::from_toml(&text, &path.display().to_string()).map(Some),
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => Ok(None),
        Err(e) => Err(Error::io("reading", &path)(e)),
    }
}

/// The env steps the run in `dir` has done as far as its files show: its summary's, or with
/// no summary (a process killed outright) its newest checkpoint's when that is past the
/// summary's; `None` when it has neither.
pub fn steps_done(dir: &Path) -> Result<Option<u64>, Error> {
    let path = dir.join("summary.json");
    let summary = match path.is_file() {
        true => read_json(&path)?["env_steps"].as_u64(),
        false => None,
    };
    let checkpoint = checkpoints(dir).ok().and_then(|c| c.last().and_then(|p| checkpoint_step(p)));
    Ok(summary.max(checkpoint))
}

/// The env steps of a checkpoint file (`step<env_steps>.ckpt`).
pub(super) fn checkpoint_step(path: &Path) -> Option<u64> {
    path.file_stem()?.to_str()?.strip_prefix("step")?.parse().ok()
}

/// Whether a process is training in `dir` now (it holds the directory's `.lock`).
pub fn is_locked(dir: &Path) -> bool {
    let Ok(file) = std::fs::File::open(dir.join(".lock")) else { return false };
    match file.try_lock() {
        Ok(()) => {
            let _ = file.unlock();
            false
        }
        Err(_) => true,
    }
}

/// Moves the run directory `dir` aside to the first free `<dir>.replaced<k>` (k = 1, 2, …)
/// and returns where; a directory in use is refused.
pub fn move_aside(dir: &Path) -> Result<PathBuf, Error> {
    let _lock = lock(dir)?;
    let name = dir.file_name().map(|n| n.to_string_lossy().to_string()).unwrap_or_default();
    let to = (1..)
        .map(|k| dir.with_file_name(format!("{name}.replaced{k}")))
        .find(|p| !p.exists())
        .expect("a free name");
    std::fs::rename(dir, &to).map_err(Error::io("moving aside", dir))?;
    Ok(to)
}
