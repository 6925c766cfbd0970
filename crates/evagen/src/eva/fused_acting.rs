//! EVA-Gen's acting path on fused copies of its networks ([`FusedNet`]): every env step's
//! messages (the messenger's mean), K' denoiser calls of DDIM and the target latents, on host
//! buffers without burn's tensors. [`FusedDdim`] computes exactly [`DdimSampler::sample`] with
//! [`Denoiser`]'s ε_φ (a test compares them).

use super::denoiser::{DdimSampler, Denoiser, NoisePredictor, step_embedding};
use super::vib::Vib;
use crate::nn::Net;
use crate::nn::fused::{FusedNet, Tape};

/// Fused copies of the messenger's encoder, the denoiser and the EMA target encoder, refreshed
/// from the burn modules when they have changed.
#[derive(Debug)]
pub struct FusedActing {
    /// The belief sampler.
    pub ddim: FusedDdim,
    messenger: FusedNet,
    target: FusedNet,
    tape: Tape,
    stale: bool,
}

impl FusedActing {
    /// Copies of the three networks.
    pub fn new(vib: &Vib, denoiser: &Denoiser, target: &Net) -> FusedActing {
        FusedActing {
            ddim: FusedDdim::new(denoiser),
            messenger: FusedNet::of(vib.encoder()),
            target: FusedNet::of(target),
            tape: Tape::default(),
            stale: false,
        }
    }

    /// Marks the copies out of date (a network trained); the next [`Self::refresh`] copies.
    pub fn mark_stale(&mut self) {
        self.stale = true;
    }

    /// Copies the networks' current parameters in if they changed since the last copy.
    pub fn refresh(&mut self, vib: &Vib, denoiser: &Denoiser, target: &Net) {
        if self.stale {
            self.ddim.refresh(denoiser);
            self.messenger.refresh(vib.encoder());
            self.target.refresh(target);
            self.stale = false;
        }
    }

    /// The messenger's means `[B × msg_dim]` for observations `[B × obs_dim]` (the first half
    /// of its encoder's output, as [`Vib::encode`]).
    pub fn message_means(&mut self, obs: &[f32], msg_dim: usize) -> Vec<f32> {
        self.messenger.forward(obs, 1, None, &mut self.tape);
        self.tape.output().chunks_exact(2 * msg_dim).flat_map(|row| &row[..msg_dim]).copied().collect()
    }

    /// The target latents z = φ̄(s) `[E × d]` of states `[E × state_dim]`.
    pub fn target_latents(&mut self, states: &[f32]) -> Vec<f32> {
        self.target.forward(states, 1, None, &mut self.tape);
        self.tape.output().to_vec()
    }
}

/// The denoiser's network, copied, with reusable buffers.
#[derive(Debug)]
pub struct FusedDdim {
    net: FusedNet,
    tape: Tape,
    input: Vec<f32>,
    embedding: Vec<f32>,
}

impl FusedDdim {
    /// A copy of `denoiser`'s network.
    pub fn new(denoiser: &Denoiser) -> FusedDdim {
        FusedDdim {
            net: FusedNet::of(denoiser.net()),
            tape: Tape::default(),
            input: Vec::new(),
            embedding: Vec::new(),
        }
    }

    /// Copies `denoiser`'s current parameters in (after it trained).
    pub fn refresh(&mut self, denoiser: &Denoiser) {
        self.net.refresh(denoiser.net());
    }

