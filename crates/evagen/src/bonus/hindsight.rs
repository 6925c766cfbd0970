//! MACE's hindsight machinery (Jiang, Ding & Lu, AAAI 2024, Eq. 8–10; official code
//! `SigmaBM/MACE`, `src/utils/buffer.py::Disc` and `src/algo/r_mappo/hdd_table.py`):
//! novelty discretised into quantile bins, the discounted future novelty z, and the sliding
//! window of count tables that estimates p(a | o, z).

use serde::{Deserialize, Serialize};

use super::counter::Counter;

/// Quantile bins of one agent's novelty (`Disc`): `nbins + 1` bounds whose outer ones stay at 0
/// and 1, the inner ones set from the first rollout's quantiles and then moved by an EMA.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct NoveltyBins {
    bounds: Vec<f32>,
    initialised: bool,
    momentum: f64,
}

impl NoveltyBins {
    /// `nbins` bins (≥ 2) whose inner bounds move with EMA weight `momentum` on the old value.
    pub fn new(nbins: usize, momentum: f64) -> Self {
        let mut bounds = vec![0.0; nbins + 1];
        bounds[nbins] = 1.0;
        NoveltyBins { bounds, initialised: false, momentum }
    }

    /// The bounds, outer ones included.
    pub fn bounds(&self) -> &[f32] {
        &self.bounds
    }

    /// Moves the inner bounds towards this rollout's quantiles of `values` (all of them,
    /// sorted; position k of L values is ⌊k·(L−1)/nbins⌋ as numpy's `linspace` gives it).
    /// Returns the quantiles.
    pub fn update(&mut self, values: &[f32]) -> Vec<f32> {
        let nbins = self.bounds.len() - 1;
        let mut sorted = values.to_vec();
        sorted.sort_unstable_by(f32::total_cmp);
        let step = (sorted.len() - 1) as f64 / nbins as f64;
        let quantiles: Vec<f32> = (1..nbins).map(|k| sorted[(k as f64 * step) as usize]).collect();
        // In float32 as MACE: b·m + q·f32(1 − m), with 1 − m taken in float64.
        let (keep, take) = (self.momentum as f32, (1.0 - self.momentum) as f32);
        for (b, &q) in self.bounds[1..nbins].iter_mut().zip(&quantiles) {
            *b = if self.initialised { *b * keep + q * take } else { q };
        }
        self.initialised = true;
        quantiles
    }

    /// The bin centre `(bin + 0.5) / nbins` of `u`, bin = (number of bounds below u) − 1, so
    /// ties go to the lower bin (`digitize(…, right=True) − 1`).
    pub fn discretise(&self, u: f32) -> f32 {
        let nbins = self.bounds.len() - 1;
        let below = self.bounds.iter().filter(|&&b| b < u).count();
        let bin = below.saturating_sub(1).min(nbins - 1);
        ((bin as f64 + 0.5) / nbins as f64) as f32
    }
}

/// The bin of a discounted novelty `z` among `nbins` bins of width `upper / nbins` from 0, the
/// last open-ended: the number of left edges ≤ z, minus 1 (`digitize(z, edges) − 1` with the
/// edges in float64, as numpy compares them).
pub fn z_bin(z: f32, nbins: usize, upper: f64) -> usize {
    let width = upper / nbins as f64;
    let z = f64::from(z);
    (1..nbins).take_while(|&k| k as f64 * width <= z).count()
}

/// One agent pair's sliding window of count tables `N(a, o, z)`: every rollout replaces the
/// oldest slot; p(a | o, z) sums the window (`hdd_count_window`).
#[derive(Debug, Clone, Default)]
pub struct HindsightTable {
    /// Per slot, sorted `(key, count)` with key = [`sample_key`].
    slots: Vec<Vec<(u64, u32)>>,
    next: usize,
    by_action: Counter,
    by_obs: Counter,
}

/// The table key of observation key `obs` (with z's bin folded in, see [`obs_key`]) and action `a`.
pub fn sample_key(obs: u64, a: usize) -> u64 {
    obs | a as u64
}

/// A table key for an agent's exact cell (`u32`), observed flags (16 bits) and z-bin (8 bits),
/// leaving the lowest 8 bits to the action.
pub fn obs_key(cell: u32, flags: u32, zbin: usize) -> u64 {
    debug_assert!(flags < 1 << 16 && zbin < 1 << 8);
    u64::from(cell) << 32 | u64::from(flags) << 16 | (zbin as u64) << 8
}

/// What a checkpoint holds of a [`HindsightTable`].
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct TableState {
    slots: Vec<Vec<(u64, u32)>>,
    next: usize,
}

impl HindsightTable {
    /// An empty window of `window` slots.
    pub fn new(window: usize) -> Self {
        HindsightTable { slots: vec![Vec::new(); window], ..Default::default() }
    }

