//! What EVA-Gen's learner reports per iteration, and the error summaries it computes them with.

/// Per-iteration means of EVA-Gen's quantities (one `train.csv` column each).
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct EvaStats {
    /// Value sensitivity g(z) = ‖∇z V‖.
    pub g: f32,
    /// Sampling weight w(z).
    pub w: f32,
    /// Mean rectification weight ρ before its normalisation to mean 1 (the scale the gate
    /// leaves: near 0 when 1 − tanh(λσ̄) collapses).
    pub rho_raw: f32,
    /// Smallest normalised ρ.
    pub rho_min: f32,
    /// Share of samples whose normalised ρ is below 0.1 (almost out of the loss).
    pub rho_small: f32,
    /// Share of samples whose normalised ρ is below 1e-3 (out of the loss).
    pub rho_tiny: f32,
    /// Kish's effective sample size of the normalised ρ as a share of the rollout,
    /// (Σρ)² / (N Σρ²).
    pub ess: f32,
    /// Belief spread σ̄: mean over agents of tr Cov / d of the M standardised samples (≈ 1 for
    /// a belief that knows nothing beyond the latent's marginal).
    pub sigma: f32,
    /// KL(q_ψ(u|o) ‖ N(0, I)) of the messages, nats (the bit-rate proxy); 0 without the
    /// bottleneck, whose messages are deterministic.
    pub kl: f32,
    /// Noise-prediction loss of the denoiser.
    pub diffusion_loss: f32,
    /// Error of the belief the actor acted on against the EMA target latent, both standardised:
    /// the root mean square over dimensions, averaged over samples (0: exact; ≈ √2 for a
    /// belief drawn independently of z from its marginal).
    pub belief_error: f32,
    /// Belief error on the samples whose g is in the top 10%.
    pub belief_error_top: f32,
    /// With `eva.compare_uniform`: flow-belief errors on the same held-out states of the
    /// value-weighted denoiser and of its uniformly trained twin ([`super::twin`]).
    pub held_out: Option<HeldOutErrors>,
}

/// Belief errors (as [`EvaStats::belief_error`]) of two denoisers on the same held-out states.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct HeldOutErrors {
    /// The run's denoiser (trained ∝ w), all held-out samples.
    pub weighted: f32,
    /// The run's denoiser on the held-out samples whose g is in the top 10%.
    pub weighted_top: f32,
    /// The uniformly trained twin, all held-out samples.
    pub uniform: f32,
    /// The twin on the top-10%-g held-out samples.
    pub uniform_top: f32,
}

pub(super) fn mean(v: &[f32]) -> f32 {
    v.iter().sum::<f32>() / v.len().max(1) as f32
}

/// Root mean square over dimensions of `a − b`.
pub(super) fn rms_distance(a: &[f32], b: &[f32]) -> f32 {
    (a.iter().zip(b).map(|(a, b)| (a - b) * (a - b)).sum::<f32>() / a.len().max(1) as f32).sqrt()
}

/// Mean of `errors` overall and over the samples whose `g` is in the top 10%.
pub(super) fn overall_and_top(errors: &[f32], g: &[f32]) -> (f32, f32) {
    let mut sorted = g.to_vec();
    sorted.sort_by(f32::total_cmp);
    let threshold = sorted[(sorted.len() * 9) / 10];
    let top: Vec<f32> = errors.iter().zip(g).filter(|&(_, &g)| g >= threshold).map(|(e, _)| *e).collect();
    (mean(errors), mean(&top))
}

/// Share of `v` below `limit`.
pub(super) fn share(v: &[f32], limit: f32) -> f32 {
    v.iter().filter(|&&x| x < limit).count() as f32 / v.len().max(1) as f32
}
