//! Categorical policies over available actions: masked log-softmax, sampling and greedy
//! choice, on plain slices (acting) and on tensors (the loss).

use burn::tensor::{Bool, Tensor, activation};
use rand::Rng;

use crate::envs::EnvRng;

/// The logit given to unavailable actions: exp of it underflows to exactly 0 in f32.
pub const MASKED_LOGIT: f32 = -1e9;

/// Writes `log softmax(logits)` over the available actions into `out`; unavailable actions get
/// `-inf`. If no action is available every entry is `-inf`.
pub fn masked_log_softmax(logits: &[f32], avail: &[bool], out: &mut [f32]) {
    let max =
        logits.iter().zip(avail).filter(|(_, ok)| **ok).map(|(l, _)| *l).fold(f32::NEG_INFINITY, f32::max);
    let sum: f32 = logits.iter().zip(avail).filter(|(_, ok)| **ok).map(|(l, _)| (l - max).exp()).sum();
    let log_z = max + sum.ln();
    for ((o, l), ok) in out.iter_mut().zip(logits).zip(avail) {
        *o = if *ok { l - log_z } else { f32::NEG_INFINITY };
    }
}

/// Samples an action from log-probabilities `logp` (inverse CDF); returns it and its log-prob.
pub fn sample(logp: &[f32], rng: &mut EnvRng) -> (usize, f32) {
    let u: f32 = rng.random();
    let mut acc = 0.0;
    let mut last = 0;
    for (a, lp) in logp.iter().enumerate() {
        if lp.is_finite() {
            acc += lp.exp();
            last = a;
            if u < acc {
                return (a, *lp);
            }
        }
    }
    (last, logp[last])
}

/// The most probable action (the first on ties).
pub fn greedy(logp: &[f32]) -> usize {
    logp.iter()
        .enumerate()
        .fold((0, f32::NEG_INFINITY), |best, (a, &l)| if l > best.1 { (a, l) } else { best })
        .0
}

/// Masked log-probabilities of a batch of logits `[.., A]`; `unavailable` is true where an
/// action is illegal. Illegal actions get a log-probability of about −1e9 and no gradient.
pub fn masked_log_probs<const D: usize>(logits: Tensor<D>, unavailable: Tensor<D, Bool>) -> Tensor<D> {
    activation::log_softmax(logits.mask_fill(unavailable, MASKED_LOGIT), D - 1)
}

#[cfg(test)]
mod tests {
    use super::*;
    use burn::tensor::{Device, TensorData};
    use rand::SeedableRng;

    #[test]
    fn masked_softmax_matches_hand_computation() {
        // Logits [1, 2, 3] with action 1 masked: softmax over {1, 3} = [1/(1+e²), e²/(1+e²)].
        let mut out = [0.0; 3];
        masked_log_softmax(&[1.0, 2.0, 3.0], &[true, false, true], &mut out);
        let e2 = 2f32.exp();
        assert!((out[0] - (1.0 / (1.0 + e2)).ln()).abs() < 1e-6);
        assert_eq!(out[1], f32::NEG_INFINITY);
        assert!((out[2] - (e2 / (1.0 + e2)).ln()).abs() < 1e-6);
        assert_eq!(greedy(&out), 2);

        let device = Device::flex();
        let logits = Tensor::<2>::from_data(TensorData::new(vec![1.0f32, 2.0, 3.0], [1, 3]), &device);
        let mask = Tensor::<2, Bool>::from_data(TensorData::new(vec![false, true, false], [1, 3]), &device);
        let t: Vec<f32> = masked_log_probs(logits, mask).into_data().try_into_vec().unwrap();
        assert!((t[0] - out[0]).abs() < 1e-6 && (t[2] - out[2]).abs() < 1e-6);
        assert!(t[1] < -1e8);
    }

    #[test]
    fn sampling_never_picks_masked_actions_and_follows_probabilities() {
        let mut rng = EnvRng::seed_from_u64(5);
        let mut logp = [0.0; 4];
        masked_log_softmax(&[0.0, 0.0, 1.0f32.ln() + 2f32.ln(), 9.0], &[true, true, true, false], &mut logp);
        let mut counts = [0usize; 4];
        for _ in 0..40_000 {
            let (a, lp) = sample(&logp, &mut rng);
            assert_eq!(lp, logp[a]);
            counts[a] += 1;
        }
        assert_eq!(counts[3], 0);
        // p = [1/4, 1/4, 1/2].
        assert!((counts[2] as f32 / 40_000.0 - 0.5).abs() < 0.01, "{counts:?}");
    }
}
