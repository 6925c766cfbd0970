//! Collaborative Information Bottleneck messages (the paper's Eqs. 16–19): a Gaussian
//! variational information bottleneck (Alemi, Fischer, Dillon & Murphy 2017, "Deep Variational
//! Information Bottleneck", Eq. 6).
//!
//! q_ψ(u|o) = N(μ(o), diag σ²(o)) from mean and log-variance heads on a shared trunk; a
//! reparameterised sample u = μ + σ ⊙ ε; KL(q_ψ(u|o) ‖ N(0, I)), the differentiable proxy of the
//! bit rate; a decoder p_η(y|u) = N(ŷ(u), s² I) with fixed s; and the loss
//! L_CIB = −log p_η(y|u) + β KL (Eq. 19), averaged over the batch. The message actually sent is
//! the mean, quantised by [`super::channel::quantise`].

use burn::module::Module;
use burn::tensor::Tensor;
use serde::{Deserialize, Serialize};

use super::{check, expect_dims};
use crate::error::Error;
use crate::nn::{Init, Net, NetConfig};

/// Log-variances are clamped to this range, so σ stays in [e^−5, e^5] (a NaN guard).
const LOG_VAR_RANGE: f32 = 10.0;

/// Shape and weights of the VIB messenger.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct VibConfig {
    /// Message width.
    pub msg_dim: usize,
    /// Weight β of the KL term.
    pub beta: f64,
    /// Fixed standard deviation s of the decoder's Gaussian likelihood.
    pub decoder_std: f64,
    /// Hidden layers of the encoder and the decoder.
    pub net: NetConfig,
}

impl Default for VibConfig {
    /// 8-dimensional messages, β = 1e-3, s = 1 (docs/method.md), the default network shape.
    fn default() -> Self {
        VibConfig { msg_dim: 8, beta: 1e-3, decoder_std: 1.0, net: NetConfig::default() }
    }
}

impl VibConfig {
    /// Checks a non-empty message, β ≥ 0, s > 0 and a feed-forward network.
    pub fn validate(&self) -> Result<(), Error> {
        check(self.msg_dim >= 1, "eva.msg_dim", self.msg_dim, "must be at least 1")?;
        check(self.beta >= 0.0 && self.beta.is_finite(), "eva.beta", self.beta, "must be finite and >= 0")?;
        check(
            self.decoder_std > 0.0 && self.decoder_std.is_finite(),
            "eva.decoder_std",
            self.decoder_std,
            "must be finite and > 0",
        )?;
        check(!self.net.gru, "eva.vib.gru", self.net.gru, "the message encoder is feed-forward")
    }
}

/// A diagonal Gaussian over rows: `mean` and `log_var`, both `[B, m]`.
#[derive(Debug, Clone)]
pub struct DiagGaussian {
    /// μ.
    pub mean: Tensor<2>,
    /// log σ².
    pub log_var: Tensor<2>,
}

impl DiagGaussian {
    /// KL(N(μ, diag σ²) ‖ N(0, I)) = ½ Σ_j (μ_j² + σ_j² − 1 − log σ_j²) per row, in nats `[B]`.
    pub fn kl_to_standard(&self) -> Tensor<1> {
        let rows = self.mean.dims()[0];
        let terms = self.mean.clone().square() + self.log_var.clone().exp() - self.log_var.clone() - 1.0;
        (terms.sum_dim(1) * 0.5).reshape([rows])
    }

    /// The reparameterised sample μ + σ ⊙ ε for standard-normal `eps [B, m]`.
    pub fn sample(&self, eps: Tensor<2>) -> Tensor<2> {
        self.mean.clone() + (self.log_var.clone() * 0.5).exp() * eps
    }
}

/// The terms of the VIB loss, each a batch mean (scalar tensors).
#[derive(Debug, Clone)]
pub struct VibLoss {
    /// −log p_η(y|u) + β·KL.
    pub total: Tensor<1>,
    /// −log p_η(y|u) in nats.
    pub nll: Tensor<1>,
    /// KL(q_ψ(u|o) ‖ N(0, I)) in nats.
    pub kl: Tensor<1>,
}

/// Encoder q_ψ(u|o) and decoder p_η(y|u).
#[derive(Module, Debug)]
pub struct Vib {
    encoder: Net,
    decoder: Net,
    #[module(skip)]
    msg_dim: usize,
    #[module(skip)]
    target_dim: usize,
    #[module(skip)]
    beta: f32,
    #[module(skip)]
    decoder_std: f32,
}

