//! A measuring twin of the Backward Flow denoiser (config `eva.compare_uniform`): the same
//! network from the same initial weights, trained by as many steps on the same replay, but on
//! samples drawn uniformly instead of ∝ w — the denoiser of w/o BF, beside the real one in the
//! same run. Each iteration both give their flow beliefs (DDIM from z_K = 0) for the same
//! held-out states (the new rollout, before either trains on it), so the paper's claim that
//! value weighting lowers the belief error where g is high is measured on identical states,
//! latents and messages. The twin never acts and draws from its own random stream: turning it
//! on changes nothing else in a run.

use burn::module::Module;
use burn::optim::{AdamConfig, GradientsParams, ModuleOptimizer};
use burn::store::ModuleRecord;
use burn::tensor::{Bytes, Tensor, TensorData};
use rand::{Rng, SeedableRng};

use super::denoiser::{DdimSampler, Denoiser, NoisePredictor, draw_steps_and_noise, noise_prediction_loss};
use crate::checkpoint::{pack, unpack};
use crate::envs::EnvRng;
use crate::error::Error;

/// The uniformly trained denoiser, its optimizer and its random stream.
pub struct UniformTwin {
    /// The twin denoiser.
    pub denoiser: Denoiser,
    optim: ModuleOptimizer,
    rng: EnvRng,
}

impl UniformTwin {
    /// A copy of `denoiser` (before it trained), drawing from a stream seeded by `seed`.
    pub fn new(denoiser: &Denoiser, seed: u64) -> Self {
        UniformTwin {
            denoiser: denoiser.clone(),
            optim: AdamConfig::new().init(),
            rng: EnvRng::seed_from_u64(seed),
        }
    }

    /// `count` indices drawn uniformly from `0..len`.
    pub fn picks(&mut self, count: usize, len: usize) -> Vec<usize> {
        (0..count).map(|_| self.rng.random_range(0..len)).collect()
    }

    /// One noise-prediction step on standardised latents `z [b × d]` with conditions `cond`,
    /// at learning rate `lr`, diffusion steps drawn from 1..=`k_max`.
    pub fn train_step(&mut self, z: Tensor<2>, cond: Tensor<2>, lr: f64, k_max: usize) -> Result<(), Error> {
        let [b, d] = z.dims();
        let (steps, eps) = draw_steps_and_noise(&mut self.rng, b, d, k_max);
        let eps = Tensor::<2>::from_data(TensorData::new(eps, [b, d]), &z.device());
        let loss = noise_prediction_loss(&self.denoiser, z, cond.detach(), &steps, eps)?;
        let grads = GradientsParams::from_grads(loss.backward(), &self.denoiser);
        self.denoiser = self.optim.step(lr, self.denoiser.clone(), grads);
        Ok(())
    }

    /// The twin's state for a checkpoint: denoiser, optimizer, random stream.
    pub fn to_bytes(&self) -> Result<Vec<u8>, String> {
        let net = self.denoiser.clone().into_record().into_bytes().map_err(|e| e.to_string())?;
        let optim = self.optim.into_bytes().map_err(|e| e.to_string())?;
        let rng = serde_json::to_vec(&self.rng).map_err(|e| e.to_string())?;
        Ok(pack(&[&net, &optim, &rng]))
    }

    /// Restores [`Self::to_bytes`].
    pub fn restore(&mut self, bytes: &[u8]) -> Result<(), String> {
        let [net, optim, rng] = unpack(bytes)?[..] else {
            return Err("expected 3 sections".into());
        };
        let record =
            ModuleRecord::from_bytes(Bytes::from_bytes_vec(net.to_vec())).map_err(|e| e.to_string())?;
        self.denoiser =
            self.denoiser.clone().try_load_record(record).map_err(|e| format!("does not fit: {e}"))?;
        self.optim = self
            .optim
            .clone()
            .from_bytes(Bytes::from_bytes_vec(optim.to_vec()))
            .map_err(|e| e.to_string())?;
        self.rng = serde_json::from_slice(rng).map_err(|e| e.to_string())?;
        Ok(())
    }
}

/// Flow beliefs `[b × d]` of `denoiser` for conditions `cond [b × cond_dim]`: DDIM from z_K = 0.
pub fn flow_beliefs(sampler: &DdimSampler, denoiser: &Denoiser, cond: Tensor<2>) -> Result<Vec<f32>, Error> {
    let b = cond.dims()[0];
    let start = Tensor::<2>::zeros([b, denoiser.latent_dim()], &cond.device());
    let z = sampler.sample(denoiser, start, cond.detach())?;
    Ok(z.into_data().convert::<f32>().try_into_vec().expect("f32 tensor"))
}
