//! The PPO objective (Schulman et al. 2017) with MAPPO's value clipping and Huber loss.

use burn::tensor::{Int, Tensor};
use serde::{Deserialize, Serialize};

/// Loss on the value error.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum ValueLoss {
    /// Huber loss with threshold `huber_delta` (MAPPO: 10).
    Huber,
    /// ½·error².
    Mse,
}

/// Coefficients of the PPO objective.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LossCoefs {
    /// Ratio clip ε.
    pub clip: f32,
    /// Value clip range (MAPPO uses ε), `None` for no value clipping.
    pub value_clip: Option<f32>,
    /// Value error loss.
    pub value_loss: ValueLoss,
    /// Huber threshold δ.
    pub huber_delta: f32,
    /// Weight of the value loss.
    pub value_coef: f32,
    /// Weight of the entropy bonus.
    pub entropy_coef: f32,
}

/// One minibatch of B samples, flattened.
pub struct LossInput {
    /// Masked log-probabilities of every action under the current policy, `[B, A]`.
    pub log_probs: Tensor<2>,
    /// Actions taken, `[B, 1]`.
    pub actions: Tensor<2, Int>,
    /// Log-probabilities of the actions under the behaviour policy, `[B]`.
    pub old_log_probs: Tensor<1>,
    /// Advantages, `[B]`.
    pub advantages: Tensor<1>,
    /// Per-sample weights of the surrogate and of the value loss (uniform: all ones), `[B]`.
    pub weights: Tensor<1>,
    /// Current value predictions (normalised), `[B]`.
    pub values: Tensor<1>,
    /// Value predictions at collection time (normalised), `[B]`.
    pub old_values: Tensor<1>,
    /// Value targets (normalised returns), `[B]`.
    pub targets: Tensor<1>,
}

/// The loss terms; `total` is what is minimised, the rest are for logging.
pub struct LossTerms {
    /// `policy + value_coef·value − entropy_coef·entropy`.
    pub total: Tensor<1>,
    /// −mean(w · min(ρA, clip(ρ, 1±ε)·A)).
    pub policy: Tensor<1>,
    /// Mean (clipped) value loss, each sample's term times its weight.
    pub value: Tensor<1>,
    /// Mean policy entropy.
    pub entropy: Tensor<1>,
    /// mean(log π_old − log π), a KL estimate (no gradient).
    pub approx_kl: Tensor<1>,
    /// Fraction of samples whose ratio is outside 1 ± ε (no gradient).
    pub clip_frac: Tensor<1>,
}

fn value_error_loss(err: Tensor<1>, c: &LossCoefs) -> Tensor<1> {
    match c.value_loss {
        ValueLoss::Mse => err.square() * 0.5,
        ValueLoss::Huber => {
            let abs = err.abs();
            let quad = abs.clone().clamp_max(c.huber_delta);
            let lin = abs - quad.clone();
            quad.square() * 0.5 + lin * c.huber_delta
        }
    }
}