impl Vib {
    /// Messages of `obs_dim`-wide observations predicting `target_dim`-wide targets y.
    pub fn new(init: &mut Init<'_>, obs_dim: usize, target_dim: usize, c: &VibConfig) -> Result<Self, Error> {
        c.validate()?;
        check(obs_dim >= 1, "obs_dim", obs_dim, "must be at least 1")?;
        check(target_dim >= 1, "eva.cib_target_dim", target_dim, "must be at least 1")?;
        Ok(Vib {
            encoder: Net::new(init, 1, obs_dim, 2 * c.msg_dim, 1.0, &c.net),
            decoder: Net::new(init, 1, c.msg_dim, target_dim, 1.0, &c.net),
            msg_dim: c.msg_dim,
            target_dim,
            beta: c.beta as f32,
            decoder_std: c.decoder_std as f32,
        })
    }

    /// q_ψ(u|o) for observations `[B, obs_dim]`.
    pub fn encode(&self, obs: Tensor<2>) -> DiagGaussian {
        let mut heads = self.encoder.forward_rows(obs).chunk(2, 1);
        let log_var = heads.pop().expect("two heads").clamp(-LOG_VAR_RANGE, LOG_VAR_RANGE);
        DiagGaussian { mean: heads.pop().expect("two heads"), log_var }
    }

    /// The encoder network (means and log-variances side by side).
    pub fn encoder(&self) -> &Net {
        &self.encoder
    }

    /// The decoder's mean ŷ(u) `[B, target_dim]`.
    pub fn decode(&self, u: Tensor<2>) -> Tensor<2> {
        self.decoder.forward_rows(u)
    }

    /// −log N(y; ŷ, s² I) per row `[B]`: ‖y − ŷ‖²/(2s²) + (n/2)·log(2π s²).
    pub fn nll(&self, predicted: Tensor<2>, y: Tensor<2>) -> Tensor<1> {
        let [rows, n] = y.dims();
        let s2 = self.decoder_std * self.decoder_std;
        let constant = 0.5 * n as f32 * (2.0 * std::f32::consts::PI * s2).ln();
        ((y - predicted).square().sum_dim(1) / (2.0 * s2) + constant).reshape([rows])
    }

    /// The VIB loss (Eq. 19) of observations `obs [B, obs_dim]`, targets `y [B, target_dim]`
    /// and the reparameterisation noise `eps [B, msg_dim]` (standard normal).
    pub fn loss(&self, obs: Tensor<2>, y: Tensor<2>, eps: Tensor<2>) -> Result<VibLoss, Error> {
        let rows = obs.dims()[0];
        expect_dims("VIB target", y.dims(), [rows, self.target_dim])?;
        expect_dims("VIB noise", eps.dims(), [rows, self.msg_dim])?;
        let q = self.encode(obs);
        let u = q.sample(eps);
        let nll = self.nll(self.decode(u), y).mean();
        let kl = q.kl_to_standard().mean();
        Ok(VibLoss { total: nll.clone() + kl.clone() * self.beta, nll, kl })
    }
}

#[cfg(test)]
mod tests {
    use super::super::values;
    use super::*;
    use crate::envs::EnvRng;
    use burn::optim::{AdamConfig, GradientsParams};
    use burn::tensor::{Device, TensorData};
    use rand::{Rng, SeedableRng};
    use rand_distr::StandardNormal;

    fn tensor(data: Vec<f32>, shape: [usize; 2], device: &Device) -> Tensor<2> {
        Tensor::from_data(TensorData::new(data, shape), device)
    }

    /// Random means and log-variances `[rows × m]`.
    fn gaussian(rng: &mut EnvRng, rows: usize, m: usize) -> (Vec<f32>, Vec<f32>) {
        let mean = (0..rows * m).map(|_| rng.random_range(-2.0f32..2.0)).collect();
        let log_var = (0..rows * m).map(|_| rng.random_range(-3.0f32..2.0)).collect();
        (mean, log_var)
    }

    #[test]
    fn kl_matches_the_closed_form_in_f64() {
        let device = Device::flex();
        let mut rng = EnvRng::seed_from_u64(1);
        let (rows, m) = (10, 6);
        let (mean, log_var) = gaussian(&mut rng, rows, m);
        let q = DiagGaussian {
            mean: tensor(mean.clone(), [rows, m], &device),
            log_var: tensor(log_var.clone(), [rows, m], &device),
        };
        let kl = values(q.kl_to_standard());
        for r in 0..rows {
            // KL of N(μ, σ²) to N(0, 1) per coordinate: log(1/σ) + (σ² + μ²)/2 − 1/2.
            let want: f64 = (0..m)
                .map(|j| {
                    let (mu, lv) = (f64::from(mean[r * m + j]), f64::from(log_var[r * m + j]));
                    let sigma = (0.5 * lv).exp();
                    -sigma.ln() + (sigma * sigma + mu * mu) / 2.0 - 0.5
                })
                .sum();
            assert!((f64::from(kl[r]) - want).abs() < 1e-5 * want.max(1.0), "row {r}: {} vs {want}", kl[r]);
        }
    }

