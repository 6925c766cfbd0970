//! The PPO core: rollout storage, GAE, value normalisation, the clipped objective and the
//! minibatches the update trains on.

pub mod dist;
pub mod fused;
pub mod gae;
pub mod loss;
pub mod loss_grad;
pub mod storage;

use burn::module::{Module, ParamId, list_param_ids};
use burn::optim::GradientsParams;
use burn::tensor::{Bool, Device, Int, Tensor, TensorData};

pub use gae::ValueNorm;
pub use storage::{Dims, Rollout};

use crate::nn::Recurrence;
use dist::masked_log_probs;
use loss::{LossCoefs, LossInput, LossTerms, ppo_loss};

/// The tensors of one minibatch: `B` sequences of `L` steps for all `N` agents, agent-major
/// (row `(i·L + l)·B + b`). Without a GRU, `L = 1` and the sequences are single samples.
pub struct MiniBatch {
    /// Actor inputs `[N, L·B, Fa]`.
    pub actor_in: Tensor<3>,
    /// Critic inputs `[N, L·B, Fc]`.
    pub critic_in: Tensor<3>,
    /// True where an action was unavailable, `[N·L·B, A]`.
    pub unavailable: Tensor<2, Bool>,
    /// Actions `[N·L·B, 1]`.
    pub actions: Tensor<2, Int>,
    /// Behaviour log-probabilities `[N·L·B]`.
    pub old_log_probs: Tensor<1>,
    /// Advantages `[N·L·B]`.
    pub advantages: Tensor<1>,
    /// Surrogate and value-loss weights `[N·L·B]`.
    pub weights: Tensor<1>,
    /// Normalised old values `[N·L·B]`.
    pub old_values: Tensor<1>,
    /// Normalised returns `[N·L·B]`.
    pub targets: Tensor<1>,
    /// GRU context of the actor and the critic (with a GRU only).
    pub recurrence: Option<(Recurrence, Recurrence)>,
    /// The rollout sample of every row `[N·L·B]`.
    pub samples: Vec<usize>,
}

/// One minibatch gathered on the host from a rollout, rows agent-major as in [`MiniBatch`];
/// its buffers are reused from one minibatch to the next.
#[derive(Debug, Default)]
pub struct HostBatch {
    /// Actor inputs `[N·L·B × Fa]`.
    pub actor_in: Vec<f32>,
    /// Critic inputs `[N·L·B × Fc]`.
    pub critic_in: Vec<f32>,
    /// True where an action was unavailable, `[N·L·B × A]`.
    pub unavailable: Vec<bool>,
    /// Actions `[N·L·B]`.
    pub actions: Vec<i64>,
    /// Behaviour log-probabilities.
    pub old_log_probs: Vec<f32>,
    /// Advantages.
    pub advantages: Vec<f32>,
    /// Surrogate and value-loss weights.
    pub weights: Vec<f32>,
    /// Normalised old values.
    pub old_values: Vec<f32>,
    /// Normalised returns.
    pub targets: Vec<f32>,
    /// Actor GRU state before each sequence `[N × B × H]`.
    pub actor_h0: Vec<f32>,
    /// Critic GRU state before each sequence `[N × B × H]`.
    pub critic_h0: Vec<f32>,
    /// 0 where a row starts an episode, else 1 `[N·L·B]`.
    pub keep: Vec<f32>,
    /// The rollout sample of every row `[N·L·B]`.
    pub samples: Vec<usize>,
}

