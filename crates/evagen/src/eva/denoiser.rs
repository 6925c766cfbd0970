//! Backward Flow's conditional noise-prediction network ε_φ(z_k, k, o, c) (the paper's Eq. 15)
//! and its DDIM sampler.
//!
//! - Training: the noise-prediction loss of DDPM (Ho, Jain & Abbeel 2020, "Denoising Diffusion
//!   Probabilistic Models", Eq. 14, "L_simple"): z_k = √ᾱ_k z₀ + √(1−ᾱ_k) ε with k ~ U[1, K],
//!   ε ~ N(0, I), loss ‖ε − ε_φ(z_k, k, o, c)‖². Here averaged over rows *and* latent
//!   coordinates (Eq. 15 divided by d, a constant factor, as in Ho et al.'s code).
//! - The step k enters through the sinusoidal embedding of the Transformer (Vaswani et al. 2017),
//!   as in Ho et al. 2020; it is concatenated with z_k and the condition [o, c] into one MLP.
//! - Execution: deterministic DDIM (Song, Meng & Ermon 2021, "Denoising Diffusion Implicit
//!   Models", Eq. 12, η = 0) with K' steps from [`CosineSchedule::ddim_steps`], each step one
//!   network call on all B rows (every agent of every env) at once.
//!
//! **Decision: preconditioned output.** ε_φ is not the raw MLP output m but
//! ε_φ = √(1−ᾱ_k)·z_k + √ᾱ_k·m, a skip connection in the spirit of Karras et al. 2022
//! ("Elucidating the Design Space of Diffusion-Based Generative Models", c_skip/c_out); m then
//! learns the "velocity" v = √ᾱ_k ε − √(1−ᾱ_k) z₀ of Salimans & Ho 2022, and the implied
//! ẑ₀ = √ᾱ_k z_k − √(1−ᾱ_k) m stays bounded. The loss is still Eq. 15 on ε_φ. Reason, measured:
//! the cosine schedule ends at ᾱ_K ≈ 2.4e-7, so the first DDIM update from K is
//! z ← 622·z_K − 621·ε̂ (K' = 5, landing on step 80) and multiplies the network's error by ~620; with a raw
//! ε-output MLP the training test below gave a belief RMSE of 41.9 for targets of RMS 0.65.

use burn::module::Module;
use burn::tensor::{Device, Tensor, TensorData};
use rand::Rng;
use rand_distr::StandardNormal;
use serde::{Deserialize, Serialize};

use super::schedule::{CosineSchedule, DdimStep};
use super::{check, expect_dims};
use crate::error::Error;
use crate::nn::{Activation, Init, Net, NetConfig};

/// Shape and schedule of the Backward Flow diffusion model.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct DiffusionConfig {
    /// Training diffusion steps K.
    pub steps: usize,
    /// DDIM steps K' at execution (the compute budget C_comp).
    pub ddim_steps: usize,
    /// Width of the sinusoidal step embedding (even).
    pub step_embed: usize,
    /// Hidden layers of ε_φ.
    pub net: NetConfig,
}

impl Default for DiffusionConfig {
    /// K = 100, K' = 5 (docs/method.md), a 32-wide step embedding, two ReLU layers of 128 without
    /// LayerNorm (a LayerNorm over [z_k, emb(k), o, c] would mix the noise scale with the rest).
    fn default() -> Self {
        DiffusionConfig {
            steps: 100,
            ddim_steps: 5,
            step_embed: 32,
            net: NetConfig {
                hidden: 128,
                layers: 2,
                activation: Activation::Relu,
                layer_norm: false,
                input_norm: false,
                ..NetConfig::default()
            },
        }
    }
}

impl DiffusionConfig {
    /// Checks K ≥ 1, 1 ≤ K' ≤ K, an even non-zero embedding and a feed-forward network.
    pub fn validate(&self) -> Result<(), Error> {
        check(self.steps >= 1, "eva.diffusion_steps", self.steps, "must be at least 1")?;
        check(
            (1..=self.steps).contains(&self.ddim_steps),
            "eva.ddim_steps",
            self.ddim_steps,
            &format!("must be in 1..={} (the training steps K)", self.steps),
        )?;
        check(
            self.step_embed >= 2 && self.step_embed.is_multiple_of(2),
            "eva.step_embed",
            self.step_embed,
            "must be even and at least 2",
        )?;
        check(!self.net.gru, "eva.diffusion.gru", self.net.gru, "the denoiser is feed-forward")
    }
}