/// The PPO loss of one minibatch.
pub fn ppo_loss(x: LossInput, c: &LossCoefs) -> LossTerms {
    let log_prob = x.log_probs.clone().gather(1, x.actions).squeeze_dim::<1>(1);
    let log_ratio = log_prob - x.old_log_probs;
    let ratio = log_ratio.clone().exp();
    let surr1 = ratio.clone() * x.advantages.clone();
    let surr2 = ratio.clone().clamp(1.0 - c.clip, 1.0 + c.clip) * x.advantages;
    let policy = -(surr1.min_pair(surr2) * x.weights.clone()).mean();

    let entropy = -(x.log_probs.clone().exp() * x.log_probs).sum_dim(1).mean();

    let unclipped = value_error_loss(x.values.clone() - x.targets.clone(), c);
    let value = match c.value_clip {
        Some(eps) => {
            let clipped = x.old_values.clone() + (x.values - x.old_values).clamp(-eps, eps);
            unclipped.max_pair(value_error_loss(clipped - x.targets, c))
        }
        None => unclipped,
    };
    let value = (value * x.weights.clone()).mean();

    let total = policy.clone() + value.clone() * c.value_coef - entropy.clone() * c.entropy_coef;
    let approx_kl = (-log_ratio.detach()).mean();
    let clip_frac = (ratio.detach() - 1.0).abs().greater_elem(c.clip).float().mean();
    LossTerms { total, policy, value, entropy, approx_kl, clip_frac }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::ppo::dist::masked_log_probs;
    use burn::tensor::{Bool, Device, TensorData};

    fn t1(v: &[f32], d: &Device) -> Tensor<1> {
        Tensor::from_data(TensorData::new(v.to_vec(), [v.len()]), d)
    }

    fn scalar(t: Tensor<1>) -> f32 {
        t.into_scalar::<f32>()
    }

    #[test]
    fn clipped_surrogate_value_clip_and_entropy_by_hand() {
        let d = Device::flex();
        // Two actions with logits [0, ln 3] → π = [1/4, 3/4]. Two samples, both took action 1
        // (log π = ln 0.75). Old log-probs make ratios 1.5 and 0.5; advantages +1 and +2.
        let logits =
            Tensor::<2>::from_data(TensorData::new(vec![0.0, 3f32.ln(), 0.0, 3f32.ln()], [2, 2]), &d);
        let mask = Tensor::<2, Bool>::from_data(TensorData::new(vec![false; 4], [2, 2]), &d);
        let lp = 0.75f32.ln();
        let input = |weights: &[f32]| LossInput {
            log_probs: masked_log_probs(logits.clone(), mask.clone()),
            actions: Tensor::from_data(TensorData::new(vec![1i64, 1], [2, 1]), &d),
            old_log_probs: t1(&[lp - 1.5f32.ln(), lp - 0.5f32.ln()], &d),
            advantages: t1(&[1.0, 2.0], &d),
            weights: t1(weights, &d),
            values: t1(&[1.0, 0.0], &d),
            old_values: t1(&[0.0, 0.0], &d),
            targets: t1(&[3.0, -1.0], &d),
        };
        let x = input(&[1.0, 1.0]);
        let c = LossCoefs {
            clip: 0.2,
            value_clip: Some(0.2),
            value_loss: ValueLoss::Mse,
            huber_delta: 10.0,
            value_coef: 0.5,
            entropy_coef: 0.1,
        };
        let terms = ppo_loss(x, &c);
        // Sample 0: min(1.5·1, 1.2·1) = 1.2. Sample 1: min(0.5·2, 0.8·2) = 1.0. Policy = −1.1.
        assert!((scalar(terms.policy) + 1.1).abs() < 1e-5);
        // Value: sample 0: unclipped ½(1−3)² = 2, clipped v = 0.2 → ½(2.8)² = 3.92 → 3.92.
        // Sample 1: unclipped ½(0+1)² = 0.5, clipped v = 0 → 0.5. Mean = 2.21.
        assert!((scalar(terms.value) - 2.21).abs() < 1e-5);
        // Entropy of [1/4, 3/4].
        let h = -(0.25f32 * 0.25f32.ln() + 0.75 * 0.75f32.ln());
        assert!((scalar(terms.entropy) - h).abs() < 1e-5);
        assert!((scalar(terms.total) - (-1.1 + 0.5 * 2.21 - 0.1 * h)).abs() < 1e-5);
        assert!((scalar(terms.clip_frac) - 1.0).abs() < 1e-6);
        // approx_kl = mean(old − new) = mean(−ln 1.5, −ln 0.5).
        let kl = 0.5 * (-(1.5f32.ln()) - 0.5f32.ln());
        assert!((scalar(terms.approx_kl) - kl).abs() < 1e-5);
        // Weights 3 and 0.5 scale each sample's surrogate and value term, not the entropy:
        // policy −(3·1.2 + 0.5·1.0)/2 = −2.05, value (3·3.92 + 0.5·0.5)/2 = 6.005.
        let terms = ppo_loss(input(&[3.0, 0.5]), &c);
        assert!((scalar(terms.policy) + 2.05).abs() < 1e-5);
        assert!((scalar(terms.value) - 6.005).abs() < 1e-5);
        assert!((scalar(terms.entropy) - h).abs() < 1e-5);
    }

    #[test]
    fn huber_is_quadratic_then_linear() {
        let d = Device::flex();
        let c = LossCoefs {
            clip: 0.2,
            value_clip: None,
            value_loss: ValueLoss::Huber,
            huber_delta: 1.0,
            value_coef: 1.0,
            entropy_coef: 0.0,
        };
        let l: Vec<f32> = value_error_loss(t1(&[0.5, -3.0, 2.0], &d), &c).into_data().try_into_vec().unwrap();
        // ½·0.25; 1·(3 − ½); 1·(2 − ½).
        assert_eq!(l, vec![0.125, 2.5, 1.5]);
    }
}
