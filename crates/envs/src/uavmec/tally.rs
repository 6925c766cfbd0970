//! Task bookkeeping: the episode's per-class counts and the ledger every server's callback
//! writes a finished or failed task into.

use super::UavMecConfig;
use super::tasks::{Class, ClassParams, Task};

/// Task bookkeeping of one episode, per class (index 0 LS, 1 LT).
#[derive(Debug, Clone, Default)]
pub struct Tally {
    /// Tasks generated (less those still pending at the end with a later deadline).
    pub generated: [u64; 2],
    /// Tasks done by their deadline.
    pub done: [u64; 2],
    /// Tasks that missed their deadline (or found a queue full).
    pub failed: [u64; 2],
    /// Sum of the done tasks' latencies, s.
    pub latency: f64,
    /// Input bits of the done tasks.
    pub done_bits: f64,
    /// Collision pairs.
    pub collisions: u64,
}

/// Index of a class in the per-class counts (0 LS, 1 LT).
pub fn class_index(class: Class) -> usize {
    match class {
        Class::Ls => 0,
        Class::Lt => 1,
    }
}

/// Per-slot accounting that the servers' callbacks write into.
pub struct Ledger<'a> {
    /// The episode's options (task values and costs).
    pub config: &'a UavMecConfig,
    /// The episode's counts.
    pub tally: &'a mut Tally,
    /// Each user's LS tasks failed this slot.
    pub ls_failures: &'a mut [u32],
    /// The slot's task value so far.
    pub value: &'a mut f64,
}

impl Ledger<'_> {
    /// Counts `task` done at time `at`.
    pub fn done(&mut self, task: &Task, at: f64) {
        let c = class_index(task.class);
        self.tally.done[c] += 1;
        self.tally.latency += at - task.arrival;
        self.tally.done_bits += task.bits;
        *self.value += f64::from(self.params(task.class).value);
    }

    /// Counts `task` failed (late, or refused by a full queue).
    pub fn failed(&mut self, task: &Task) {
        self.tally.failed[class_index(task.class)] += 1;
        if task.class == Class::Ls {
            self.ls_failures[usize::from(task.user)] += 1;
        }
        *self.value -= f64::from(self.params(task.class).violation_cost);
    }

    fn params(&self, class: Class) -> &ClassParams {
        match class {
            Class::Ls => &self.config.ls,
            Class::Lt => &self.config.lt,
        }
    }
}