/// The sinusoidal embedding of step `k` into `out` (even length 2h): `out[i] = sin(k·f_i)`,
/// `out[h + i] = cos(k·f_i)`, f_i = 10000^(−i/h).
pub fn step_embedding(k: usize, out: &mut [f32]) {
    let half = out.len() / 2;
    for i in 0..half {
        let angle = k as f64 * (-(10000f64.ln()) * i as f64 / half as f64).exp();
        out[i] = angle.sin() as f32;
        out[half + i] = angle.cos() as f32;
    }
}

/// Diffusion steps of a batch: one for all rows, or one per row.
#[derive(Debug, Clone, Copy)]
pub enum Steps<'a> {
    /// Every row is at this step.
    All(usize),
    /// Row b is at step `k[b]`.
    PerRow(&'a [usize]),
}

/// Anything that predicts the noise of a diffused batch: the network, or a test oracle.
pub trait NoisePredictor {
    /// Latent width d.
    fn latent_dim(&self) -> usize;
    /// Condition width (observation plus context).
    fn cond_dim(&self) -> usize;
    /// The noise schedule the predictor was trained for.
    fn schedule(&self) -> &CosineSchedule;
    /// ε̂ `[B, d]` for `z_k [B, d]` at steps `k` (with [`Steps::PerRow`], one per row) given
    /// conditions `cond [B, cond_dim]`. Shapes are the caller's to check.
    fn predict(&self, z_k: Tensor<2>, k: Steps<'_>, cond: Tensor<2>) -> Tensor<2>;
}

/// ε_φ(z_k, k, o, c) = √(1−ᾱ_k)·z_k + √ᾱ_k·MLP([z_k, emb(k), cond]) (see the module docs).
#[derive(Module, Debug)]
pub struct Denoiser {
    net: Net,
    #[module(skip)]
    schedule: CosineSchedule,
    #[module(skip)]
    latent_dim: usize,
    #[module(skip)]
    cond_dim: usize,
    #[module(skip)]
    embed_dim: usize,
}

impl Denoiser {
    /// A denoiser for latents of width `latent_dim` conditioned on `cond_dim` features.
    pub fn new(
        init: &mut Init<'_>,
        latent_dim: usize,
        cond_dim: usize,
        c: &DiffusionConfig,
    ) -> Result<Self, Error> {
        c.validate()?;
        check(latent_dim >= 1, "eva.latent_dim", latent_dim, "must be at least 1")?;
        let input = latent_dim + c.step_embed + cond_dim;
        Ok(Denoiser {
            net: Net::new(init, 1, input, latent_dim, 1.0, &c.net),
            schedule: CosineSchedule::new(c.steps),
            latent_dim,
            cond_dim,
            embed_dim: c.step_embed,
        })
    }

    /// Matrix-multiply FLOPs of one network call on one row.
    pub fn flops_per_call(&self) -> u64 {
        self.net.matmul_flops_per_row()
    }

    /// The MLP m of ε_φ = √(1−ᾱ_k)·z_k + √ᾱ_k·m([z_k, emb(k), cond]).
    pub fn net(&self) -> &Net {
        &self.net
    }

    /// Width of the step embedding emb(k).
    pub fn embed_dim(&self) -> usize {
        self.embed_dim
    }
}

impl NoisePredictor for Denoiser {
    fn latent_dim(&self) -> usize {
        self.latent_dim
    }

    fn cond_dim(&self) -> usize {
        self.cond_dim
    }

    fn schedule(&self) -> &CosineSchedule {
        &self.schedule
    }

