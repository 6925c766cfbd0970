//! The PPO objective of [`super::loss`] and its gradient with respect to the networks'
//! outputs, on slices: the loss half of the fused learner ([`super::fused`]).
//!
//! The policy half gives ∂/∂logits of `policy − entropy_coef·entropy`, the value half
//! ∂/∂values of `value_coef·value`; each sample's term is scaled by `scale` (1 / the
//! minibatch's sample count), so parts of one minibatch computed apart add up to its means.
//! Sub-gradients follow burn's autodiff of [`super::loss::ppo_loss`]: a clipped ratio or value
//! passes no gradient, and masked actions get none. Taken actions are available ones (the
//! sampler never picks a masked action), so their log-probabilities are finite.

use super::loss::{LossCoefs, ValueLoss};

/// Sums over samples of the loss terms (divide by the sample count for [`super::loss`]'s means).
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct LossSums {
    /// Σ −w·min(ρA, clip(ρ)A).
    pub policy: f64,
    /// Σ w·(clipped) value loss.
    pub value: f64,
    /// Σ policy entropy.
    pub entropy: f64,
    /// Σ (log π_old − log π).
    pub approx_kl: f64,
    /// Number of ratios outside 1 ± ε.
    pub clipped: f64,
}

impl LossSums {
    /// The means over `samples` samples: total loss, policy, value, entropy, approx. KL and
    /// clip fraction, as [`super::loss::LossTerms`] has them.
    pub fn means(&self, samples: usize, c: &LossCoefs) -> [f32; 6] {
        let m = 1.0 / samples as f64;
        let (policy, value, entropy) = (self.policy * m, self.value * m, self.entropy * m);
        let total = policy + f64::from(c.value_coef) * value - f64::from(c.entropy_coef) * entropy;
        [total, policy, value, entropy, self.approx_kl * m, self.clipped * m].map(|v| v as f32)
    }

    /// Adds `other`'s sums.
    pub fn add(&mut self, other: &LossSums) {
        self.policy += other.policy;
        self.value += other.value;
        self.entropy += other.entropy;
        self.approx_kl += other.approx_kl;
        self.clipped += other.clipped;
    }
}

/// One part of a minibatch as the policy loss reads it.
pub struct PolicySamples<'a> {
    /// Logits `[R × A]`.
    pub logits: &'a [f32],
    /// True where an action was unavailable, `[R × A]`.
    pub unavailable: &'a [bool],
    /// Actions taken `[R]`.
    pub actions: &'a [i64],
    /// Behaviour log-probabilities `[R]`.
    pub old_log_probs: &'a [f32],
    /// Advantages `[R]`.
    pub advantages: &'a [f32],
    /// Sample weights `[R]`.
    pub weights: &'a [f32],
}

/// Writes `d_logits` `[R × A]` and adds the policy, entropy, KL and clip sums to `sums`.
pub fn policy_grad(
    x: &PolicySamples<'_>,
    c: &LossCoefs,
    scale: f32,
    d_logits: &mut [f32],
    sums: &mut LossSums,
) {
    let a_count = x.logits.len() / x.actions.len();
    let mut log_p = vec![0.0f32; a_count];
    for (r, ((logits, masked), d)) in x
        .logits
        .chunks_exact(a_count)
        .zip(x.unavailable.chunks_exact(a_count))
        .zip(d_logits.chunks_exact_mut(a_count))
        .enumerate()
    {
        let max = logits
            .iter()
            .zip(masked)
            .filter(|(_, m)| !**m)
            .map(|(l, _)| *l)
            .fold(f32::NEG_INFINITY, f32::max);
        let sum: f32 = logits.iter().zip(masked).filter(|(_, m)| !**m).map(|(l, _)| (l - max).exp()).sum();
        let log_z = max + sum.ln();
        let mut entropy = 0.0;
        for j in 0..a_count {
            log_p[j] = logits[j] - log_z;
            if !masked[j] {
                entropy -= log_p[j].exp() * log_p[j];
            }
        }
        let a = x.actions[r] as usize;
        let log_ratio = log_p[a] - x.old_log_probs[r];
        let ratio = log_ratio.exp();
        let adv = x.advantages[r];
        let (s1, s2) = (ratio * adv, ratio.clamp(1.0 - c.clip, 1.0 + c.clip) * adv);
        let w = x.weights[r];
        sums.policy -= f64::from(w * s1.min(s2));
        sums.entropy += f64::from(entropy);
        sums.approx_kl -= f64::from(log_ratio);
        sums.clipped += f64::from(u8::from((ratio - 1.0).abs() > c.clip));
        // d/d log p_j of the row's loss, then through the log-softmax.
        let inside = (1.0 - c.clip..=1.0 + c.clip).contains(&ratio);
        for j in 0..a_count {
            d[j] = if masked[j] { 0.0 } else { c.entropy_coef * scale * log_p[j].exp() * (log_p[j] + 1.0) };
        }
        if s1 <= s2 || inside {
            d[a] -= w * adv * ratio * scale;
        }
        let g_sum: f32 = d.iter().sum();
        for j in 0..a_count {
            d[j] = if masked[j] { 0.0 } else { d[j] - log_p[j].exp() * g_sum };
        }
    }
}

