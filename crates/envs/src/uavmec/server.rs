//! One server of tasks — a user's uplink, a UAV's CPU or a user's own CPU — simulated event by
//! event inside a slot: work-conserving, preemptive-resume priority (LS before LT, EDF within a
//! class; [`Task::outranks`]), tasks dropped at their deadline wherever they wait.
//!
//! uavmec.md §4.2 proposes 10 ms mini-steps; serving between events instead gives the exact
//! completion times of that engine's τ → 0 limit (a task finishing exactly at its deadline is on
//! time) at the cost of a few events per slot rather than 100 mini-steps.

use super::tasks::Task;

/// How a task left a server.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Outcome {
    /// Its work was done at this time (seconds since the episode start).
    Done(f64),
    /// Its deadline passed first.
    Expired,
}

/// A fixed-capacity queue of tasks and the server that works on them.
#[derive(Debug)]
pub struct Server {
    queue: Vec<Task>,
}

/// A clone keeps the capacity (a derived one would shrink it to the length).
impl Clone for Server {
    fn clone(&self) -> Self {
        let mut queue = Vec::with_capacity(self.queue.capacity());
        queue.extend_from_slice(&self.queue);
        Server { queue }
    }
}

impl Server {
    /// An empty server that holds at most `capacity` tasks.
    pub fn with_capacity(capacity: usize) -> Self {
        Server { queue: Vec::with_capacity(capacity) }
    }

    /// Queues `task`, or hands it back when the server is full (never reallocates).
    pub fn push(&mut self, task: Task) -> Result<(), Task> {
        if self.queue.len() == self.queue.capacity() {
            return Err(task);
        }
        self.queue.push(task);
        Ok(())
    }

    /// Removes every task.
    pub fn clear(&mut self) {
        self.queue.clear();
    }

    /// The queued tasks, in no particular order.
    pub fn tasks(&self) -> &[Task] {
        &self.queue
    }

    /// Restarts the work of every queued task at `full(task)` (an upload whose link changed).
    pub fn restart(&mut self, full: impl Fn(&Task) -> f64) {
        for task in &mut self.queue {
            task.work = full(task);
        }
    }

    /// Removes and returns every queued task for which `pick` holds.
    pub fn drain_where(&mut self, mut pick: impl FnMut(&Task) -> bool, mut take: impl FnMut(Task)) {
        let mut i = 0;
        while i < self.queue.len() {
            if pick(&self.queue[i]) {
                take(self.queue.swap_remove(i));
            } else {
                i += 1;
            }
        }
    }

    /// Serves the queue from `t0` to `t1` at `speed` work units per second (0: no service, only
    /// deadlines pass), reporting every task that leaves to `left`; returns the busy time.
    pub fn run(&mut self, t0: f64, t1: f64, speed: f64, mut left: impl FnMut(Task, Outcome)) -> f64 {
        let (mut t, mut busy) = (t0, 0.0);
        while speed > 0.0 && t < t1 {
            self.drain_where(|task| task.deadline <= t, |task| left(task, Outcome::Expired));
            let next_ready =
                self.queue.iter().map(|k| k.ready).filter(|&r| r > t).fold(f64::INFINITY, f64::min);
            let Some(head) = self.head(t) else {
                t = next_ready;
                continue;
            };
            let task = &mut self.queue[head];
            let finish = t + task.work / speed;
            let until = finish.min(next_ready).min(task.deadline).min(t1);
            busy += until - t;
            if until == finish {
                left(self.queue.swap_remove(head), Outcome::Done(finish));
            } else {
                task.work -= (until - t) * speed;
            }
            t = until;
        }
        self.drain_where(|task| task.deadline <= t1, |task| left(task, Outcome::Expired));
        busy
    }

    /// Index of the highest-ranked task available at `t`.
    fn head(&self, t: f64) -> Option<usize> {
        let mut best: Option<usize> = None;
        for (i, task) in self.queue.iter().enumerate() {
            if task.ready <= t && best.is_none_or(|b| task.outranks(&self.queue[b])) {
                best = Some(i);
            }
        }
        best
    }
}