    fn predict(&self, z_k: Tensor<2>, k: Steps<'_>, cond: Tensor<2>) -> Tensor<2> {
        let rows = z_k.dims()[0];
        let e = self.embed_dim;
        let device = z_k.device();
        let (embedding, signal, noise) = match k {
            Steps::All(k) => {
                let mut row = vec![0.0; e];
                step_embedding(k, &mut row);
                let embedding =
                    Tensor::<2>::from_data(TensorData::new(row, [1, e]), &device).repeat_dim(0, rows);
                let (signal, noise) = self.schedule.forward_coefficients(k);
                let column = |v: f32| Tensor::<2>::full([1, 1], v, &device);
                (embedding, column(signal), column(noise))
            }
            Steps::PerRow(ks) => {
                let mut data = vec![0.0; rows * e];
                for (k, out) in ks.iter().zip(data.chunks_mut(e)) {
                    step_embedding(*k, out);
                }
                let (signal, noise) = coefficient_columns(&self.schedule, ks, &device);
                (Tensor::<2>::from_data(TensorData::new(data, [rows, e]), &device), signal, noise)
            }
        };
        let m = self.net.forward_rows(Tensor::cat(vec![z_k.clone(), embedding, cond], 1));
        z_k * noise + m * signal
    }
}

/// Columns `[B, 1]` of √ᾱ_k and √(1−ᾱ_k) for the steps `ks`.
fn coefficient_columns(schedule: &CosineSchedule, ks: &[usize], device: &Device) -> (Tensor<2>, Tensor<2>) {
    let (signal, noise): (Vec<f32>, Vec<f32>) = ks.iter().map(|&k| schedule.forward_coefficients(k)).unzip();
    let column = |v: Vec<f32>| Tensor::<2>::from_data(TensorData::new(v, [ks.len(), 1]), device);
    (column(signal), column(noise))
}

/// Draws a training batch's steps k ~ U[1, K] and noise ε ~ N(0, I) `[rows × d]`, row-major.
pub fn draw_steps_and_noise(
    rng: &mut impl Rng,
    rows: usize,
    d: usize,
    k_max: usize,
) -> (Vec<usize>, Vec<f32>) {
    let k = (0..rows).map(|_| rng.random_range(1..=k_max)).collect();
    let eps = (0..rows * d).map(|_| rng.sample::<f32, _>(StandardNormal)).collect();
    (k, eps)
}

/// The noise-prediction loss (Eq. 15) of `net` on clean latents `z0 [B, d]` with conditions
/// `cond`, steps `k` (each in 1..=K of the net's schedule) and noise `eps [B, d]`: the mean of
/// (ε − ε̂)² over all entries, with z_k = √ᾱ_k z₀ + √(1−ᾱ_k) ε.
pub fn noise_prediction_loss(
    net: &impl NoisePredictor,
    z0: Tensor<2>,
    cond: Tensor<2>,
    k: &[usize],
    eps: Tensor<2>,
) -> Result<Tensor<1>, Error> {
    let [rows, d] = z0.dims();
    expect_dims("latent batch", [rows, d], [rows, net.latent_dim()])?;
    expect_dims("noise", eps.dims(), [rows, d])?;
    expect_dims("condition", cond.dims(), [rows, net.cond_dim()])?;
    if k.len() != rows {
        return Err(Error::InvalidInput {
            what: "diffusion steps",
            reason: format!("{} steps for {rows} rows", k.len()),
        });
    }
    let schedule = net.schedule();
    if let Some(bad) = k.iter().find(|&&k| k == 0 || k > schedule.steps()) {
        return Err(Error::InvalidInput {
            what: "diffusion steps",
            reason: format!("step {bad} outside 1..={}", schedule.steps()),
        });
    }
    let (signal, noise) = coefficient_columns(schedule, k, &z0.device());
    let z_k = z0 * signal + eps.clone() * noise;
    let predicted = net.predict(z_k, Steps::PerRow(k), cond);
    Ok((eps - predicted).square().mean())
}

/// Deterministic DDIM sampling with K' steps.
#[derive(Debug, Clone)]
pub struct DdimSampler {
    steps: Vec<DdimStep>,
    k: usize,
}

impl DdimSampler {
    /// The sampler of a validated config: K' updates of its K-step cosine schedule.
    pub fn new(c: &DiffusionConfig) -> Result<Self, Error> {
        c.validate()?;
        Ok(DdimSampler { steps: CosineSchedule::new(c.steps).ddim_steps(c.ddim_steps), k: c.steps })
    }

