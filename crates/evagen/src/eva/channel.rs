//! The communication channel of the Collaborative Information Bottleneck (the paper's
//! Eqs. 16–17; docs/method.md §4.2): messages quantised to `msg_bits` bits per dimension under a
//! per-step bit budget B, lost with probability p per (sender, receiver) pair, optionally
//! corrupted by Gaussian noise, and aggregated into each agent's context
//! c_i = [mean of the messages received from N(i) ∪ {i}, fraction received].

use burn::tensor::Tensor;
use rand::Rng;
use rand_distr::{Distribution, StandardNormal};

/// Message range: a message dimension is clipped to ±this before quantisation (±3 standard
/// deviations of the N(0, I) prior that the VIB loss pulls messages towards).
pub const MESSAGE_RANGE: f32 = 3.0;

/// Bits sent by all agents in one step: Σ_i bits(u_i) = N · msg_dim · msg_bits (Eq. 16).
pub fn bits_per_step(n_agents: usize, msg_dim: usize, msg_bits: u32) -> usize {
    n_agents * msg_dim * msg_bits as usize
}

/// Checks the bandwidth constraint Σ_i bits(u_i) ≤ B, naming the numbers when it fails.
pub fn check_budget(
    n_agents: usize,
    msg_dim: usize,
    msg_bits: u32,
    budget_bits: usize,
) -> Result<(), String> {
    let used = bits_per_step(n_agents, msg_dim, msg_bits);
    if msg_bits == 0 {
        return Err(format!(
            "{n_agents} agents × {msg_dim} dims leave less than one bit per message dimension of B = {budget_bits}"
        ));
    }
    if msg_bits > 16 {
        return Err(format!("msg_bits must lie in 1..=16, got {msg_bits}"));
    }
    if used > budget_bits {
        return Err(format!(
            "messages need {n_agents} agents × {msg_dim} dims × {msg_bits} bits = {used} bits per step, over the bandwidth budget B = {budget_bits}"
        ));
    }
    Ok(())
}

/// Rounds `x` to the nearest of 2^bits evenly spaced levels on [−MESSAGE_RANGE, MESSAGE_RANGE].
pub fn quantise(x: f32, bits: u32) -> f32 {
    let levels = ((1u32 << bits) - 1) as f32;
    let unit = (x.clamp(-MESSAGE_RANGE, MESSAGE_RANGE) + MESSAGE_RANGE) / (2.0 * MESSAGE_RANGE);
    (unit * levels).round() / levels * 2.0 * MESSAGE_RANGE - MESSAGE_RANGE
}

/// A lossy, noisy broadcast channel.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Channel {
    /// Probability that a message from one agent fails to reach another.
    pub drop_prob: f32,
    /// Std of Gaussian corruption added to every received message dimension.
    pub noise_std: f32,
}

impl Channel {
    /// Length of one agent's context for messages of `msg_dim` dimensions.
    pub fn context_dim(msg_dim: usize) -> usize {
        msg_dim + 1
    }

    /// Draws which of `r`'s N(N−1) transmissions arrive and their corruption, filling `r`.
    /// Returns how many were dropped.
    pub fn transmit(&self, rng: &mut impl Rng, r: &mut Reception) -> usize {
        let (n, d) = (r.fraction.len(), r.noise.len() / r.fraction.len());
        let mut dropped = 0;
        r.pair_noise.fill(0.0);
        for i in 0..n {
            let (mix, noise) = (&mut r.mix[i * n..(i + 1) * n], &mut r.noise[i * d..(i + 1) * d]);
            mix.fill(0.0);
            noise.fill(0.0);
            mix[i] = 1.0;
            for j in (0..n).filter(|&j| j != i) {
                if rng.random::<f32>() < self.drop_prob {
                    dropped += 1;
                    continue;
                }
                mix[j] = 1.0;
                let pair = &mut r.pair_noise[(i * n + j) * d..(i * n + j + 1) * d];
                for (m, p) in noise.iter_mut().zip(pair) {
                    let e: f32 = if self.noise_std > 0.0 { StandardNormal.sample(rng) } else { 0.0 };
                    *p = self.noise_std * e;
                    *m += *p;
                }
            }
            let received: f32 = mix.iter().sum();
            mix.iter_mut().for_each(|m| *m /= received);
            noise.iter_mut().for_each(|m| *m /= received);
            r.fraction[i] = received / n as f32;
        }
        dropped
    }
}