#[cfg(test)]
mod tests {
    use super::super::tasks::Class;
    use super::*;

    fn task(class: Class, arrival: f64, work: f64, deadline: f64) -> Task {
        Task { class, user: 0, bits: work, cycles: work, arrival, deadline, ready: arrival, work }
    }

    fn run(server: &mut Server, t0: f64, t1: f64, speed: f64) -> (Vec<(Class, Outcome)>, f64) {
        let mut out = Vec::new();
        let busy = server.run(t0, t1, speed, |k, o| out.push((k.class, o)));
        (out, busy)
    }

    // Times and work are binary fractions, so every sum below is exact.

    #[test]
    fn a_lone_task_finishes_after_its_work_and_exactly_at_its_deadline_is_on_time() {
        let mut s = Server::with_capacity(4);
        s.push(task(Class::Ls, 0.25, 16.0, 0.375)).unwrap();
        let (out, busy) = run(&mut s, 0.0, 1.0, 128.0);
        assert_eq!(out, vec![(Class::Ls, Outcome::Done(0.375))]);
        assert_eq!(busy, 0.125);
        // A little more work and it misses.
        s.push(task(Class::Ls, 0.25, 16.0 + 1e-9, 0.375)).unwrap();
        assert_eq!(run(&mut s, 0.0, 1.0, 128.0).0, vec![(Class::Ls, Outcome::Expired)]);
    }

    #[test]
    fn ls_preempts_lt_which_resumes_where_it_stopped() {
        let mut s = Server::with_capacity(4);
        s.push(task(Class::Lt, 0.0, 64.0, 10.0)).unwrap();
        s.push(task(Class::Ls, 0.25, 16.0, 0.5)).unwrap();
        let (out, busy) = run(&mut s, 0.0, 1.0, 128.0);
        // LT runs 0–0.25 (32 done), LS 0.25–0.375, LT resumes and ends at 0.375 + 32/128.
        assert_eq!(out, vec![(Class::Ls, Outcome::Done(0.375)), (Class::Lt, Outcome::Done(0.625))]);
        assert_eq!(busy, 0.625);
    }

    #[test]
    fn work_carries_over_slots_and_waiting_tasks_expire_without_service() {
        let mut s = Server::with_capacity(2);
        s.push(task(Class::Lt, 0.5, 128.0, 2.5)).unwrap();
        assert!(run(&mut s, 0.0, 1.0, 128.0).0.is_empty());
        assert_eq!(s.tasks()[0].work, 64.0);
        assert_eq!(run(&mut s, 1.0, 2.0, 128.0).0, vec![(Class::Lt, Outcome::Done(1.5))]);
        s.push(task(Class::Ls, 2.0, 1.0, 2.04)).unwrap();
        assert_eq!(run(&mut s, 2.0, 3.0, 0.0).0, vec![(Class::Ls, Outcome::Expired)]);
        s.push(task(Class::Lt, 3.0, 1.0, 5.0)).unwrap();
        s.push(task(Class::Lt, 3.0, 1.0, 5.0)).unwrap();
        assert!(s.push(task(Class::Lt, 3.0, 1.0, 5.0)).is_err(), "a full server refuses");
        let mut copy = Server::with_capacity(2).clone();
        assert!(copy.push(task(Class::Lt, 3.0, 1.0, 5.0)).is_ok(), "a clone keeps the capacity");
    }

    #[test]
    fn earlier_deadline_goes_first_within_a_class() {
        let mut s = Server::with_capacity(4);
        s.push(task(Class::Ls, 0.0, 16.0, 0.875)).unwrap();
        s.push(task(Class::Ls, 0.0, 16.0, 0.25)).unwrap();
        let (out, _) = run(&mut s, 0.0, 1.0, 128.0);
        assert_eq!(out, vec![(Class::Ls, Outcome::Done(0.125)), (Class::Ls, Outcome::Done(0.25))]);
    }
}
