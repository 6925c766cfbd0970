//! Value-weighted sampling (the paper's Eqs. 12–14): w(z) = clip(g(z), w_min, w_max)^α on g
//! divided by its batch mean, and sampling with replacement with probability w / Σw.

use rand::Rng;

/// Sampling weights w = clip(g / mean(g), w_min, w_max)^α for value sensitivities `g`.
///
/// A batch whose mean sensitivity is zero (a constant critic) gives uniform weights.
pub fn sensitivity_weights(g: &[f32], w_min: f32, w_max: f32, alpha: f32) -> Vec<f32> {
    let mean = g.iter().map(|&v| f64::from(v)).sum::<f64>() / g.len().max(1) as f64;
    if mean <= f64::MIN_POSITIVE {
        return vec![1.0; g.len()];
    }
    g.iter().map(|&v| ((f64::from(v) / mean) as f32).clamp(w_min, w_max).powf(alpha)).collect()
}

/// Draws indices with probability proportional to non-negative weights.
#[derive(Debug, Clone)]
pub struct WeightedSampler {
    cumulative: Vec<f64>,
}

impl WeightedSampler {
    /// A sampler over `weights`.
    ///
    /// # Panics
    /// If a weight is negative or not finite, or all weights are zero.
    pub fn new(weights: &[f32]) -> Self {
        let mut total = 0.0;
        let cumulative = weights
            .iter()
            .map(|&w| {
                assert!(w >= 0.0 && w.is_finite(), "sampling weights must be finite and >= 0, got {w}");
                total += f64::from(w);
                total
            })
            .collect();
        assert!(total > 0.0, "sampling weights must not all be zero");
        WeightedSampler { cumulative }
    }

    /// One index, drawn with probability w_i / Σw.
    pub fn sample(&self, rng: &mut impl Rng) -> usize {
        let total = *self.cumulative.last().expect("non-empty");
        let u = rng.random::<f64>() * total;
        // First index whose cumulative weight exceeds u (zero-weight entries are never chosen).
        self.cumulative.partition_point(|&c| c <= u).min(self.cumulative.len() - 1)
    }

    /// `n` indices drawn with replacement.
    pub fn sample_n(&self, n: usize, rng: &mut impl Rng) -> Vec<usize> {
        (0..n).map(|_| self.sample(rng)).collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use evagen_envs::env_rng;

    #[test]
    fn weights_follow_eq_12_on_mean_normalised_sensitivity() {
        let g = [0.0, 1.0, 2.0, 5.0]; // mean 2
        let w = sensitivity_weights(&g, 0.1, 2.0, 1.0);
        assert_eq!(w, vec![0.1, 0.5, 1.0, 2.0]);
        let w = sensitivity_weights(&g, 0.1, 2.0, 2.0);
        assert!((w[1] - 0.25).abs() < 1e-6 && (w[3] - 4.0).abs() < 1e-6);
        assert_eq!(sensitivity_weights(&g, 0.1, 2.0, 0.0), vec![1.0; 4], "α = 0 is uniform");
        assert_eq!(sensitivity_weights(&[0.0, 0.0], 0.1, 2.0, 1.0), vec![1.0, 1.0]);
    }

    #[test]
    fn empirical_frequencies_match_weights_chi_square() {
        let weights = [1.0f32, 0.0, 3.0, 0.5, 5.5];
        let sampler = WeightedSampler::new(&weights);
        let mut rng = env_rng(17, 0);
        let n = 100_000;
        let mut counts = [0usize; 5];
        for i in sampler.sample_n(n, &mut rng) {
            counts[i] += 1;
        }
        assert_eq!(counts[1], 0, "a zero weight is never drawn");
        let total: f32 = weights.iter().sum();
        let chi2: f64 = weights
            .iter()
            .zip(&counts)
            .filter(|(w, _)| **w > 0.0)
            .map(|(&w, &c)| {
                let expected = n as f64 * f64::from(w / total);
                (c as f64 - expected).powi(2) / expected
            })
            .sum();
        // 3 degrees of freedom: P(χ² > 16.27) = 0.001.
        assert!(chi2 < 16.27, "chi-square {chi2} with counts {counts:?}");
    }
}