/// What one env's broadcast delivered, so that contexts can be rebuilt from fresh messages:
/// receiver i's context is Σ_j mix[i][j]·u_j + noise[i] and its fraction received.
#[derive(Debug, Clone, PartialEq)]
pub struct Reception {
    /// `[N × N]`: 1/received for each message receiver i got (its own included), else 0.
    pub mix: Vec<f32>,
    /// `[N × d]`: the corruption of the received messages, already averaged.
    pub noise: Vec<f32>,
    /// `[N]`: fraction of the N messages received.
    pub fraction: Vec<f32>,
    /// `[N × N × d]`: the corruption of the message receiver i got from sender j (zero for its
    /// own and for lost ones), for messengers that weigh senders one by one.
    pub pair_noise: Vec<f32>,
}

impl Reception {
    /// An empty reception of N agents with d-dimensional messages.
    pub fn new(n: usize, d: usize) -> Self {
        Reception {
            mix: vec![0.0; n * n],
            noise: vec![0.0; n * d],
            fraction: vec![0.0; n],
            pair_noise: vec![0.0; n * n * d],
        }
    }

    /// Every receiver's context `[N × (d + 1)]` (message mean, fraction received) for the
    /// messages `[N × d]`.
    pub fn aggregate(&self, messages: &[f32], out: &mut [f32]) {
        let n = self.fraction.len();
        let d = self.noise.len() / n;
        for (i, ctx) in out.chunks_exact_mut(d + 1).enumerate() {
            let (mean, count) = ctx.split_at_mut(d);
            mean.copy_from_slice(&self.noise[i * d..(i + 1) * d]);
            for (j, &a) in self.mix[i * n..(i + 1) * n].iter().enumerate().filter(|(_, a)| **a > 0.0) {
                for (m, &u) in mean.iter_mut().zip(&messages[j * d..(j + 1) * d]) {
                    *m += a * u;
                }
            }
            count[0] = self.fraction[i];
        }
    }
}

/// [`quantise`] on a tensor, with the straight-through gradient (identity; Bengio, Léonard &
/// Courville 2013), so that a deterministic messenger can be trained through its quantised
/// messages.
pub fn quantise_straight_through(x: Tensor<2>, bits: u32) -> Tensor<2> {
    let levels = ((1u32 << bits) - 1) as f32;
    let r = MESSAGE_RANGE;
    let q = ((x.clone().clamp(-r, r) + r) / (2.0 * r) * levels).round() / levels * (2.0 * r) - r;
    x.clone() + (q - x).detach()
}

#[cfg(test)]
mod tests {
    use super::*;
    use evagen_envs::env_rng;

    impl Channel {
        /// Broadcasts one env's messages `[N × d]`, writes every agent's context
        /// `[N × (d + 1)]` and returns how many transmissions were dropped.
        fn contexts(&self, messages: &[f32], d: usize, rng: &mut impl Rng, out: &mut [f32]) -> usize {
            let mut r = Reception::new(messages.len() / d, d);
            let dropped = self.transmit(rng, &mut r);
            r.aggregate(messages, out);
            dropped
        }
    }

    #[test]
    fn budget_is_checked_with_a_clear_message() {
        assert_eq!(bits_per_step(3, 4, 8), 96);
        assert!(check_budget(3, 4, 8, 96).is_ok());
        let err = check_budget(3, 4, 8, 95).unwrap_err();
        assert!(err.contains("96 bits") && err.contains("B = 95"), "{err}");
        assert!(check_budget(3, 4, 0, 1000).is_err());
    }

    #[test]
    fn quantisation_uses_2_to_the_bits_levels() {
        for bits in [1u32, 2, 4] {
            let mut levels: Vec<f32> = (-400..=400).map(|i| quantise(i as f32 / 100.0, bits)).collect();
            levels.dedup();
            assert_eq!(levels.len(), 1 << bits, "{bits} bits");
        }
        assert_eq!(quantise(10.0, 3), MESSAGE_RANGE);
        assert!((quantise(0.123, 12) - 0.123).abs() < 2.0 * MESSAGE_RANGE / 4095.0);
    }

