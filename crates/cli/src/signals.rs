//! SIGINT (Ctrl-C) and SIGTERM (what SLURM, Kubernetes and `timeout` send) end a run the same
//! way: the first one asks it to finish its iteration, write a checkpoint and stop, and the
//! process then exits with 128 + the signal (130, 143), as shells expect of an interrupted
//! command. A second Ctrl-C quits at once; a repeated SIGTERM changes nothing (a cluster may
//! deliver it to every process of a job and again through a parent), so only SIGKILL ends a run
//! without its checkpoint.

use std::sync::Arc;
use std::sync::atomic::{AtomicBool, AtomicI32, Ordering};

use anyhow::{Context, Result};
use signal_hook::consts::{SIGINT, SIGTERM};
use signal_hook::iterator::Signals;

/// The signal that asked this process to stop, if one has.
#[derive(Clone, Default)]
pub(crate) struct Interrupt {
    /// Set by the first signal: checkpoint and stop after the current iteration.
    pub(crate) stop: Arc<AtomicBool>,
    first: Arc<AtomicI32>,
}

impl Interrupt {
    /// The exit status of a process stopped by it: 128 + the first signal (Ctrl-C's 130 when
    /// the run stopped for another reason).
    pub(crate) fn exit_code(&self) -> u8 {
        match self.first.load(Ordering::SeqCst) {
            0 => 130,
            signal => (128 + signal) as u8,
        }
    }

    /// Whether a signal has arrived.
    pub(crate) fn requested(&self) -> bool {
        self.stop.load(Ordering::SeqCst)
    }
}

/// The name of a signal this module handles.
pub(crate) fn name(signal: i32) -> &'static str {
    if signal == SIGTERM { "SIGTERM" } else { "SIGINT" }
}

/// Handles SIGINT and SIGTERM from now on: every one sets the stop flag (recording the first)
/// and then calls `then(signal, is_first)` on the handling thread.
pub(crate) fn install(mut then: impl FnMut(i32, bool) + Send + 'static) -> Result<Interrupt> {
    let interrupt = Interrupt::default();
    let mut signals = Signals::new([SIGINT, SIGTERM]).context("installing the SIGINT/SIGTERM handlers")?;
    let seen = interrupt.clone();
    std::thread::spawn(move || {
        for signal in signals.forever() {
            let first = !seen.stop.swap(true, Ordering::SeqCst);
            if first {
                seen.first.store(signal, Ordering::SeqCst);
            }
            then(signal, first);
        }
    });
    Ok(interrupt)
}

/// The handlers of one training process: the first signal says that a checkpoint follows, a
/// second Ctrl-C exits at once.
pub(crate) fn for_a_run() -> Result<Interrupt> {
    install(|signal, first| match (first, signal) {
        (true, _) => eprintln!(
            "\n{}: writing a checkpoint after this iteration, then stopping (Ctrl-C again to quit without it)",
            name(signal)
        ),
        (false, SIGINT) => std::process::exit(130),
        (false, _) => eprintln!("{}: already stopping after this iteration", name(signal)),
    })
}