    /// The updates, from step K down to 0.
    pub fn steps(&self) -> &[DdimStep] {
        &self.steps
    }

    /// Beliefs ẑ `[B, d]` from Gaussian `noise [B, d]` (z_K) and conditions `cond [B, c]`:
    /// K' calls of `net`, each on all B rows. The net must use the sampler's K.
    pub fn sample(
        &self,
        net: &impl NoisePredictor,
        noise: Tensor<2>,
        cond: Tensor<2>,
    ) -> Result<Tensor<2>, Error> {
        if net.schedule().steps() != self.k {
            return Err(Error::InvalidInput {
                what: "denoiser",
                reason: format!(
                    "trained for K = {}, the sampler uses K = {}",
                    net.schedule().steps(),
                    self.k
                ),
            });
        }
        let rows = noise.dims()[0];
        expect_dims("noise", noise.dims(), [rows, net.latent_dim()])?;
        expect_dims("condition", cond.dims(), [rows, net.cond_dim()])?;
        let mut z = noise;
        for step in &self.steps {
            let eps = net.predict(z.clone(), Steps::All(step.from), cond.clone());
            z = z * step.a + eps * step.b;
        }
        Ok(z)
    }

    /// FLOPs per decision (one agent's belief): the denoiser's per-row matmul FLOPs × K'.
    pub fn flops_per_decision(&self, net: &Denoiser) -> u64 {
        net.flops_per_call() * self.steps.len() as u64
    }
}

#[cfg(test)]
mod tests {
    use super::super::values;
    use super::*;
    use crate::envs::EnvRng;
    use burn::optim::{AdamConfig, GradientsParams};
    use burn::tensor::Device;
    use rand::SeedableRng;
    use std::cell::RefCell;

    fn tensor(data: Vec<f32>, shape: [usize; 2], device: &Device) -> Tensor<2> {
        Tensor::from_data(TensorData::new(data, shape), device)
    }

    /// Knows the clean latents: returns the exact noise (z_k − √ᾱ_k z₀)/√(1−ᾱ_k), and records
    /// the rows of every call.
    struct Oracle {
        z0: Tensor<2>,
        schedule: CosineSchedule,
        calls: RefCell<Vec<usize>>,
    }

    impl NoisePredictor for Oracle {
        fn latent_dim(&self) -> usize {
            self.z0.dims()[1]
        }
        fn cond_dim(&self) -> usize {
            1
        }
        fn schedule(&self) -> &CosineSchedule {
            &self.schedule
        }
        fn predict(&self, z_k: Tensor<2>, k: Steps<'_>, _cond: Tensor<2>) -> Tensor<2> {
            let rows = z_k.dims()[0];
            self.calls.borrow_mut().push(rows);
            let ks: Vec<usize> = match k {
                Steps::All(k) => vec![k; rows],
                Steps::PerRow(ks) => ks.to_vec(),
            };
            let (a, b): (Vec<f32>, Vec<f32>) =
                ks.iter().map(|&k| self.schedule.forward_coefficients(k)).unzip();
            let device = z_k.device();
            (z_k - self.z0.clone() * tensor(a, [rows, 1], &device)) / tensor(b, [rows, 1], &device)
        }
    }

    fn oracle(rows: usize, d: usize, device: &Device) -> (Oracle, Vec<f32>) {
        let mut rng = EnvRng::seed_from_u64(9);
        let z0: Vec<f32> = (0..rows * d).map(|_| rng.random_range(-2.0f32..2.0)).collect();
        let o = Oracle {
            z0: tensor(z0.clone(), [rows, d], device),
            schedule: CosineSchedule::new(100),
            calls: RefCell::default(),
        };
        (o, z0)
    }