    #[test]
    fn straight_through_quantiser_rounds_forward_and_passes_gradients_back() {
        use burn::tensor::{Device, TensorData};
        let device = Device::flex().autodiff();
        let xs = vec![-4.0f32, -0.3, 0.0, 0.123, 1.7, 2.9];
        let x = Tensor::<2>::from_data(TensorData::new(xs.clone(), [2, 3]), &device).require_grad();
        let q = quantise_straight_through(x.clone(), 3);
        let got: Vec<f32> = q.clone().into_data().convert::<f32>().try_into_vec().unwrap();
        for (g, x) in got.iter().zip(&xs) {
            assert!((g - quantise(*x, 3)).abs() < 1e-6, "{g} vs {}", quantise(*x, 3));
        }
        let grads = (q * 2.0).sum().backward();
        let dx: Vec<f32> = x.grad(&grads).unwrap().into_data().convert::<f32>().try_into_vec().unwrap();
        assert_eq!(dx, vec![2.0; 6]);
    }

    #[test]
    fn reception_rebuilds_the_contexts_of_new_messages() {
        let ch = Channel { drop_prob: 0.4, noise_std: 0.3 };
        let (n, d) = (3, 2);
        let msgs: Vec<f32> = (0..n * d).map(|v| v as f32 * 0.5 - 1.0).collect();
        let mut direct = vec![0.0; n * (d + 1)];
        let dropped = ch.contexts(&msgs, d, &mut env_rng(5, 2), &mut direct);
        let mut r = Reception::new(n, d);
        assert_eq!(ch.transmit(&mut env_rng(5, 2), &mut r), dropped);
        let mut rebuilt = vec![0.0; n * (d + 1)];
        r.aggregate(&msgs, &mut rebuilt);
        for (a, b) in direct.iter().zip(&rebuilt) {
            assert!((a - b).abs() < 1e-6, "{direct:?} vs {rebuilt:?}");
        }
        for i in 0..n {
            let row = &r.mix[i * n..(i + 1) * n];
            assert!((row.iter().sum::<f32>() - 1.0).abs() < 1e-6 && row[i] > 0.0, "{row:?}");
        }
    }

    #[test]
    fn lossless_channel_averages_every_message() {
        let ch = Channel { drop_prob: 0.0, noise_std: 0.0 };
        let msgs = [1.0, 2.0, 3.0, 4.0, 5.0, 6.0]; // 3 agents × 2 dims
        let mut out = [0.0; 9];
        assert_eq!(ch.contexts(&msgs, 2, &mut env_rng(0, 0), &mut out), 0);
        for ctx in out.chunks_exact(3) {
            assert_eq!(ctx, &[3.0, 4.0, 1.0]);
        }
    }

    #[test]
    fn dead_channel_leaves_only_the_own_message() {
        let ch = Channel { drop_prob: 1.0, noise_std: 0.0 };
        let msgs = [1.0, 2.0, 3.0, 4.0];
        let mut out = [0.0; 6];
        assert_eq!(ch.contexts(&msgs, 2, &mut env_rng(0, 0), &mut out), 2);
        assert_eq!(out, [1.0, 2.0, 0.5, 3.0, 4.0, 0.5]);
    }

    #[test]
    fn drops_happen_at_rate_p_binomial_test() {
        let ch = Channel { drop_prob: 0.3, noise_std: 0.0 };
        let (n, d) = (4, 1);
        let msgs = vec![0.5; n * d];
        let mut out = vec![0.0; n * 2];
        let mut rng = env_rng(9, 1);
        let trials_per_call = n * (n - 1);
        let calls = 5_000;
        let dropped: usize = (0..calls).map(|_| ch.contexts(&msgs, d, &mut rng, &mut out)).sum();
        let trials = (calls * trials_per_call) as f64;
        let (mean, std) = (trials * 0.3, (trials * 0.3 * 0.7).sqrt());
        assert!(
            (dropped as f64 - mean).abs() < 4.0 * std,
            "dropped {dropped} of {trials}, expected {mean} ± {std}"
        );
    }

    #[test]
    fn corruption_has_the_configured_std() {
        let ch = Channel { drop_prob: 0.0, noise_std: 0.5 };
        let mut rng = env_rng(4, 4);
        let mut out = [0.0; 4];
        let samples: Vec<f32> = (0..20_000)
            .map(|_| {
                ch.contexts(&[0.0, 0.0], 1, &mut rng, &mut out);
                // Agent 0's context is (own 0 + corrupted 0) / 2.
                out[0] * 2.0
            })
            .collect();
        let var = samples.iter().map(|x| x * x).sum::<f32>() / samples.len() as f32;
        assert!((var.sqrt() - 0.5).abs() < 0.02, "std {}", var.sqrt());
    }
}
