//! Risk-Sensitive Rectification (the paper's Eqs. 20–22; docs/method.md §4.3):
//! ρ_t = clip(1/w(z_t), ρ_min, ρ_max) · (1 − tanh(λ σ̄_t)), normalised to mean 1 over the batch,
//! where σ̄_t is the mean over agents of the belief spread of M samples. ρ falls with w (down to
//! ρ_min) and with σ̄.
//!
//! The spread is Eq. 21's tr Cov made scale- and dimension-free: beliefs live in the
//! standardised latent space (each dimension of z divided by its running std, see
//! [`super::moments`]) and tr Cov is divided by d ([`belief_spread`]). A belief that knows
//! nothing beyond the latent's marginal has σ̄ ≈ 1 whatever d and the latent's scale; a sharp
//! one σ̄ ≈ 0. On this scale λ = 1
//! gates an uninformed belief to 1 − tanh(1) ≈ 0.24 of a sharp one's weight, never to 0 (the raw
//! tr Cov of 5–9 that a 32-dim latent produced made 1 − tanh(σ̄) 1e-4 to exactly 0 in f32).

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
            .map(|(&w, &s)| (1.0 / w).clamp(self.rho_min, self.rho_max) * gate(self.lambda * s))
            .collect()
    }
}

/// 1 − tanh(x), as 2 / (1 + e^{2x}) in f64: the subtraction in f32 is exactly 0 from x ≈ 9.5,
/// this stays positive up to x ≈ 50.
fn gate(x: f32) -> f32 {
    (2.0 / (1.0 + (2.0 * f64::from(x)).exp())) as f32
}

/// `rho` normalised to mean 1 (uniform if every ρ is zero).
pub fn normalised(rho: &[f32]) -> Vec<f32> {
    let mean = rho.iter().map(|&r| f64::from(r)).sum::<f64>() / rho.len().max(1) as f64;
    if mean <= f64::MIN_POSITIVE {
        return vec![1.0; rho.len()];
    }
    rho.iter().map(|&r| (f64::from(r) / mean) as f32).collect()
}

/// The spread tr Cov / d of `m` samples of dimension `d` (`samples` is `[m × d]`), the covariance
/// unbiased (÷ (m − 1)).
pub fn belief_spread(samples: &[f32], m: usize, d: usize) -> f32 {
    assert!(m >= 2 && samples.len() == m * d, "need at least two samples of dimension d");
    let total: f64 = (0..d)
        .map(|j| {
            let column = (0..m).map(|s| f64::from(samples[s * d + j]));
            let mean = column.clone().sum::<f64>() / m as f64;
            column.map(|v| (v - mean) * (v - mean)).sum::<f64>() / (m - 1) as f64
        })
        .sum();
    (total / d as f64) as f32
}

/// Kish's effective sample size of weights `rho`, as a share of their number:
/// (Σρ)² / (N Σρ²), 1 for equal weights and 1/N when one sample carries all the weight.
pub fn effective_sample_share(rho: &[f32]) -> f32 {
    let (sum, sq) =
        rho.iter().fold((0.0f64, 0.0f64), |(s, q), &r| (s + f64::from(r), q + f64::from(r).powi(2)));
    if sq <= 0.0 { 0.0 } else { (sum * sum / (rho.len() as f64 * sq)) as f32 }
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
        assert!((super::gate(1.0) - gate).abs() < 1e-7);
        assert!(super::gate(12.0) > 0.0 && super::gate(0.0) == 1.0);
        let raw = [2.0, 10.0, 0.1, gate];
        let mean = raw.iter().sum::<f32>() / 4.0;
        let got = normalised(&R.raw(&w, &s));
        for (g, r) in got.iter().zip(raw) {
            assert!((g - r / mean).abs() < 1e-5, "{got:?}");
        }
        assert!((got.iter().sum::<f32>() / 4.0 - 1.0).abs() < 1e-6, "mean 1");
        assert!(R.raw(&w, &s).iter().zip(raw).all(|(g, r)| (g - r).abs() < 1e-6));
    }

    #[test]
    fn uniform_weights_and_no_spread_give_ones() {
        assert_eq!(normalised(&R.raw(&[1.0; 5], &[0.0; 5])), vec![1.0; 5]);
        // A large spread everywhere gates every sample equally: still mean 1, uniform.
        let got = normalised(&R.raw(&[1.0; 3], &[2.0; 3]));
        assert!(got.iter().all(|&r| (r - 1.0).abs() < 1e-6));
    }

    #[test]
    fn spread_is_the_trace_of_the_sample_covariance_over_d() {
        // Two samples: per-dimension unbiased variance is (a − b)² / 2: 0.5, 0, 2.
        let s = [1.0, 2.0, 3.0, /* second */ 2.0, 2.0, 1.0];
        assert!((belief_spread(&s, 2, 3) - (0.5 + 0.0 + 2.0) / 3.0).abs() < 1e-6);
        // Four identical samples have no spread.
        assert_eq!(belief_spread(&[0.3; 8], 4, 2), 0.0);
    }

    /// Latents of any scale, standardised by their running moments, then sampled from their own
    /// marginal (an uninformed belief): spread ≈ 1 whatever the dimension and scale, so the gate
    /// stays far from zero (the raw tr Cov grows with d × scale²).
    #[test]
    fn an_uninformed_belief_has_unit_spread_and_a_gate_far_from_zero() {
        use crate::envs::EnvRng;
        use crate::eva::moments::Moments;
        use rand::{Rng, SeedableRng};
        use rand_distr::StandardNormal;
        let mut rng = EnvRng::seed_from_u64(2);
        // The latent widths runs use (with d = 2 and M = 2 the estimate is χ²₂/2: 3% of it
        // beyond 3.45, where the gate is below 1e-3).
        for (d, scale) in [(16usize, 0.1f32), (32, 3.0), (64, 30.0)] {
            let (m, rows) = (2, 4000);
            let mut draw = |k: usize| -> Vec<f32> {
                (0..k * d).map(|_| 5.0 + scale * rng.sample::<f32, _>(StandardNormal)).collect()
            };
            let mut moments = Moments::new(d, 100_000);
            moments.update(&draw(rows));
            let spreads: Vec<f32> = (0..rows)
                .map(|_| {
                    let mut s = draw(m);
                    moments.standardise(&mut s);
                    belief_spread(&s, m, d)
                })
                .collect();
            let mean = spreads.iter().sum::<f32>() / rows as f32;
            assert!((mean - 1.0).abs() < 0.05, "d = {d}, scale {scale}: mean spread {mean}");
            let rho = R.raw(&vec![1.0; rows], &spreads);
            assert!(rho.iter().all(|&r| r.is_finite() && r > 0.0), "d = {d}: a gate collapsed");
            let tiny = rho.iter().filter(|&&r| r < 1e-3).count() as f32 / rows as f32;
            assert!(tiny < 0.01, "d = {d}: {tiny} of the weights below 1e-3");
            assert!(effective_sample_share(&normalised(&rho)) > 0.5, "d = {d}");
        }
    }

    #[test]
    fn effective_sample_share_on_hand_cases() {
        assert_eq!(effective_sample_share(&[2.0; 4]), 1.0);
        assert_eq!(effective_sample_share(&[1.0, 0.0, 0.0, 0.0]), 0.25);
        // (1 + 3)² / (2 · (1 + 9)) = 0.8.
        assert!((effective_sample_share(&[1.0, 3.0]) - 0.8).abs() < 1e-6);
        assert_eq!(effective_sample_share(&[0.0, 0.0]), 0.0);
    }
}