    #[test]
    fn kl_matches_a_monte_carlo_estimate() {
        // KL = E_q[log q(u) − log p(u)], estimated from reparameterised samples of the tensor code.
        let device = Device::flex();
        let mut rng = EnvRng::seed_from_u64(2);
        let (m, samples) = (4, 20_000);
        let (mean, log_var) = gaussian(&mut rng, 1, m);
        let repeat = |v: &[f32]| v.iter().copied().cycle().take(samples * m).collect::<Vec<_>>();
        let q = DiagGaussian {
            mean: tensor(repeat(&mean), [samples, m], &device),
            log_var: tensor(repeat(&log_var), [samples, m], &device),
        };
        let eps: Vec<f32> = (0..samples * m).map(|_| rng.sample(StandardNormal)).collect();
        let u = values(q.sample(tensor(eps, [samples, m], &device)));
        let log_ratio: Vec<f64> = u
            .chunks(m)
            .map(|u| {
                (0..m)
                    .map(|j| {
                        let (x, mu, lv) = (f64::from(u[j]), f64::from(mean[j]), f64::from(log_var[j]));
                        let log_q = -0.5 * ((x - mu).powi(2) / lv.exp() + lv);
                        let log_p = -0.5 * x * x;
                        log_q - log_p
                    })
                    .sum()
            })
            .collect();
        let n = log_ratio.len() as f64;
        let mc = log_ratio.iter().sum::<f64>() / n;
        let sd = (log_ratio.iter().map(|v| (v - mc).powi(2)).sum::<f64>() / (n - 1.0)).sqrt();
        let exact = f64::from(values(q.kl_to_standard())[0]);
        assert!(
            (mc - exact).abs() < 4.0 * sd / n.sqrt(),
            "MC {mc} ± {} vs closed form {exact}",
            sd / n.sqrt()
        );
    }

    #[test]
    fn training_to_predict_y_from_o_lowers_the_loss() {
        let device = Device::flex().autodiff();
        let mut rng = EnvRng::seed_from_u64(3);
        let (obs_dim, batch) = (4, 128);
        let c = VibConfig {
            msg_dim: 4,
            decoder_std: 0.1,
            net: NetConfig { hidden: 32, ..NetConfig::default() },
            ..VibConfig::default()
        };
        let mut vib = Vib::new(&mut Init::new(&mut rng, &device), obs_dim, 1, &c).unwrap();
        let mut optim = AdamConfig::new().init();
        let mut history = Vec::new();
        for _ in 0..300 {
            let o: Vec<f32> = (0..batch * obs_dim).map(|_| rng.random_range(-1.0f32..1.0)).collect();
            // y depends on two of the four features: the bottleneck may drop the other two.
            let y: Vec<f32> = o.chunks(obs_dim).map(|o| o[0] - 0.5 * o[1] * o[1]).collect();
            let eps: Vec<f32> = (0..batch * c.msg_dim).map(|_| rng.sample(StandardNormal)).collect();
            let terms = vib
                .loss(
                    tensor(o, [batch, obs_dim], &device),
                    tensor(y, [batch, 1], &device),
                    tensor(eps, [batch, c.msg_dim], &device),
                )
                .unwrap();
            history.push([terms.total.clone(), terms.nll, terms.kl].map(|t| t.into_scalar::<f32>()));
            let grads = GradientsParams::from_grads(terms.total.backward(), &vib);
            vib = optim.step(1e-3, vib, grads);
        }
        let mean = |s: &[[f32; 3]], i: usize| s.iter().map(|v| v[i]).sum::<f32>() / s.len() as f32;
        let (first, last) = (&history[..20], &history[history.len() - 20..]);
        eprintln!(
            "VIB loss: first 20 steps total {:.3} (nll {:.3}, kl {:.3}); last 20 total {:.3} (nll {:.3}, kl {:.3})",
            mean(first, 0),
            mean(first, 1),
            mean(first, 2),
            mean(last, 0),
            mean(last, 1),
            mean(last, 2)
        );
        assert!(mean(last, 0) < mean(first, 0) - 5.0, "{} → {}", mean(first, 0), mean(last, 0));
        let device = Device::flex();
        let bad = vib.valid().loss(
            tensor(vec![0.0; 8], [2, 4], &device),
            tensor(vec![0.0; 4], [2, 2], &device),
            tensor(vec![0.0; 8], [2, 4], &device),
        );
        assert!(matches!(bad, Err(Error::InvalidInput { .. })));
        assert!(VibConfig { beta: -1.0, ..VibConfig::default() }.validate().is_err());
    }
}
