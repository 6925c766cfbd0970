//! The PPO update: epochs of minibatches, through the fused path or burn's autodiff.

use burn::optim::GradientsParams;
use burn::tensor::Tensor;
use rand::seq::SliceRandom;

use super::{LossStats, Trainer};
use crate::error::Error;
use crate::eva::weighted::WeightedSampler;
use crate::ppo::loss::LossCoefs;
use crate::ppo::{MiniBatch, clip_global_norm};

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
    /// KL, clip fraction), the gradients clipped to `max_norm`, and the norm before clipping.
    pub(super) fn autodiff_gradients(
        &self,
        mb: &MiniBatch,
        max_norm: f32,
    ) -> ([f32; 6], GradientsParams, f32) {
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
        let mut grads = GradientsParams::from_grads(terms.total.backward(), &self.model);
        let grad_norm = clip_global_norm(&mut grads, &self.model, max_norm);
        (scalars.try_into().expect("six loss terms"), grads, grad_norm)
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
        let mut units: Vec<(usize, usize)> =
            (0..d.steps / len).flat_map(|c| (0..d.envs).map(move |e| (c, e))).collect();
        let per_batch = units.len().div_ceil(p.minibatches);
        let drawn = sampling.map(|w| {
            let unit_w: Vec<f32> = units.iter().map(|&(c, e)| w[self.rollout.index(c * len, e, 0)]).collect();
            WeightedSampler::new(&unit_w)
        });
        let coefs = self.coefs();
        let mut sum = [0.0f64; 6];
        let mut count = 0;
        for _ in 0..p.epochs {
            let order: Vec<(usize, usize)> = match &drawn {
                Some(sampler) => {
                    sampler.sample_n(units.len(), &mut self.rng).into_iter().map(|k| units[k]).collect()
                }
                None => {
                    units.shuffle(&mut self.rng);
                    units.clone()
                }
            };
            for chunk in order.chunks(per_batch) {
                let max_norm = p.max_grad_norm as f32;
                let (scalars, grads, grad_norm) = match &mut self.fused {
                    Some(f) => {
                        let (sums, samples) =
                            f.gradients(&self.rollout, chunk, len, &old_values, &targets, &coefs);
                        let mut grads = GradientsParams::new();
                        let norm = f.clip_and_register(max_norm, &self.device, &mut grads);
                        (sums.means(samples, &coefs), grads, norm)
                    }
                    None => {
                        let mb = MiniBatch::gather(
                            &self.rollout,
                            chunk,
                            len,
                            &old_values,
                            &targets,
                            &self.train_device,
                        );
                        self.autodiff_gradients(&mb, max_norm)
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