/// The value loss of one error and its derivative.
fn value_error(err: f32, c: &LossCoefs) -> (f32, f32) {
    match c.value_loss {
        ValueLoss::Mse => (0.5 * err * err, err),
        ValueLoss::Huber if err.abs() < c.huber_delta => (0.5 * err * err, err),
        ValueLoss::Huber => {
            let d = c.huber_delta;
            (0.5 * d * d + (err.abs() - d) * d, d * err.signum())
        }
    }
}

/// One part of a minibatch as the value loss reads it, all `[R]`.
pub struct ValueSamples<'a> {
    /// Current (normalised) value predictions.
    pub values: &'a [f32],
    /// Predictions at collection time.
    pub old_values: &'a [f32],
    /// Normalised returns.
    pub targets: &'a [f32],
    /// Sample weights.
    pub weights: &'a [f32],
}

/// Writes `d_values` `[R]` of `value_coef·value` and adds the value sum to `sums`.
pub fn value_grad(
    x: &ValueSamples<'_>,
    c: &LossCoefs,
    scale: f32,
    d_values: &mut [f32],
    sums: &mut LossSums,
) {
    for (r, d) in d_values.iter_mut().enumerate() {
        let (v, t, w) = (x.values[r], x.targets[r], x.weights[r]);
        let (loss, grad) = value_error(v - t, c);
        let (loss, grad) = match c.value_clip {
            Some(eps) => {
                let old = x.old_values[r];
                let step = v - old;
                let (clipped_loss, clipped_grad) = value_error(old + step.clamp(-eps, eps) - t, c);
                if loss >= clipped_loss {
                    (loss, grad)
                } else if (-eps..=eps).contains(&step) {
                    (clipped_loss, clipped_grad)
                } else {
                    (clipped_loss, 0.0)
                }
            }
            None => (loss, grad),
        };
        sums.value += f64::from(w * loss);
        *d = c.value_coef * w * grad * scale;
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::envs::EnvRng;
    use crate::ppo::dist::masked_log_probs;
    use crate::ppo::loss::{LossInput, ppo_loss};
    use burn::tensor::{Bool, Device, Int, Tensor, TensorData};
    use rand::{Rng, SeedableRng};

    /// Terms and gradients equal burn's autodiff of `ppo_loss`, with masked actions, ratios
    /// inside and outside the clip range and values inside and outside the value clip.
    fn matches_burn(value_loss: ValueLoss, value_clip: Option<f32>) {
        let (rows, a) = (40, 4);
        let mut rng = EnvRng::seed_from_u64(21);
        let mut draw = |n: usize, s: f32| -> Vec<f32> { (0..n).map(|_| rng.random_range(-s..s)).collect() };
        let logits = draw(rows * a, 2.0);
        let unavailable: Vec<bool> = (0..rows * a).map(|k| k % 7 == 3 || k % 11 == 5).collect();
        // Each row takes the first available action from `r mod A` on.
        let actions: Vec<i64> = (0..rows)
            .map(|r| (0..a).map(|j| (j + r) % a).find(|&j| !unavailable[r * a + j]).unwrap() as i64)
            .collect();
        let old_shift = draw(rows, 0.6);
        let advantages = draw(rows, 2.0);
        let weights: Vec<f32> = draw(rows, 1.0).iter().map(|w| w + 1.0).collect();
        let values = draw(rows, 3.0);
        let old_values: Vec<f32> = values.iter().zip(draw(rows, 0.5)).map(|(v, d)| v + d).collect();
        let targets = draw(rows, 20.0);
        let c = LossCoefs {
            clip: 0.2,
            value_clip,
            value_loss,
            huber_delta: 5.0,
            value_coef: 0.7,
            entropy_coef: 0.05,
        };

        // Behaviour log-probs: the current ones shifted, so that some ratios are clipped.
        let mut old_log_probs = vec![0.0; rows];
        let mut scratch = vec![0.0; a];
        for r in 0..rows {
            let avail: Vec<bool> = unavailable[r * a..(r + 1) * a].iter().map(|m| !m).collect();
            crate::ppo::dist::masked_log_softmax(&logits[r * a..(r + 1) * a], &avail, &mut scratch);
            old_log_probs[r] = scratch[actions[r] as usize] + old_shift[r];
        }

        let device = Device::flex().autodiff();
        let t1 = |v: &[f32]| Tensor::<1>::from_data(TensorData::new(v.to_vec(), [v.len()]), &device);
        let lt = Tensor::<2>::from_data(TensorData::new(logits.clone(), [rows, a]), &device).require_grad();
        let vt = t1(&values).require_grad();
        let mask = Tensor::<2, Bool>::from_data(TensorData::new(unavailable.clone(), [rows, a]), &device);
        let terms = ppo_loss(
            LossInput {
                log_probs: masked_log_probs(lt.clone(), mask),
                actions: Tensor::<2, Int>::from_data(TensorData::new(actions.clone(), [rows, 1]), &device),
                old_log_probs: t1(&old_log_probs),
                advantages: t1(&advantages),
                weights: t1(&weights),
                values: vt.clone(),
                old_values: t1(&old_values),
                targets: t1(&targets),
            },
            &c,
        );
        let scalar = |t: Tensor<1>| t.into_scalar::<f32>();
        let want = [
            scalar(terms.policy.clone()),
            scalar(terms.value.clone()),
            scalar(terms.entropy.clone()),
            scalar(terms.approx_kl.clone()),
            scalar(terms.clip_frac.clone()),
        ];
        let grads = terms.total.backward();
        let want_dl: Vec<f32> = lt.grad(&grads).unwrap().into_data().try_into_vec().unwrap();
        let want_dv: Vec<f32> = vt.grad(&grads).unwrap().into_data().try_into_vec().unwrap();

        let scale = 1.0 / rows as f32;
        let mut sums = LossSums::default();
        let (mut dl, mut dv) = (vec![0.0; rows * a], vec![0.0; rows]);
        let samples = PolicySamples {
            logits: &logits,
            unavailable: &unavailable,
            actions: &actions,
            old_log_probs: &old_log_probs,
            advantages: &advantages,
            weights: &weights,
        };
        policy_grad(&samples, &c, scale, &mut dl, &mut sums);
        let samples =
            ValueSamples { values: &values, old_values: &old_values, targets: &targets, weights: &weights };
        value_grad(&samples, &c, scale, &mut dv, &mut sums);
        let got =
            [sums.policy, sums.value, sums.entropy, sums.approx_kl, sums.clipped].map(|s| s as f32 * scale);
        for (k, (g, w)) in got.iter().zip(want).enumerate() {
            assert!((g - w).abs() < 1e-4 * (1.0 + w.abs()), "term {k}: {g} vs burn {w}");
        }
        assert!(want[4] > 0.1 && want[4] < 0.9, "some ratios clipped, some not: {}", want[4]);
        for (k, (g, w)) in dl.iter().zip(&want_dl).chain(dv.iter().zip(&want_dv)).enumerate() {
            assert!((g - w).abs() < 1e-5 + 1e-4 * w.abs(), "gradient {k}: {g} vs burn {w}");
        }
    }

    /// A sample of weight 0 (EVA-Gen's ρ = 0) moves nothing through the surrogate or the value
    /// loss: its advantage, behaviour log-probability and target change neither the gradients
    /// nor those sums; only the entropy term still acts on its logits.
    #[test]
    fn a_zero_weight_sample_has_no_surrogate_or_value_gradient() {
        let c = LossCoefs {
            clip: 0.2,
            value_clip: Some(0.2),
            value_loss: ValueLoss::Huber,
            huber_delta: 5.0,
            value_coef: 0.7,
            entropy_coef: 0.05,
        };
        let run = |adv: f32, old_lp: f32, target: f32| {
            let (logits, unavailable) = ([0.3, -0.2, 1.0, 0.5, 0.0, -1.0], [false; 6]);
            let weights = [1.0, 0.0];
            let samples = PolicySamples {
                logits: &logits,
                unavailable: &unavailable,
                actions: &[2, 0],
                old_log_probs: &[-1.0, old_lp],
                advantages: &[0.5, adv],
                weights: &weights,
            };
            let (mut dl, mut dv, mut sums) = (vec![0.0; 6], vec![0.0; 2], LossSums::default());
            policy_grad(&samples, &c, 0.5, &mut dl, &mut sums);
            let values = ValueSamples {
                values: &[1.0, 2.0],
                old_values: &[1.1, 2.1],
                targets: &[3.0, target],
                weights: &weights,
            };
            value_grad(&values, &c, 0.5, &mut dv, &mut sums);
            (dl, dv, sums.policy, sums.value)
        };
        let (dl, dv, policy, value) = run(2.0, -0.5, 9.0);
        assert_eq!(dv[1], 0.0);
        assert_eq!(run(-3.0, -2.0, -4.0), (dl.clone(), dv, policy, value));
        // The entropy term alone: the row's gradient is the entropy weight's.
        let p: Vec<f32> = {
            let z: f32 = [0.5f32, 0.0, -1.0].iter().map(|l| l.exp()).sum();
            [0.5f32, 0.0, -1.0].iter().map(|l| l.exp() / z).collect()
        };
        let h: f32 = -p.iter().map(|q| q * q.ln()).sum::<f32>();
        for j in 0..3 {
            let want = 0.05 * 0.5 * p[j] * (p[j].ln() + h);
            assert!((dl[3 + j] - want).abs() < 1e-6, "{} vs {want}", dl[3 + j]);
        }
    }

    #[test]
    fn huber_with_value_clipping_matches_burn() {
        matches_burn(ValueLoss::Huber, Some(0.2));
    }

    #[test]
    fn mse_without_value_clipping_matches_burn() {
        matches_burn(ValueLoss::Mse, None);
    }
}