    /// Replaces the oldest slot by the `(obs_key, action)` samples of one rollout.
    pub fn insert(&mut self, samples: impl Iterator<Item = (u64, usize)>) {
        let mut keys: Vec<u64> = samples.map(|(o, a)| sample_key(o, a)).collect();
        keys.sort_unstable();
        let mut slot: Vec<(u64, u32)> = Vec::new();
        for k in keys {
            match slot.last_mut() {
                Some((last, c)) if *last == k => *c += 1,
                _ => slot.push((k, 1)),
            }
        }
        let old = std::mem::replace(&mut self.slots[self.next], slot);
        for &(k, c) in &old {
            self.by_action.sub(k, c);
            self.by_obs.sub(k & !0xff, c);
        }
        for &(k, c) in &self.slots[self.next] {
            self.by_action.add(k, c);
            self.by_obs.add(k & !0xff, c);
        }
        self.next = (self.next + 1) % self.slots.len();
    }

    /// p(a | o, z) over the window, in float32; 0 for an unseen (o, z).
    pub fn p(&self, obs: u64, a: usize) -> f32 {
        let total = self.by_obs.get(obs);
        if total == 0 { 0.0 } else { self.by_action.get(sample_key(obs, a)) as f32 / total as f32 }
    }

    /// The slot the next [`Self::insert`] replaces.
    pub fn next_slot(&self) -> usize {
        self.next
    }

    /// The `(key, count)` pairs of slot `k`, sorted.
    pub fn slot(&self, k: usize) -> &[(u64, u32)] {
        &self.slots[k]
    }

    /// The checkpointed part (the sums are rebuilt from it).
    pub fn state(&self) -> TableState {
        TableState { slots: self.slots.clone(), next: self.next }
    }

    /// The table of a [`Self::state`] with a window of `window` slots.
    pub fn restore(state: TableState, window: usize) -> Result<Self, String> {
        if state.slots.len() != window || state.next >= window {
            return Err(format!(
                "a hindsight table of {} slots (next {}), the config has a window of {window}",
                state.slots.len(),
                state.next
            ));
        }
        let mut by_action = Counter::default();
        let mut by_obs = Counter::default();
        for &(k, c) in state.slots.iter().flatten() {
            by_action.add(k, c);
            by_obs.add(k & !0xff, c);
        }
        Ok(HindsightTable { slots: state.slots, next: state.next, by_action, by_obs })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn bins_start_at_the_quantiles_then_move_by_ema() {
        let mut bins = NoveltyBins::new(5, 0.9);
        let values: Vec<f32> = (0..11).map(|k| k as f32 / 10.0).collect();
        // L = 11: positions ⌊k·10/5⌋ = 2, 4, 6, 8.
        assert_eq!(bins.update(&values), vec![0.2, 0.4, 0.6, 0.8]);
        assert_eq!(bins.bounds(), &[0.0, 0.2, 0.4, 0.6, 0.8, 1.0]);
        bins.update(&[0.5; 11]);
        let expected = 0.2f32 * 0.9 + 0.5 * (1.0f64 - 0.9) as f32;
        assert_eq!(bins.bounds()[1], expected);
        // Ties go to the lower bin.
        let bins =
            NoveltyBins { bounds: vec![0.0, 0.2, 0.4, 0.6, 0.8, 1.0], initialised: true, momentum: 0.9 };
        assert_eq!(bins.discretise(0.2), 0.1);
        assert_eq!(bins.discretise(0.21), 0.3);
        assert_eq!(bins.discretise(1.0), 0.9);
    }

    #[test]
    fn z_bins_are_closed_on_the_left_and_the_last_is_open() {
        assert_eq!(z_bin(0.0, 30, 90.0), 0);
        assert_eq!(z_bin(2.999, 30, 90.0), 0);
        assert_eq!(z_bin(3.0, 30, 90.0), 1);
        assert_eq!(z_bin(87.0, 30, 90.0), 29);
        assert_eq!(z_bin(1e6, 30, 90.0), 29);
    }

    #[test]
    fn the_window_forgets_the_oldest_rollout() {
        let mut t = HindsightTable::new(2);
        let o = obs_key(5, 1, 3);
        t.insert([(o, 0), (o, 1), (o, 1)].into_iter());
        assert_eq!((t.p(o, 1), t.p(o, 0), t.p(obs_key(6, 1, 3), 0)), (2.0 / 3.0, 1.0 / 3.0, 0.0));
        t.insert([(o, 0)].into_iter());
        assert_eq!(t.p(o, 0), 0.5);
        t.insert([(o, 2)].into_iter());
        assert_eq!((t.p(o, 0), t.p(o, 1), t.p(o, 2)), (0.5, 0.0, 0.5));
        let back = HindsightTable::restore(t.state(), 2).unwrap();
        assert_eq!((back.p(o, 2), back.next_slot()), (0.5, t.next_slot()));
        assert!(HindsightTable::restore(t.state(), 3).is_err());
    }
}
