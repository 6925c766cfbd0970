//! Tasks and their arrivals: two classes of different value (uavmec.md §2), Poisson arrivals
//! per user and slot, and the two-state Markov-modulated bursts of latency-sensitive arrivals.

use rand::Rng;

use crate::seeding::EnvRng;

/// A task's class.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Class {
    /// Latency-sensitive: small, high value, hard deadline of tens of milliseconds.
    Ls,
    /// Latency-tolerant: large, low value, a deadline of seconds.
    Lt,
}

/// Draw ranges and value of one class of tasks.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ClassParams {
    /// Input size range, bits.
    pub bits: (f64, f64),
    /// CPU cycles per input bit range.
    pub cycles_per_bit: (f64, f64),
    /// Relative deadline range, seconds.
    pub deadline: (f64, f64),
    /// Reward of a task done by its deadline.
    pub value: f32,
    /// Penalty of a task that misses it.
    pub violation_cost: f32,
}

impl ClassParams {
    /// LS: U[50, 150] kbit, U[300, 700] cycles/bit, deadline U[30, 50] ms, value 10, cost 50
    /// (the authors' README: LS value ×10–×100, T_max < 50 ms, `penalty_weight` 50).
    pub const LS: ClassParams = ClassParams {
        bits: (50e3, 150e3),
        cycles_per_bit: (300.0, 700.0),
        deadline: (0.030, 0.050),
        value: 10.0,
        violation_cost: 50.0,
    };
    /// LT: U[0.5, 1.5] Mbit, U[500, 1000] cycles/bit, deadline 2 s, value 1, cost 1.
    pub const LT: ClassParams = ClassParams {
        bits: (0.5e6, 1.5e6),
        cycles_per_bit: (500.0, 1000.0),
        deadline: (2.0, 2.0),
        value: 1.0,
        violation_cost: 1.0,
    };
}

/// One task, at whichever server (uplink, UAV CPU, user CPU) holds it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Task {
    /// Its class.
    pub class: Class,
    /// The user that generated it.
    pub user: u16,
    /// Input size, bits.
    pub bits: f64,
    /// CPU cycles it needs.
    pub cycles: f64,
    /// Arrival time, seconds since the episode start.
    pub arrival: f64,
    /// Absolute deadline, seconds since the episode start.
    pub deadline: f64,
    /// When it becomes available at its current server (arrival, or the end of its upload).
    pub ready: f64,
    /// Work left at its current server (bits to upload, or cycles to compute).
    pub work: f64,
}

impl Task {
    /// Draws a task of `class` with `params` for `user`, arriving at `arrival`; it waits for
    /// its upload.
    pub fn draw(rng: &mut EnvRng, class: Class, params: &ClassParams, user: u16, arrival: f64) -> Task {
        let bits = uniform(rng, params.bits);
        let cycles = bits * uniform(rng, params.cycles_per_bit);
        let deadline = arrival + uniform(rng, params.deadline);
        Task { class, user, bits, cycles, arrival, deadline, ready: arrival, work: bits }
    }

    /// Whether it outranks `other` at a server: LS before LT, then the earlier deadline (EDF).
    pub fn outranks(&self, other: &Task) -> bool {
        match (self.class, other.class) {
            (Class::Ls, Class::Lt) => true,
            (Class::Lt, Class::Ls) => false,
            _ => self.deadline < other.deadline,
        }
    }
}

fn uniform(rng: &mut EnvRng, (lo, hi): (f64, f64)) -> f64 {
    if hi > lo { rng.random_range(lo..hi) } else { lo }
}

/// A Poisson count of mean `mean` (Knuth's product of uniforms; the means here are below 20).
pub fn poisson(rng: &mut EnvRng, mean: f64) -> usize {
    let limit = (-mean).exp();
    let (mut k, mut product) = (0, rng.random::<f64>());
    while product > limit {
        k += 1;
        product *= rng.random::<f64>();
    }
    k
}

