//! Running per-dimension mean and variance of a drifting stream: the target latents z = φ̄(s)
//! (so that beliefs reach the actor standardised and belief spreads and errors are read in units
//! of the latent's own spread) and the CIB target y (so that the VIB likelihood has unit scale).
//!
//! Batches merge by Chan, Golub & LeVeque's parallel update ("Updating formulae and a pairwise
//! algorithm for computing sample variances", 1979); the count is then capped at `window`
//! samples, which keeps the estimate's memory about `window` samples long as the encoder and
//! the critic move (an exponential forgetting of older batches).

/// Variances are floored at this, so standardising a constant dimension stays finite.
const MIN_VAR: f64 = 1e-8;

/// Running mean and variance of each of `dim` dimensions.
#[derive(Debug, Clone, PartialEq)]
pub struct Moments {
    window: f64,
    count: f64,
    mean: Vec<f64>,
    /// Sum of squared deviations from the mean, per dimension (variance × count).
    m2: Vec<f64>,
}

impl Moments {
    /// No data yet (mean 0, variance 1) for `dim` dimensions, remembering about `window`
    /// samples.
    pub fn new(dim: usize, window: usize) -> Self {
        Moments { window: window.max(1) as f64, count: 0.0, mean: vec![0.0; dim], m2: vec![0.0; dim] }
    }

    /// Dimensions.
    pub fn dim(&self) -> usize {
        self.mean.len()
    }

    /// Folds the rows of `batch` (`[n × dim]`) in.
    pub fn update(&mut self, batch: &[f32]) {
        let d = self.dim();
        let n = (batch.len() / d) as f64;
        if n == 0.0 {
            return;
        }
        let total = self.count + n;
        for j in 0..d {
            let column = batch.chunks_exact(d).map(|row| f64::from(row[j]));
            let mean = column.clone().sum::<f64>() / n;
            let m2 = column.map(|x| (x - mean) * (x - mean)).sum::<f64>();
            let delta = mean - self.mean[j];
            self.m2[j] += m2 + delta * delta * self.count * n / total;
            self.mean[j] += delta * n / total;
        }
        self.count = total;
        if self.count > self.window {
            let keep = self.window / self.count;
            self.m2.iter_mut().for_each(|m| *m *= keep);
            self.count = self.window;
        }
    }

    /// Mean of dimension `j`.
    pub fn mean(&self, j: usize) -> f64 {
        self.mean[j]
    }

    /// Variance of dimension `j` (1 before any data).
    pub fn var(&self, j: usize) -> f64 {
        if self.count == 0.0 { 1.0 } else { (self.m2[j] / self.count).max(MIN_VAR) }
    }

    /// `(x − mean) / std` for every row of `rows` (`[n × dim]`), in place.
    pub fn standardise(&self, rows: &mut [f32]) {
        let d = self.dim();
        let scale: Vec<f64> = (0..d).map(|j| self.var(j).sqrt().recip()).collect();
        for row in rows.chunks_exact_mut(d) {
            for (j, x) in row.iter_mut().enumerate() {
                *x = ((f64::from(*x) - self.mean[j]) * scale[j]) as f32;
            }
        }
    }

    /// The state, exactly (little-endian `f64`s: count, means, sums of squares).
    pub fn to_bytes(&self) -> Vec<u8> {
        std::iter::once(&self.count).chain(&self.mean).chain(&self.m2).flat_map(|v| v.to_le_bytes()).collect()
    }

    /// Restores [`Self::to_bytes`] into moments of the same dimension.
    pub fn restore(&mut self, bytes: &[u8]) -> Result<(), String> {
        let d = self.dim();
        if bytes.len() != 8 * (1 + 2 * d) {
            return Err(format!(
                "{} bytes of running moments, expected {} for {d} dims",
                bytes.len(),
                8 * (1 + 2 * d)
            ));
        }
        let mut values = bytes.chunks_exact(8).map(|b| f64::from_le_bytes(b.try_into().expect("8 bytes")));
        self.count = values.next().expect("count");
        self.mean = values.by_ref().take(d).collect();
        self.m2 = values.collect();
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::envs::EnvRng;
    use rand::{Rng, SeedableRng};
    use rand_distr::StandardNormal;

    #[test]
    fn batches_merge_to_the_pooled_mean_and_variance() {
        let mut m = Moments::new(2, 100);
        m.update(&[1.0, 10.0, 3.0, 10.0]);
        m.update(&[5.0, 13.0]);
        // Pooled column 0: 1, 3, 5 → mean 3, variance 8/3; column 1: 10, 10, 13 → 11, 2.
        assert!((m.mean(0) - 3.0).abs() < 1e-12 && (m.var(0) - 8.0 / 3.0).abs() < 1e-12);
        assert!((m.mean(1) - 11.0).abs() < 1e-12 && (m.var(1) - 2.0).abs() < 1e-12);
        let mut rows = [3.0, 11.0, 5.0, 13.0];
        m.standardise(&mut rows);
        let want = [0.0, 0.0, 2.0 / (8.0f32 / 3.0).sqrt(), 2.0 / 2.0f32.sqrt()];
        assert!(rows.iter().zip(want).all(|(g, w)| (g - w).abs() < 1e-6), "{rows:?}");
    }

    #[test]
    fn before_any_data_standardising_changes_nothing() {
        let m = Moments::new(3, 10);
        let mut rows = [0.5, -2.0, 7.0];
        m.standardise(&mut rows);
        assert_eq!(rows, [0.5, -2.0, 7.0]);
    }

    /// A synthetic stream of y ~ N(40, 15²) in batches: standardised by the moments of what came
    /// so far, the stream has mean ≈ 0 and std ≈ 1 (what the CIB target needs).
    #[test]
    fn a_standardised_stream_has_mean_zero_and_unit_std() {
        let mut rng = EnvRng::seed_from_u64(5);
        let mut m = Moments::new(1, 20_000);
        let mut seen = Vec::new();
        for _ in 0..20 {
            let mut batch: Vec<f32> =
                (0..1000).map(|_| 40.0 + 15.0 * rng.sample::<f32, _>(StandardNormal)).collect();
            m.update(&batch);
            m.standardise(&mut batch);
            seen.extend(batch);
        }
        let n = seen.len() as f32;
        let mean = seen.iter().sum::<f32>() / n;
        let std = (seen.iter().map(|x| (x - mean) * (x - mean)).sum::<f32>() / n).sqrt();
        assert!(mean.abs() < 0.02 && (std - 1.0).abs() < 0.02, "mean {mean}, std {std}");
    }

    #[test]
    fn the_window_forgets_old_batches() {
        let mut m = Moments::new(1, 1000);
        m.update(&vec![0.0; 1000]);
        for _ in 0..20 {
            m.update(&vec![10.0; 1000]);
        }
        // Each batch halves the weight of what came before: 2^-20 of the zeros is left.
        assert!((m.mean(0) - 10.0).abs() < 1e-4, "{}", m.mean(0));
    }

    #[test]
    fn state_round_trips_exactly_and_checks_its_size() {
        let mut m = Moments::new(2, 7);
        m.update(&[0.1, 0.7, 0.3, -1.9, 2.2, 0.0]);
        let mut back = Moments::new(2, 7);
        back.restore(&m.to_bytes()).unwrap();
        assert_eq!(back, m);
        assert!(Moments::new(3, 7).restore(&m.to_bytes()).unwrap_err().contains("expected 56"));
    }
}
