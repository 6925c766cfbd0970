//! Risk-Sensitive Rectification (the paper's Eqs. 20–22; docs/method.md §4.3):
//! ρ_t = clip(1/w(z_t), ρ_min, ρ_max) · (1 − tanh(λ σ̄_t)), normalised to mean 1 over the batch,
//! where σ̄_t is the mean over agents of σ_diff = tr Cov of M belief samples. ρ falls with w
//! (down to ρ_min) and with σ̄ (to 0 as λσ̄ grows).

/// Parameters of the rectification weight.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Rectification {
    /// Lower clip of the importance ratio 1/w.
    pub rho_min: f32,
    /// Upper clip of the importance ratio 1/w.
    pub rho_max: f32,
    /// Gain λ of the uncertainty gate.
    pub lambda: f32,
}

impl Rectification {
    /// ρ for each sample from its sampling weight `w` and belief spread `sigma_bar`, before
    /// normalisation.
    pub fn raw(&self, w: &[f32], sigma_bar: &[f32]) -> Vec<f32> {
        assert_eq!(w.len(), sigma_bar.len(), "one belief spread per sample");
        w.iter()
            .zip(sigma_bar)
            .map(|(&w, &s)| (1.0 / w).clamp(self.rho_min, self.rho_max) * (1.0 - (self.lambda * s).tanh()))
            .collect()
    }
}

/// `rho` normalised to mean 1 (uniform if every ρ is zero).
pub fn normalised(rho: &[f32]) -> Vec<f32> {
    let mean = rho.iter().map(|&r| f64::from(r)).sum::<f64>() / rho.len().max(1) as f64;
    if mean <= f64::MIN_POSITIVE {
        return vec![1.0; rho.len()];
    }
    rho.iter().map(|&r| (f64::from(r) / mean) as f32).collect()
}

/// σ_diff = tr Cov of `m` samples of dimension `d` (`samples` is `[m × d]`), unbiased (÷ (m − 1)).
pub fn belief_spread(samples: &[f32], m: usize, d: usize) -> f32 {
    assert!(m >= 2 && samples.len() == m * d, "need at least two samples of dimension d");
    (0..d)
        .map(|j| {
            let column = (0..m).map(|s| samples[s * d + j]);
            let mean = column.clone().sum::<f32>() / m as f32;
            column.map(|v| (v - mean) * (v - mean)).sum::<f32>() / (m - 1) as f32
        })
        .sum()
}

#[cfg(test)]
mod tests {
    use super::*;

    const R: Rectification = Rectification { rho_min: 0.1, rho_max: 10.0, lambda: 1.0 };

    #[test]
    fn hand_computed_weights_with_clipping_and_gate() {
        // w = 0.5 → 1/w = 2; w = 0.05 → 20 clipped to 10; w = 20 → 0.05 clipped to 0.1.
        let w = [0.5, 0.05, 20.0, 1.0];
        let s = [0.0, 0.0, 0.0, 1.0];
        let gate = 1.0 - 1.0f32.tanh(); // 0.238406
        let raw = [2.0, 10.0, 0.1, gate];
        let mean = raw.iter().sum::<f32>() / 4.0;
        let got = normalised(&R.raw(&w, &s));
        for (g, r) in got.iter().zip(raw) {
            assert!((g - r / mean).abs() < 1e-5, "{got:?}");
        }
        assert!((got.iter().sum::<f32>() / 4.0 - 1.0).abs() < 1e-6, "mean 1");
        assert_eq!(R.raw(&w, &s), raw.to_vec());
    }

    #[test]
    fn uniform_weights_and_no_spread_give_ones() {
        assert_eq!(normalised(&R.raw(&[1.0; 5], &[0.0; 5])), vec![1.0; 5]);
        // A large spread everywhere gates every sample equally: still mean 1, uniform.
        let got = normalised(&R.raw(&[1.0; 3], &[2.0; 3]));
        assert!(got.iter().all(|&r| (r - 1.0).abs() < 1e-6));
    }

    #[test]
    fn spread_is_the_trace_of_the_sample_covariance() {
        // Two samples: per-dimension unbiased variance is (a − b)² / 2.
        let s = [1.0, 2.0, 3.0, /* second */ 2.0, 2.0, 1.0];
        assert!((belief_spread(&s, 2, 3) - (0.5 + 0.0 + 2.0)).abs() < 1e-6);
        // Four identical samples have no spread.
        assert_eq!(belief_spread(&[0.3; 8], 4, 2), 0.0);
    }
}
