//! The cosine noise schedule of the Backward Flow diffusion model and its DDIM sampler
//! coefficients (docs/method.md §4.1: K = 100 training steps, K' DDIM steps at execution).
//!
//! Cosine schedule (Nichol & Dhariwal 2021, "Improved Denoising Diffusion Probabilistic
//! Models", Eq. 17): ᾱ(k) = f(k)/f(0), f(k) = cos²(((k/K) + s)/(1 + s) · π/2), s = 0.008,
//! with each β_k = 1 − ᾱ(k)/ᾱ(k−1) clipped to 0.999. DDIM with η = 0 (Song, Meng & Ermon 2021,
//! Eq. 12): from step k to step j < k,
//! ẑ₀ = (z_k − √(1−ᾱ_k) ε̂)/√ᾱ_k and z_j = √ᾱ_j ẑ₀ + √(1−ᾱ_j) ε̂, i.e. z_j = a z_k + b ε̂.

/// Offset s of the cosine schedule.
const COSINE_OFFSET: f64 = 0.008;
/// Largest β_k (Nichol & Dhariwal clip β at 0.999 to avoid a singularity at k = K).
const MAX_BETA: f64 = 0.999;

/// ᾱ_k for k = 0..=K of a cosine schedule (ᾱ_0 = 1).
#[derive(Debug, Clone, PartialEq)]
pub struct CosineSchedule {
    alpha_bar: Vec<f64>,
}

/// One DDIM update `z_to = a · z_from + b · ε̂`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DdimStep {
    /// Diffusion step the update starts from (the denoiser is queried at this step).
    pub from: usize,
    /// Diffusion step it lands on (0 = clean).
    pub to: usize,
    /// Coefficient of the current sample.
    pub a: f32,
    /// Coefficient of the predicted noise.
    pub b: f32,
}

impl CosineSchedule {
    /// The schedule with `k` diffusion steps.
    ///
    /// # Panics
    /// If `k == 0`.
    pub fn new(k: usize) -> Self {
        assert!(k > 0, "a diffusion schedule needs at least one step");
        let f = |t: f64| {
            ((t / k as f64 + COSINE_OFFSET) / (1.0 + COSINE_OFFSET) * std::f64::consts::FRAC_PI_2)
                .cos()
                .powi(2)
        };
        let mut alpha_bar = Vec::with_capacity(k + 1);
        alpha_bar.push(1.0);
        for t in 1..=k {
            let beta = (1.0 - f(t as f64) / f((t - 1) as f64)).min(MAX_BETA);
            alpha_bar.push(alpha_bar[t - 1] * (1.0 - beta));
        }
        CosineSchedule { alpha_bar }
    }

    /// Number of diffusion steps K.
    pub fn steps(&self) -> usize {
        self.alpha_bar.len() - 1
    }

    /// ᾱ_k.
    pub fn alpha_bar(&self, k: usize) -> f64 {
        self.alpha_bar[k]
    }

    /// `(√ᾱ_k, √(1−ᾱ_k))`: the forward process is z_k = √ᾱ_k z₀ + √(1−ᾱ_k) ε.
    pub fn forward_coefficients(&self, k: usize) -> (f32, f32) {
        let a = self.alpha_bar[k];
        (a.sqrt() as f32, (1.0 - a).sqrt() as f32)
    }

    /// The `n` DDIM updates from step K down to 0, at evenly spaced steps (n clamped to 1..=K).
    pub fn ddim_steps(&self, n: usize) -> Vec<DdimStep> {
        let k = self.steps();
        let n = n.clamp(1, k);
        // Step i of n lands on round(K·(n−1−i)/n): the first update starts at K, the last lands on 0.
        let at = |i: usize| ((k * i) as f64 / n as f64).round() as usize;
        (0..n)
            .rev()
            .map(|i| {
                let (from, to) = (at(i + 1), at(i));
                let (af, at_) = (self.alpha_bar[from], self.alpha_bar[to]);
                let a = (at_ / af).sqrt();
                let b = (1.0 - at_).sqrt() - a * (1.0 - af).sqrt();
                DdimStep { from, to, a: a as f32, b: b as f32 }
            })
            .collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn alpha_bar_is_monotone_and_ends_near_zero() {
        let s = CosineSchedule::new(100);
        assert_eq!(s.steps(), 100);
        assert_eq!(s.alpha_bar(0), 1.0);
        for k in 1..=100 {
            assert!(s.alpha_bar(k) < s.alpha_bar(k - 1), "ᾱ must decrease at step {k}");
            assert!(s.alpha_bar(k) > 0.0);
        }
        assert!(s.alpha_bar(100) < 1e-3, "ᾱ_K = {}", s.alpha_bar(100));
        // Early steps add little noise (the point of the cosine schedule).
        assert!(s.alpha_bar(1) > 0.999);
    }

    #[test]
    fn ddim_steps_span_k_to_zero_with_the_requested_count() {
        let s = CosineSchedule::new(100);
        for n in [1, 2, 5, 10, 100] {
            let steps = s.ddim_steps(n);
            assert_eq!(steps.len(), n);
            assert_eq!(steps[0].from, 100);
            assert_eq!(steps[n - 1].to, 0);
            for w in steps.windows(2) {
                assert_eq!(w[0].to, w[1].from, "consecutive updates chain");
                assert!(w[1].from < w[0].from);
            }
        }
        assert_eq!(s.ddim_steps(500).len(), 100, "K' is clamped to K");
    }

    #[test]
    fn ddim_with_the_true_noise_recovers_the_clean_sample() {
        // If ε̂ is the noise that produced z_K from z₀, every DDIM update keeps the sample on the
        // forward trajectory of (z₀, ε), so the last update lands exactly on z₀.
        let s = CosineSchedule::new(100);
        let z0 = [0.7f64, -1.3, 0.05, 2.0];
        let eps = [0.3f64, 1.1, -0.4, -2.2];
        for n in [1, 3, 5, 20] {
            let (a, b) = s.forward_coefficients(100);
            let mut z: Vec<f64> =
                z0.iter().zip(&eps).map(|(z, e)| f64::from(a) * z + f64::from(b) * e).collect();
            for step in s.ddim_steps(n) {
                for (zi, e) in z.iter_mut().zip(&eps) {
                    *zi = f64::from(step.a) * *zi + f64::from(step.b) * e;
                }
            }
            for (got, want) in z.iter().zip(&z0) {
                assert!((got - want).abs() < 1e-3 * want.abs().max(1.0), "K'={n}: {got} vs {want}");
            }
        }
    }

    #[test]
    fn forward_process_preserves_unit_variance() {
        let s = CosineSchedule::new(100);
        for k in [0, 1, 50, 100] {
            let (a, b) = s.forward_coefficients(k);
            assert!((a * a + b * b - 1.0).abs() < 1e-6);
        }
    }
}