impl HostBatch {
    /// Gathers the sequences `units` (pairs of chunk index and env) of `rollout` with chunk
    /// length `len`; `old_values` and `targets` are the normalised values and returns.
    pub fn fill(
        &mut self,
        rollout: &Rollout,
        units: &[(usize, usize)],
        len: usize,
        old_values: &[f32],
        targets: &[f32],
    ) {
        let d = rollout.dims;
        for v in [
            &mut self.actor_in,
            &mut self.critic_in,
            &mut self.old_log_probs,
            &mut self.advantages,
            &mut self.weights,
            &mut self.old_values,
            &mut self.targets,
            &mut self.actor_h0,
            &mut self.critic_h0,
            &mut self.keep,
        ] {
            v.clear();
        }
        self.unavailable.clear();
        self.actions.clear();
        self.samples.clear();
        for i in 0..d.agents {
            for &(c, e) in units {
                let k = rollout.index(c * len, e, i);
                self.actor_h0.extend_from_slice(&rollout.actor_h[k * d.hidden..(k + 1) * d.hidden]);
                self.critic_h0.extend_from_slice(&rollout.critic_h[k * d.hidden..(k + 1) * d.hidden]);
            }
            for l in 0..len {
                for &(c, e) in units {
                    let t = c * len + l;
                    let k = rollout.index(t, e, i);
                    self.actor_in.extend_from_slice(&rollout.actor_in[k * d.actor_in..(k + 1) * d.actor_in]);
                    self.critic_in
                        .extend_from_slice(&rollout.critic_in[k * d.critic_in..(k + 1) * d.critic_in]);
                    self.unavailable
                        .extend(rollout.avail[k * d.actions..(k + 1) * d.actions].iter().map(|ok| !ok));
                    self.actions.push(rollout.actions[k] as i64);
                    self.samples.push(k);
                    self.old_log_probs.push(rollout.log_probs[k]);
                    self.advantages.push(rollout.advantages[k]);
                    self.weights.push(rollout.weights[k]);
                    self.old_values.push(old_values[k]);
                    self.targets.push(targets[k]);
                    self.keep.push(if rollout.starts[t * d.envs + e] { 0.0 } else { 1.0 });
                }
            }
        }
    }
}

impl MiniBatch {
    /// Gathers the sequences `units` of `rollout` (see [`HostBatch::fill`]) as tensors on
    /// `device`.
    pub fn gather(
        rollout: &Rollout,
        units: &[(usize, usize)],
        len: usize,
        old_values: &[f32],
        targets: &[f32],
        device: &Device,
    ) -> MiniBatch {
        let d = rollout.dims;
        let (n, b) = (d.agents, units.len());
        let rows = n * len * b;
        let mut g = HostBatch::default();
        g.fill(rollout, units, len, old_values, targets);
        let t1 = |v: Vec<f32>| Tensor::<1>::from_data(TensorData::new(v, [rows]), device);
        let t3 = |v: Vec<f32>, f: usize| Tensor::<3>::from_data(TensorData::new(v, [n, len * b, f]), device);
        let recurrence = (d.hidden > 0).then(|| {
            let h0 = |v: Vec<f32>| Tensor::<3>::from_data(TensorData::new(v, [n, b, d.hidden]), device);
            let keep = t3(g.keep.clone(), 1);
            (
                Recurrence { h0: h0(g.actor_h0), keep: keep.clone(), len },
                Recurrence { h0: h0(g.critic_h0), keep, len },
            )
        });
        MiniBatch {
            actor_in: t3(g.actor_in, d.actor_in),
            critic_in: t3(g.critic_in, d.critic_in),
            unavailable: Tensor::from_data(TensorData::new(g.unavailable, [rows, d.actions]), device),
            actions: Tensor::from_data(TensorData::new(g.actions, [rows, 1]), device),
            old_log_probs: t1(g.old_log_probs),
            advantages: t1(g.advantages),
            weights: t1(g.weights),
            old_values: t1(g.old_values),
            targets: t1(g.targets),
            recurrence,
            samples: g.samples,
        }
    }

    /// The PPO loss terms of this minibatch for the networks' outputs: `logits [N, L·B, A]`
    /// and `values [N, L·B, 1]` (burn's autodiff path).
    pub fn loss(&self, logits: Tensor<3>, values: Tensor<3>, coefs: &LossCoefs) -> LossTerms {
        let [n, rows, a] = logits.dims();
        let log_probs = masked_log_probs(logits.reshape([n * rows, a]), self.unavailable.clone());
        ppo_loss(
            LossInput {
                log_probs,
                actions: self.actions.clone(),
                old_log_probs: self.old_log_probs.clone(),
                advantages: self.advantages.clone(),
                weights: self.weights.clone(),
                values: values.reshape([n * rows]),
                old_values: self.old_values.clone(),
                targets: self.targets.clone(),
            },
            coefs,
        )
    }
}

