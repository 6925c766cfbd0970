//! The PPO update: epochs of minibatches, through the fused path or burn's autodiff.

use burn::optim::GradientsParams;
use burn::tensor::Tensor;
use rand::seq::SliceRandom;

use super::{LossStats, Trainer};
use crate::envs::EnvRng;
use crate::error::Error;
use crate::eva::weighted::WeightedSampler;
use crate::ppo::loss::LossCoefs;
use crate::ppo::{Dims, MiniBatch, clip_global_norm};

/// The update's units — `(chunk, env)` sequences of `len` steps — and their order in each
/// epoch: a fresh shuffle, or, with per-sample sampling weights, as many draws with
/// replacement ∝ the weight of each unit's first sample.
struct UnitOrder {
    units: Vec<(usize, usize)>,
    sampler: Option<WeightedSampler>,
}

impl UnitOrder {
    fn new(d: Dims, len: usize, sampling: Option<&[f32]>) -> Self {
        let units: Vec<(usize, usize)> =
            (0..d.steps / len).flat_map(|c| (0..d.envs).map(move |e| (c, e))).collect();
        let sampler = sampling.map(|w| {
            let first = |&(c, e): &(usize, usize)| w[(c * len * d.envs + e) * d.agents];
            WeightedSampler::new(&units.iter().map(first).collect::<Vec<_>>())
        });
        UnitOrder { units, sampler }
    }

    fn epoch(&mut self, rng: &mut EnvRng) -> Vec<(usize, usize)> {
        match &self.sampler {
            Some(sampler) => {
                sampler.sample_n(self.units.len(), rng).into_iter().map(|k| self.units[k]).collect()
            }
            None => {
                self.units.shuffle(rng);
                self.units.clone()
            }
        }
    }
}

impl Trainer {
    /// The coefficients of the PPO objective.
    pub(super) fn coefs(&self) -> LossCoefs {
        let p = &self.config.ppo;
        LossCoefs {
            clip: p.clip as f32,
            value_clip: p.value_clip.then_some(p.clip as f32),
            value_loss: p.value_loss,
            huber_delta: p.huber_delta as f32,
            value_coef: p.value_coef as f32,
            entropy_coef: p.entropy_coef as f32,
        }
    }

    /// burn's autodiff of one minibatch's loss: the loss means (total, policy, value, entropy,
    /// KL, clip fraction), the gradients clipped to `max_norm`, the norm before clipping, and,
    /// when the extension wants them, the gradients with respect to the actor inputs.
    pub(super) fn autodiff_gradients(
        &self,
        mb: &MiniBatch,
        max_norm: f32,
    ) -> ([f32; 6], GradientsParams, f32, Option<Vec<f32>>) {
        let terms = self.loss(mb);
        let scalars: Vec<f32> = Tensor::cat(
            vec![
                terms.total.clone(),
                terms.policy,
                terms.value,
                terms.entropy,
                terms.approx_kl,
                terms.clip_frac,
            ],
            0,
        )
        .into_data()
        .try_into_vec()
        .expect("f32 losses");
        let grads = terms.total.backward();
        let d_input = self.ext.wants_input_gradients().then(|| {
            let d = mb.actor_in.grad(&grads).expect("the actor inputs require a gradient");
            d.into_data().convert::<f32>().try_into_vec().expect("f32 gradient")
        });
        let mut grads = GradientsParams::from_grads(grads, &self.model);
        let grad_norm = clip_global_norm(&mut grads, &self.model, max_norm);
        (scalars.try_into().expect("six loss terms"), grads, grad_norm, d_input)
    }

    /// The PPO loss terms of one minibatch under the current model, with the aux term.
    pub(super) fn loss(&self, mb: &MiniBatch) -> crate::ppo::loss::LossTerms {
        let mut terms = self.model.loss(mb, &self.coefs());
        if let Some(aux) = self.ext.aux_loss(mb) {
            terms.total = terms.total + aux;
        }
        terms
    }