/// Two-state Markov-modulated LS arrivals (uavmec.md §2): OFF dwells a geometric 20 slots on
/// average, ON 5, and ON multiplies the LS rate by [`Bursts::FACTOR`] over OFF; the OFF rate is
/// scaled so the long-run mean LS rate stays the base rate — the burstiness is the stressor,
/// not the load.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Bursts;

impl Bursts {
    /// LS rate ON over OFF (k_b).
    pub const FACTOR: f64 = 4.0;
    /// Per-slot probability of switching OFF → ON (mean OFF dwell 20 slots).
    pub const P_ON: f64 = 1.0 / 20.0;
    /// Per-slot probability of switching ON → OFF (mean ON dwell 5 slots).
    pub const P_OFF: f64 = 1.0 / 5.0;

    /// Long-run share of slots ON: P_ON / (P_ON + P_OFF) = 0.2.
    pub fn on_share() -> f64 {
        Self::P_ON / (Self::P_ON + Self::P_OFF)
    }

    /// The LS rate multiplier in state `on`: OFF 1/(1 − π + π·k) = 0.625, ON k times that = 2.5.
    pub fn multiplier(on: bool) -> f64 {
        let off = 1.0 / (1.0 - Self::on_share() + Self::on_share() * Self::FACTOR);
        if on { off * Self::FACTOR } else { off }
    }

    /// The state after one slot from `on`.
    pub fn next(rng: &mut EnvRng, on: bool) -> bool {
        let switch = if on { Self::P_OFF } else { Self::P_ON };
        if rng.random::<f64>() < switch { !on } else { on }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::seeding::env_rng;

    #[test]
    fn poisson_counts_have_the_asked_mean_and_variance() {
        let mut rng = env_rng(1, 2);
        for mean in [0.3, 1.5, 4.0] {
            let n = 100_000;
            let draws: Vec<f64> = (0..n).map(|_| poisson(&mut rng, mean) as f64).collect();
            let m = draws.iter().sum::<f64>() / n as f64;
            let v = draws.iter().map(|x| (x - m).powi(2)).sum::<f64>() / n as f64;
            assert!((m - mean).abs() < 0.02 * mean.max(1.0), "mean {m} vs {mean}");
            assert!((v - mean).abs() < 0.05 * mean.max(1.0), "variance {v} vs {mean}");
        }
    }

    #[test]
    fn bursts_keep_the_mean_rate_and_raise_it_fourfold_when_on() {
        assert!((Bursts::multiplier(true) / Bursts::multiplier(false) - Bursts::FACTOR).abs() < 1e-12);
        let mean = (1.0 - Bursts::on_share()) * Bursts::multiplier(false)
            + Bursts::on_share() * Bursts::multiplier(true);
        assert!((mean - 1.0).abs() < 1e-12);
        let mut rng = env_rng(3, 4);
        let (mut on, mut slots_on, n) = (false, 0, 200_000);
        for _ in 0..n {
            on = Bursts::next(&mut rng, on);
            slots_on += usize::from(on);
        }
        assert!((slots_on as f64 / n as f64 - 0.2).abs() < 0.01);
    }

    #[test]
    fn ls_outranks_lt_and_earlier_deadlines_go_first() {
        let mut rng = env_rng(0, 0);
        let ls = Task::draw(&mut rng, Class::Ls, &ClassParams::LS, 0, 0.0);
        let lt = Task { deadline: 0.0, ..Task::draw(&mut rng, Class::Lt, &ClassParams::LT, 0, 0.0) };
        assert!(ls.outranks(&lt) && !lt.outranks(&ls));
        let later = Task { deadline: ls.deadline + 0.01, ..ls };
        assert!(ls.outranks(&later) && !later.outranks(&ls));
        assert!((ls.work - ls.bits).abs() < 1e-12 && ls.cycles >= 300.0 * ls.bits);
    }
}