/// Scales all gradients of `module` together so that their global L2 norm is at most
/// `max_norm`; returns the norm before clipping.
pub fn clip_global_norm<M: Module>(grads: &mut GradientsParams, module: &M, max_norm: f32) -> f32 {
    let ids: Vec<ParamId> = list_param_ids(module);
    let squares: Vec<Tensor<1>> =
        ids.iter().filter_map(|id| grads.get::<3>(*id)).map(|g| g.square().sum()).collect();
    if squares.is_empty() {
        return 0.0;
    }
    let norm = Tensor::cat(squares, 0).sum().sqrt().into_scalar::<f32>();
    if norm > max_norm {
        let scale = max_norm / (norm + 1e-6);
        for id in ids {
            if let Some(g) = grads.remove::<3>(id) {
                grads.register(id, g * scale);
            }
        }
    }
    norm
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::envs::EnvRng;
    use crate::nn::{Activation, Init, Net, NetConfig};
    use crate::ppo::dist::masked_log_probs;
    use crate::ppo::loss::{LossCoefs, LossInput, ValueLoss, ppo_loss};
    use burn::module::{ModuleMapper, Param};
    use rand::{Rng, SeedableRng};

    /// Adds `delta` to entry `index` of parameter `id`.
    struct Nudge {
        id: ParamId,
        index: usize,
        delta: f32,
    }

    impl ModuleMapper for Nudge {
        fn map_float<const D: usize>(&mut self, param: Param<Tensor<D>>) -> Param<Tensor<D>> {
            let (id, tensor, mapper) = param.consume();
            let tensor = if id == self.id {
                let shape = tensor.shape();
                let mut data: Vec<f32> = tensor.to_data().try_into_vec().unwrap();
                data[self.index] += self.delta;
                Tensor::from_data(TensorData::new(data, shape), &tensor.device())
            } else {
                tensor
            };
            Param::from_mapped_value(id, tensor, mapper)
        }
    }

    /// The PPO loss of `actor` and `critic` on a fixed batch of 2 agents × 3 rows, with
    /// behaviour log-probabilities `old` (`None`: derive them from this actor).
    fn loss(actor: &Net, critic: &Net, device: &Device, old: Option<&[f32]>) -> (Tensor<1>, Vec<f32>) {
        let mut rng = EnvRng::seed_from_u64(11);
        let mut v =
            |n: usize, lo: f32, hi: f32| -> Vec<f32> { (0..n).map(|_| rng.random_range(lo..hi)).collect() };
        let x = Tensor::<3>::from_data(TensorData::new(v(2 * 3 * 4, -1.0, 1.0), [2, 3, 4]), device);
        let (logits, _) = actor.forward(x.clone(), None);
        let unavailable = Tensor::<2, Bool>::from_data(
            TensorData::new((0..18).map(|k| k == 4 || k == 11).collect::<Vec<_>>(), [6, 3]),
            device,
        );
        let log_probs = masked_log_probs(logits.reshape([6, 3]), unavailable);
        let (values, _) = critic.forward(x, None);
        let t1 = |d: Vec<f32>| Tensor::<1>::from_data(TensorData::new(d, [6]), device);
        // Old log-probs make some ratios ≈ 1 and others far outside [0.8, 1.2].
        let old: Vec<f32> = match old {
            Some(o) => o.to_vec(),
            None => (log_probs
                .clone()
                .detach()
                .gather(1, Tensor::from_data(TensorData::new(vec![0i64, 2, 1, 0, 2, 0], [6, 1]), device))
                .squeeze_dim::<1>(1)
                + t1(vec![0.05, -0.04, 0.9, -0.8, 0.02, 0.6]))
            .into_data()
            .try_into_vec()
            .unwrap(),
        };
        let input = LossInput {
            log_probs,
            actions: Tensor::from_data(TensorData::new(vec![0i64, 2, 1, 0, 2, 0], [6, 1]), device),
            old_log_probs: t1(old.clone()),
            advantages: t1(vec![1.0, -0.5, 2.0, 1.5, -1.0, -2.0]),
            weights: t1(vec![1.0, 0.5, 1.0, 2.0, 1.0, 1.0]),
            values: values.reshape([6]),
            old_values: t1(vec![0.5, -3.0, 0.0, 2.0, 0.1, -0.2]),
            targets: t1(vec![2.0, 1.0, -1.0, 12.0, 0.0, 0.3]),
        };
        let coefs = LossCoefs {
            clip: 0.2,
            value_clip: Some(0.2),
            value_loss: ValueLoss::Huber,
            huber_delta: 1.0,
            value_coef: 0.5,
            entropy_coef: 0.1,
        };
        (ppo_loss(input, &coefs).total, old)
    }

    #[test]
    fn ppo_loss_gradient_matches_finite_differences() {
        let device = Device::flex().autodiff();
        let c = NetConfig {
            hidden: 5,
            layers: 1,
            activation: Activation::Tanh,
            layer_norm: true,
            input_norm: false,
            ..NetConfig::default()
        };
        let mut rng = EnvRng::seed_from_u64(2);
        let mut init = Init::new(&mut rng, &device);
        // A per-agent actor (2 groups) and a shared critic.
        let actor = Net::new(&mut init, 2, 4, 3, 1.0, &c);
        let critic = Net::new(&mut init, 1, 4, 1, 1.0, &c);
        let (total, old) = loss(&actor, &critic, &device, None);
        let mut grads = total.backward();
        let ga = GradientsParams::from_module(&mut grads, &actor);
        let gc = GradientsParams::from_module(&mut grads, &critic);
        let h = 1e-2;
        let mut checked = 0;
        for (net_is_actor, ids) in [(true, list_param_ids(&actor)), (false, list_param_ids(&critic))] {
            for id in ids {
                let grad: Vec<f32> = if net_is_actor { ga.get::<3>(id) } else { gc.get::<3>(id) }
                    .expect("every parameter has a gradient")
                    .into_data()
                    .try_into_vec()
                    .unwrap();
                for index in [0, grad.len() / 2, grad.len() - 1] {
                    let at = |delta: f32| {
                        let mut nudge = Nudge { id, index, delta };
                        let (a, c) = if net_is_actor {
                            (actor.clone().map(&mut nudge), critic.clone())
                        } else {
                            (actor.clone(), critic.clone().map(&mut nudge))
                        };
                        loss(&a, &c, &device, Some(&old)).0.into_scalar::<f32>()
                    };
                    let fd = (at(h) - at(-h)) / (2.0 * h);
                    let tol = 2e-3 + 2e-2 * fd.abs();
                    assert!(
                        (fd - grad[index]).abs() < tol,
                        "param {id} [{index}]: analytic {} vs finite difference {fd}",
                        grad[index]
                    );
                    checked += 1;
                }
            }
        }
        assert!(checked >= 30, "{checked}");
    }

    #[test]
    fn global_norm_clipping_scales_all_gradients_together() {
        let device = Device::flex().autodiff();
        let mut rng = EnvRng::seed_from_u64(4);
        let c = NetConfig { hidden: 3, layers: 1, ..NetConfig::default() };
        let net = Net::new(&mut Init::new(&mut rng, &device), 1, 2, 2, 1.0, &c);
        let x = Tensor::<3>::from_data(TensorData::new(vec![1.0f32, -2.0, 0.5, 3.0], [1, 2, 2]), &device);
        let loss = net.forward(x, None).0.sum() * 100.0;
        let mut grads = GradientsParams::from_grads(loss.backward(), &net);
        let before = clip_global_norm(&mut grads, &net, 1.0);
        assert!(before > 1.0);
        assert!((clip_global_norm(&mut grads, &net, 1e9) - 1.0).abs() < 1e-4);
    }
}
