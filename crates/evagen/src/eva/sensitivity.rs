//! Value sensitivity g(z) = ‖∇_z V_ω(z)‖ (the paper's Eq. 11), by reverse-mode autodiff through
//! the critic head: one backward pass of Σ_b V(z_b) gives every row's input gradient at once,
//! because row b's value depends on row b's input only.

use burn::module::Module;
use burn::tensor::Tensor;

use super::latent::LatentCritic;

impl LatentCritic {
    /// g(z) = ‖∇_z V_ω(z)‖₂ for each row of `z [B, d]`.
    ///
    /// Works for a critic on an autodiff device or its `valid()` copy; the critic's weights get
    /// no gradient (a `no_grad` copy is differentiated). First-order only: g cannot itself be
    /// backpropagated (burn has no double backward).
    pub fn sensitivity(&self, z: Tensor<2>) -> Vec<f32> {
        let z = z.inner().autodiff().require_grad();
        let head = self.head.clone().no_grad();
        let rows = z.dims()[0];
        let values = head.forward_rows(z.clone()).reshape([rows]);
        let grads = values.sum().backward();
        let grad = z.grad(&grads).expect("z is a leaf that requires its gradient");
        grad.square().sum_dim(1).sqrt().into_data().convert::<f32>().try_into_vec().expect("f32 tensor")
    }
}

#[cfg(test)]
mod tests {
    use super::super::latent::LatentConfig;
    use super::super::values;
    use super::*;
    use crate::envs::EnvRng;
    use crate::nn::{Activation, Init, NetConfig};
    use burn::module::list_param_ids;
    use burn::optim::GradientsParams;
    use burn::tensor::{Device, TensorData};
    use rand::{Rng, SeedableRng};

    /// A random smooth critic (tanh, LayerNorm) and `rows` random latents of width `d`.
    fn setup(device: &Device, rows: usize, d: usize) -> (LatentCritic, Vec<f32>) {
        let mut rng = EnvRng::seed_from_u64(7);
        let net = NetConfig {
            hidden: 16,
            layers: 2,
            activation: Activation::Tanh,
            input_norm: false,
            ..NetConfig::default()
        };
        let c = LatentConfig { dim: d, net, ..LatentConfig::default() };
        let m = LatentCritic::new(&mut Init::new(&mut rng, device), 3, &c).unwrap();
        let z = (0..rows * d).map(|_| rng.random_range(-1.5f32..1.5)).collect();
        (m, z)
    }

    #[test]
    fn gradient_norm_matches_central_finite_differences() {
        let device = Device::flex().autodiff();
        let (rows, d) = (6, 5);
        let (m, z) = setup(&device, rows, d);
        let zt = Tensor::<2>::from_data(TensorData::new(z.clone(), [rows, d]), &device);
        let g = m.sensitivity(zt);
        // Central differences of V along every coordinate of every row, in one batched forward
        // on the plain copy; the step balances f32 rounding (~1e-7/h) against truncation (~h²).
        let plain = m.valid();
        let h = 5e-3f32;
        let mut shifted = Vec::with_capacity(2 * rows * d * d);
        for r in 0..rows {
            for j in 0..d {
                for sign in [1.0f32, -1.0] {
                    let mut row = z[r * d..(r + 1) * d].to_vec();
                    row[j] += sign * h;
                    shifted.extend(row);
                }
            }
        }
        let n = 2 * rows * d;
        let v =
            values(plain.value(Tensor::<2>::from_data(TensorData::new(shifted, [n, d]), &Device::flex())));
        let mut worst = 0.0f64;
        for (r, (&g, v)) in g.iter().zip(v.chunks(2 * d)).enumerate() {
            let norm = v
                .chunks(2)
                .map(|pair| ((f64::from(pair[0]) - f64::from(pair[1])) / (2.0 * f64::from(h))).powi(2))
                .sum::<f64>()
                .sqrt();
            let rel = (f64::from(g) - norm).abs() / norm;
            assert!(rel < 1e-3, "row {r}: autodiff {g} vs finite differences {norm} (rel {rel:e})");
            worst = worst.max(rel);
        }
        eprintln!("value sensitivity: worst relative error vs central differences {worst:.2e}");
    }

    #[test]
    fn plain_critic_gives_the_same_sensitivity_and_training_is_untouched() {
        let device = Device::flex().autodiff();
        let (m, z) = setup(&device, 4, 3);
        let zt = Tensor::<2>::from_data(TensorData::new(z, [4, 3]), &device);
        let a = m.sensitivity(zt.clone());
        let b = m.valid().sensitivity(zt.clone().inner());
        assert_eq!(a.len(), 4);
        for (a, b) in a.iter().zip(&b) {
            assert!((a - b).abs() <= 1e-6 * a.abs().max(1.0), "{a} vs {b}");
        }
        // The critic still trains after a sensitivity pass: every head weight gets a gradient.
        let loss = m.value(zt).square().sum();
        let grads = GradientsParams::from_grads(loss.backward(), &m);
        let ids = list_param_ids(&m.head);
        assert!(!ids.is_empty());
        for id in ids {
            assert!(grads.get::<3>(id).is_some(), "head parameter {id} lost its gradient");
        }
    }
}