    /// PPO epochs over the current rollout: each epoch a shuffle of the rollout's units, or,
    /// with per-sample `sampling` weights (EVA-Gen's D_val), as many units drawn with
    /// replacement ∝ the weight of their first sample (EVA-Gen's w depends on the state only, so
    /// every agent of a step has the same).
    pub(super) fn update(&mut self, sampling: Option<&[f32]>) -> Result<LossStats, Error> {
        let p = self.config.ppo.clone();
        if let Some(vn) = &mut self.value_norm {
            vn.update(&self.rollout.returns);
        }
        let norm = |x: &f32| self.value_norm.as_ref().map_or(*x, |vn| vn.normalize(*x));
        let old_values: Vec<f32> = self.rollout.values.iter().map(norm).collect();
        let targets: Vec<f32> = self.rollout.returns.iter().map(norm).collect();
        if p.advantage_norm {
            self.rollout.normalize_advantages();
        }
        let d = self.rollout.dims;
        let len = if d.hidden > 0 { self.config.network.chunk_len } else { 1 };
        let mut order = UnitOrder::new(d, len, sampling);
        let per_batch = order.units.len().div_ceil(p.minibatches);
        let coefs = self.coefs();
        let input_grads = self.ext.wants_input_gradients();
        let mut sum = [0.0f64; 6];
        let mut count = 0;
        for _ in 0..p.epochs {
            for chunk in order.epoch(&mut self.rng).chunks(per_batch) {
                let max_norm = p.max_grad_norm as f32;
                let (scalars, grads, grad_norm) = match &mut self.fused {
                    Some(f) => {
                        let (sums, samples) = f.gradients(
                            &self.rollout,
                            chunk,
                            len,
                            &old_values,
                            &targets,
                            &coefs,
                            input_grads,
                        );
                        let mut grads = GradientsParams::new();
                        let norm = f.clip_and_register(max_norm, &self.device, &mut grads);
                        if input_grads {
                            let inputs = f.input_gradients();
                            self.ext.input_gradients(&inputs.samples, &inputs.d_input, &mut self.rollout)?;
                        }
                        (sums.means(samples, &coefs), grads, norm)
                    }
                    None => {
                        let mut mb = MiniBatch::gather(
                            &self.rollout,
                            chunk,
                            len,
                            &old_values,
                            &targets,
                            &self.train_device,
                        );
                        if input_grads {
                            mb.actor_in = mb.actor_in.require_grad();
                        }
                        let (scalars, grads, norm, d_input) = self.autodiff_gradients(&mb, max_norm);
                        if let Some(d) = d_input {
                            self.ext.input_gradients(&mb.samples, &d, &mut self.rollout)?;
                        }
                        (scalars, grads, norm)
                    }
                };
                for (name, value) in ["total", "policy", "value", "entropy"].iter().zip(&scalars) {
                    if !value.is_finite() {
                        return Err(Error::NonFiniteLoss {
                            loss: name,
                            value: *value,
                            step: self.env_steps,
                            last_checkpoint: None,
                        });
                    }
                }
                if !grad_norm.is_finite() {
                    return Err(Error::NonFiniteLoss {
                        loss: "gradient",
                        value: grad_norm,
                        step: self.env_steps,
                        last_checkpoint: None,
                    });
                }
                self.model = self.optim.step(p.lr, self.model.clone(), grads);
                self.refresh_fused();
                self.ext.after_optimizer_step(&self.model)?;
                for (acc, v) in sum.iter_mut().zip(scalars[1..].iter().chain([&grad_norm])) {
                    *acc += f64::from(*v);
                }
                count += 1;
            }
        }
        let mean = |k: usize| (sum[k] / f64::from(count)) as f32;
        Ok(LossStats {
            policy: mean(0),
            value: mean(1),
            entropy: mean(2),
            approx_kl: mean(3),
            clip_frac: mean(4),
            grad_norm: mean(5),
        })
    }
}

#[cfg(test)]
mod tests {
    use rand::SeedableRng;

    use super::*;

    const DIMS: Dims =
        Dims { steps: 8, envs: 3, agents: 2, actor_in: 1, critic_in: 1, actions: 2, hidden: 4 };

    #[test]
    fn without_weights_each_epoch_is_a_permutation_of_the_units() {
        let mut order = UnitOrder::new(DIMS, 2, None);
        let mut rng = EnvRng::seed_from_u64(1);
        let (a, b) = (order.epoch(&mut rng), order.epoch(&mut rng));
        assert_ne!(a, b, "a fresh shuffle each epoch");
        for mut epoch in [a, b] {
            epoch.sort_unstable();
            let all: Vec<(usize, usize)> = (0..4).flat_map(|c| (0..3).map(move |e| (c, e))).collect();
            assert_eq!(epoch, all);
        }
    }

    /// Units are drawn ∝ the weight of their first sample (χ² over 12 units, 11 degrees of
    /// freedom: 31.3 is the 0.1% critical value); the other samples' weights do not matter.
    #[test]
    fn with_weights_units_are_drawn_in_proportion_to_their_first_samples_weight() {
        let len = 2;
        let mut w = vec![100.0f32; DIMS.samples()];
        let mut expected = vec![0.0f64; 12];
        for c in 0..4 {
            for e in 0..3 {
                let unit = c * 3 + e;
                w[(c * len * DIMS.envs + e) * DIMS.agents] = (unit + 1) as f32;
                expected[unit] = (unit + 1) as f64;
            }
        }
        let total: f64 = expected.iter().sum();
        let mut order = UnitOrder::new(DIMS, len, Some(&w));
        let mut rng = EnvRng::seed_from_u64(2);
        let mut counts = vec![0usize; 12];
        let epochs = 2000;
        for _ in 0..epochs {
            for (c, e) in order.epoch(&mut rng) {
                counts[c * 3 + e] += 1;
            }
        }
        let n = (epochs * 12) as f64;
        let chi2: f64 = counts
            .iter()
            .zip(&expected)
            .map(|(&o, &p)| {
                let want = n * p / total;
                (o as f64 - want).powi(2) / want
            })
            .sum();
        assert!(chi2 < 31.3, "χ² = {chi2}: {counts:?}");
    }
}
