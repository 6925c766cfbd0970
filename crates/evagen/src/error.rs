//! The library's error type.

use std::path::PathBuf;

/// Every error the library returns.
#[derive(Debug, thiserror::Error)]
pub enum Error {
    /// A config key that does not exist.
    #[error("unknown config key `{key}`{}", hint(suggestion))]
    UnknownKey {
        /// The dotted key, e.g. `ppo.lrr`.
        key: String,
        /// The nearest valid key.
        suggestion: Option<String>,
    },
    /// A config value out of range or of the wrong type.
    #[error("invalid config value `{key}` = {value}: {reason}")]
    InvalidValue {
        /// The dotted key.
        key: String,
        /// The value given.
        value: String,
        /// What is wrong with it.
        reason: String,
    },
    /// An algorithm name with no recipe.
    #[error("unknown algorithm `{name}`{}; valid: {}", hint(suggestion), valid.join(", "))]
    UnknownAlgo {
        /// The name given.
        name: String,
        /// The nearest valid name.
        suggestion: Option<String>,
        /// Every valid name.
        valid: Vec<String>,
    },
    /// The environment could not be built.
    #[error(transparent)]
    Env(#[from] crate::envs::EnvError),
    /// A file (a config, a log, a summary) that cannot be parsed.
    #[error("cannot parse {origin}: {message}")]
    Parse {
        /// Where the text came from.
        origin: String,
        /// The parser's message.
        message: String,
    },
    /// An error in a config file.
    #[error("config file {}: {error}", path.display())]
    InFile {
        /// The file.
        path: PathBuf,
        /// What is wrong in it (not an error `source`, so that a chain printer does not repeat it).
        error: Box<Error>,
    },
    /// A file-system operation failed.
    // The cause is part of the message and not an error `source`, so that a chain printer
    // (`{:#}`) does not repeat it.
    #[error("{action} {path}: {cause}")]
    Io {
        /// What was being done.
        action: &'static str,
        /// The file.
        path: PathBuf,
        /// The cause.
        cause: std::io::Error,
    },
    /// A checkpoint that cannot be used.
    #[error("checkpoint {path}: {reason}")]
    Checkpoint {
        /// The checkpoint file.
        path: PathBuf,
        /// Why it cannot be used.
        reason: String,
    },
    /// A NaN or infinite loss.
    #[error("non-finite {loss} loss ({value}) at env step {step}; last good checkpoint: {}",
        last_checkpoint.as_ref().map_or("none".to_string(), |p| p.display().to_string()))]
    NonFiniteLoss {
        /// Which loss term.
        loss: &'static str,
        /// Its value.
        value: f32,
        /// Env steps done when it happened.
        step: u64,
        /// The last checkpoint written before it.
        last_checkpoint: Option<PathBuf>,
    },
    /// A tensor or slice argument of the wrong shape or out of range.
    #[error("invalid {what}: {reason}")]
    InvalidInput {
        /// Which argument.
        what: &'static str,
        /// What is wrong with it.
        reason: String,
    },
    /// A new run would overwrite an existing one.
    #[error("run directory {0} already exists; continue it with --resume or choose another --out")]
    RunExists(PathBuf),
    /// A run directory without what is needed.
    #[error("{0} is not a run directory (no config.toml or no checkpoint)")]
    NotARun(PathBuf),
    /// A run directory that holds a run of other settings than the one asked for.
    #[error(
        "{} holds a run of other settings than this sweep's (the run's value → the sweep's: {}). To keep both, give the sweep another `out`; to replace it, `sweep run --force` moves it aside (to {}.replaced1) and starts afresh. (A budget alone never differs: a shorter run is resumed to the sweep's `steps`, a longer one counts cut there.)",
        dir.display(), keys.join("; "), dir.display()
    )]
    RunDiffers {
        /// The run directory.
        dir: PathBuf,
        /// The differing keys, `key: the run's value → the sweep's`.
        keys: Vec<String>,
    },
    /// A run or command whose buffers would not fit this machine's memory.
    #[error(
        "{what} needs about {:.1} GiB of memory, and this machine has {:.1} GiB available ({:.1} GiB in all): make it smaller",
        *needs as f64 / GIB, *available as f64 / GIB, *total as f64 / GIB
    )]
    TooLarge {
        /// What would be allocated, with the sizes that make it large.
        what: String,
        /// Bytes it needs.
        needs: u64,
        /// Bytes available now.
        available: u64,
        /// Bytes of memory in all.
        total: u64,
    },
    /// Another process is training in the run directory.
    #[error(
        "{0} is in use by another evagen process (its lock file `.lock` is held); wait for it or stop it"
    )]
    RunLocked(PathBuf),
}

const GIB: f64 = (1u64 << 30) as f64;

fn hint(suggestion: &Option<String>) -> String {
    suggestion.as_ref().map(|s| format!(" (did you mean `{s}`?)")).unwrap_or_default()
}

impl Error {
    /// An I/O error while `action`-ing `path`.
    pub fn io(action: &'static str, path: impl Into<PathBuf>) -> impl FnOnce(std::io::Error) -> Error {
        let path = path.into();
        move |cause| Error::Io { action, path, cause }
    }
}

/// The nearest of `valid` to `name` if it is close (edit distance ≤ half its length).
pub fn nearest(name: &str, valid: &[String]) -> Option<String> {
    valid
        .iter()
        .map(|v| (strsim::levenshtein(name, v), v))
        .min_by_key(|(d, _)| *d)
        .filter(|(d, _)| *d <= name.len().max(3) / 2)
        .map(|(_, v)| v.clone())
}