    #[test]
    fn loss_of_the_true_noise_is_zero() {
        let device = Device::flex();
        let (rows, d) = (64, 3);
        let (o, _) = oracle(rows, d, &device);
        let mut rng = EnvRng::seed_from_u64(1);
        let (k, eps) = draw_steps_and_noise(&mut rng, rows, d, 99);
        let loss = noise_prediction_loss(
            &o,
            o.z0.clone(),
            tensor(vec![0.0; rows], [rows, 1], &device),
            &k,
            tensor(eps, [rows, d], &device),
        )
        .unwrap();
        let loss: f32 = loss.into_scalar();
        assert!(loss < 1e-8, "{loss}");
        assert_eq!(*o.calls.borrow(), vec![rows], "one batched call");
    }

    #[test]
    fn ddim_executes_k_prime_batched_calls_and_the_true_noise_recovers_z0() {
        let device = Device::flex();
        let (rows, d) = (16, 4);
        let (o, z0) = oracle(rows, d, &device);
        for k_prime in [1, 5, 10] {
            o.calls.borrow_mut().clear();
            let c = DiffusionConfig { ddim_steps: k_prime, ..DiffusionConfig::default() };
            let sampler = DdimSampler::new(&c).unwrap();
            // z_K of the forward process from z₀ (so the oracle's noise is the sample's noise).
            let mut rng = EnvRng::seed_from_u64(2);
            let (_, eps) = draw_steps_and_noise(&mut rng, rows, d, 100);
            let (a, b) = o.schedule.forward_coefficients(100);
            let z_k = o.z0.clone() * a + tensor(eps, [rows, d], &device) * b;
            let cond = tensor(vec![0.0; rows], [rows, 1], &device);
            let out = values(sampler.sample(&o, z_k, cond).unwrap());
            assert_eq!(*o.calls.borrow(), vec![rows; k_prime], "K' calls of B rows");
            for (g, w) in out.iter().zip(&z0) {
                assert!((g - w).abs() < 1e-3, "K'={k_prime}: {g} vs {w}");
            }
        }
    }

    #[test]
    fn bad_inputs_and_configs_are_errors() {
        let device = Device::flex();
        let (o, _) = oracle(4, 2, &device);
        let z = tensor(vec![0.0; 8], [4, 2], &device);
        let c = tensor(vec![0.0; 4], [4, 1], &device);
        assert!(noise_prediction_loss(&o, z.clone(), c.clone(), &[1, 2, 3, 0], z.clone()).is_err());
        assert!(noise_prediction_loss(&o, z.clone(), c.clone(), &[1, 2, 3, 101], z.clone()).is_err());
        assert!(noise_prediction_loss(&o, z.clone(), c.clone(), &[1, 2], z.clone()).is_err());
        assert!(
            noise_prediction_loss(&o, z.clone(), tensor(vec![0.0; 8], [4, 2], &device), &[1; 4], z.clone())
                .is_err()
        );
        let sampler = DdimSampler::new(&DiffusionConfig::default()).unwrap();
        assert!(matches!(
            sampler.sample(&o, tensor(vec![0.0; 12], [4, 3], &device), c.clone()),
            Err(Error::InvalidInput { .. })
        ));
        let other_k = DdimSampler::new(&DiffusionConfig { steps: 50, ..DiffusionConfig::default() }).unwrap();
        assert!(other_k.sample(&o, z.clone(), c.clone()).is_err(), "a sampler for another K");
        for bad in [
            DiffusionConfig { ddim_steps: 0, ..DiffusionConfig::default() },
            DiffusionConfig { ddim_steps: 101, ..DiffusionConfig::default() },
            DiffusionConfig { step_embed: 7, ..DiffusionConfig::default() },
        ] {
            assert!(matches!(DdimSampler::new(&bad), Err(Error::InvalidValue { .. })), "{bad:?}");
        }
    }

    #[test]
    fn step_embedding_is_sinusoidal() {
        let mut e = [0.0f32; 8];
        step_embedding(0, &mut e);
        assert_eq!(e, [0.0, 0.0, 0.0, 0.0, 1.0, 1.0, 1.0, 1.0]);
        step_embedding(3, &mut e);
        assert!((e[0] - 3f32.sin()).abs() < 1e-6 && (e[4] - 3f32.cos()).abs() < 1e-6);
        assert!((e[1] - 0.3f32.sin()).abs() < 1e-6, "f_1 = 10000^(-1/4) = 0.1");
    }