    /// Replaces `z` — the start noise z_K of `M·B` rows `[M·B × d]` — by the beliefs ẑ, each
    /// row conditioned on row `r mod B` of `cond` `[B × cond_dim]` (the condition repeated M
    /// times, as [`DdimSampler::sample`] takes it).
    pub fn sample(&mut self, sampler: &DdimSampler, denoiser: &Denoiser, z: &mut [f32], cond: &[f32]) {
        let (d, e, cw) = (denoiser.latent_dim(), denoiser.embed_dim(), denoiser.cond_dim());
        let width = d + e + cw;
        let rows = z.len() / d;
        let b = cond.len() / cw;
        self.input.resize(rows * width, 0.0);
        self.embedding.resize(e, 0.0);
        for step in sampler.steps() {
            step_embedding(step.from, &mut self.embedding);
            for (r, row) in self.input.chunks_exact_mut(width).enumerate() {
                row[..d].copy_from_slice(&z[r * d..(r + 1) * d]);
                row[d..d + e].copy_from_slice(&self.embedding);
                row[d + e..].copy_from_slice(&cond[(r % b) * cw..(r % b + 1) * cw]);
            }
            self.net.forward(&self.input, 1, None, &mut self.tape);
            let (signal, noise) = denoiser.schedule().forward_coefficients(step.from);
            for (zv, m) in z.iter_mut().zip(self.tape.output()) {
                let eps = *zv * noise + m * signal;
                *zv = *zv * step.a + eps * step.b;
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::envs::EnvRng;
    use crate::eva::denoiser::DiffusionConfig;
    use crate::eva::vib::VibConfig;
    use crate::nn::Init;
    use burn::tensor::{Device, Tensor, TensorData};
    use rand::{Rng, SeedableRng};

    #[test]
    fn fused_messages_and_target_latents_equal_burn() {
        let device = Device::flex();
        let mut rng = EnvRng::seed_from_u64(4);
        let vc = VibConfig::default();
        let vib = Vib::new(&mut Init::new(&mut rng, &device), 5, 2, &vc).unwrap();
        let c = DiffusionConfig::default();
        let denoiser = Denoiser::new(&mut Init::new(&mut rng, &device), 3, 4, &c).unwrap();
        let target = Net::new(&mut Init::new(&mut rng, &device), 1, 7, 3, 1.0, &Default::default());
        let mut fused = FusedActing::new(&vib, &denoiser, &target);
        let obs: Vec<f32> = (0..6 * 5).map(|_| rng.random_range(-1.0..1.0)).collect();
        let states: Vec<f32> = (0..2 * 7).map(|_| rng.random_range(-1.0..1.0)).collect();
        let t2 = |v: &[f32], f: usize| {
            Tensor::<2>::from_data(TensorData::new(v.to_vec(), [v.len() / f, f]), &device)
        };
        let read = |t: Tensor<2>| -> Vec<f32> { t.into_data().try_into_vec().unwrap() };
        let pairs = [
            (fused.message_means(&obs, vc.msg_dim), read(vib.encode(t2(&obs, 5)).mean)),
            (fused.target_latents(&states), read(target.forward_rows(t2(&states, 7)))),
        ];
        for (got, want) in pairs {
            assert_eq!(got.len(), want.len());
            for (g, w) in got.iter().zip(&want) {
                assert!((g - w).abs() < 1e-5 * (1.0 + w.abs()), "fused {g} vs burn {w}");
            }
        }
    }

    #[test]
    fn fused_ddim_equals_the_burn_sampler() {
        let device = Device::flex();
        let mut rng = EnvRng::seed_from_u64(8);
        let c = DiffusionConfig::default();
        let (d, cw, b, m) = (4, 6, 5, 3);
        let denoiser = Denoiser::new(&mut Init::new(&mut rng, &device), d, cw, &c).unwrap();
        let sampler = DdimSampler::new(&c).unwrap();
        let noise: Vec<f32> = (0..m * b * d).map(|_| rng.random_range(-2.0..2.0)).collect();
        let cond: Vec<f32> = (0..b * cw).map(|_| rng.random_range(-1.0..1.0)).collect();
        let want: Vec<f32> = sampler
            .sample(
                &denoiser,
                Tensor::<2>::from_data(TensorData::new(noise.clone(), [m * b, d]), &device),
                Tensor::<2>::from_data(TensorData::new(cond.clone(), [b, cw]), &device).repeat_dim(0, m),
            )
            .unwrap()
            .into_data()
            .try_into_vec()
            .unwrap();
        let mut got = noise;
        FusedDdim::new(&denoiser).sample(&sampler, &denoiser, &mut got, &cond);
        // DDIM's first update multiplies the network's output by ~620 (see `denoiser`), so
        // the two float orders agree to a relative 1e-4, not 1e-6.
        let scale = want.iter().fold(0.0f32, |a, w| a.max(w.abs()));
        for (k, (g, w)) in got.iter().zip(&want).enumerate() {
            assert!((g - w).abs() <= 1e-4 * scale, "row {}: fused {g} vs burn {w}", k / d);
        }
    }
}