    #[test]
    fn flops_per_decision_is_k_prime_times_the_dense_layers() {
        let device = Device::flex();
        let mut rng = EnvRng::seed_from_u64(3);
        let c = DiffusionConfig::default();
        // d = 32, observation 8, context 9 (8 message dims + the received count).
        let net = Denoiser::new(&mut Init::new(&mut rng, &device), 32, 8 + 9, &c).unwrap();
        let per_call = 2 * ((32 + 32 + 17) * 128 + 128 * 128 + 128 * 32);
        assert_eq!(net.flops_per_call(), per_call);
        assert_eq!(DdimSampler::new(&c).unwrap().flops_per_decision(&net), 5 * per_call);
        assert_eq!(5 * per_call, 308_480);
    }

    /// A deterministic conditional target z = f(o), o ∈ [−1, 1]²: each condition has one
    /// belief, so a good denoiser's DDIM samples land on f(o) from any noise.
    fn target(o: &[f32]) -> [f32; 2] {
        [(2.0 * o[0]).tanh() + 0.5 * o[1], o[0] * o[1] - 0.3]
    }

    #[test]
    fn training_drives_the_loss_down_and_ddim_samples_onto_the_targets() {
        let device = Device::flex().autodiff();
        let mut rng = EnvRng::seed_from_u64(4);
        let (d, cond_dim, batch) = (2, 2, 128);
        let c = DiffusionConfig {
            step_embed: 16,
            net: NetConfig { hidden: 64, ..DiffusionConfig::default().net },
            ..DiffusionConfig::default()
        };
        let mut net = Denoiser::new(&mut Init::new(&mut rng, &device), d, cond_dim, &c).unwrap();
        let mut optim = AdamConfig::new().init();
        let draw = |rng: &mut EnvRng, rows: usize| {
            let o: Vec<f32> = (0..rows * cond_dim).map(|_| rng.random_range(-1.0f32..1.0)).collect();
            let z: Vec<f32> = o.chunks(cond_dim).flat_map(target).collect();
            (o, z)
        };
        let mut losses = Vec::new();
        for _ in 0..400 {
            let (o, z) = draw(&mut rng, batch);
            let (k, eps) = draw_steps_and_noise(&mut rng, batch, d, c.steps);
            let loss = noise_prediction_loss(
                &net,
                tensor(z, [batch, d], &device),
                tensor(o, [batch, cond_dim], &device),
                &k,
                tensor(eps, [batch, d], &device),
            )
            .unwrap();
            losses.push(loss.clone().into_scalar::<f32>());
            let grads = GradientsParams::from_grads(loss.backward(), &net);
            net = optim.step(1e-3, net, grads);
        }
        let mean = |s: &[f32]| s.iter().sum::<f32>() / s.len() as f32;
        let (first, last) = (mean(&losses[..20]), mean(&losses[losses.len() - 20..]));
        eprintln!("diffusion loss: first 20 steps {first:.4}, last 20 steps {last:.4}");
        assert!(last < 0.5 * first, "loss {first} → {last}");

        let plain = net.valid();
        let rows = 256;
        let (o, z) = draw(&mut rng, rows);
        let (_, noise) = draw_steps_and_noise(&mut rng, rows, d, 1);
        let plain_device = Device::flex();
        let sampler = DdimSampler::new(&c).unwrap();
        let out = values(
            sampler
                .sample(
                    &plain,
                    tensor(noise, [rows, d], &plain_device),
                    tensor(o, [rows, cond_dim], &plain_device),
                )
                .unwrap(),
        );
        let rmse = (out.iter().zip(&z).map(|(a, b)| (a - b).powi(2)).sum::<f32>() / out.len() as f32).sqrt();
        let spread = (z.iter().map(|v| v * v).sum::<f32>() / z.len() as f32).sqrt();
        eprintln!("DDIM K'={}: belief RMSE {rmse:.4} (target RMS {spread:.4})", c.ddim_steps);
        assert!(rmse < 0.15, "belief RMSE {rmse}");
    }
}
