//! EVA-Gen's auxiliary updates on each rollout: the denoiser on the diffusion replay drawn
//! ∝ w (Backward Flow), its uniformly trained twin and their held-out errors, and the CIB
//! messenger.

use burn::optim::GradientsParams;
use burn::tensor::{Tensor, TensorData};
use rand::Rng;
use rand_distr::StandardNormal;

use super::stats::{HeldOutErrors, overall_and_top, rms_distance};
use super::{EvaGen, HELD_OUT, Heard};
use crate::error::Error;
use crate::eva::channel::quantise_straight_through;
use crate::eva::denoiser::{draw_steps_and_noise, noise_prediction_loss};
use crate::eva::twin::flow_beliefs;
use crate::eva::weighted::WeightedSampler;
use crate::nn::host;
use crate::recipe::CibKind;

impl EvaGen {
    /// The diffusion inputs of replay samples `picks` (indices into the replay's rollouts laid
    /// end to end): their latents standardised by the current moments `[b × d]` and their
    /// conditions `[b × cond_dim]`, rebuilt from what each sample heard with the current
    /// messenger (its quantised messages straight-through, detached unless `end_to_end`).
    pub(super) fn replay_batch(&self, picks: &[usize], end_to_end: bool) -> (Tensor<2>, Tensor<2>) {
        let (n, od, md, d, b) = (self.n, self.obs_dim, self.c.msg_dim, self.c.latent_dim, picks.len());
        let per = self.replay[0].w.len();
        let mut batch = Heard::default();
        let (mut z, mut team) = (Vec::with_capacity(b * d), Vec::with_capacity(b * n * od));
        for &k in picks {
            let (r, i) = (&self.replay[k / per], k % per);
            let h = &r.heard;
            z.extend_from_slice(&r.z[i * d..(i + 1) * d]);
            batch.obs.extend_from_slice(&h.obs[i * od..(i + 1) * od]);
            team.extend_from_slice(&h.obs[(i / n) * n * od..(i / n + 1) * n * od]);
            batch.mix.extend_from_slice(&h.mix[i * n..(i + 1) * n]);
            batch.noise.extend_from_slice(&h.noise[i * md..(i + 1) * md]);
            batch.fraction.push(h.fraction[i]);
        }
        self.latents.standardise(&mut z);
        let t = |v: Vec<f32>, f: usize| {
            let rows = v.len() / f;
            Tensor::<2>::from_data(TensorData::new(v, [rows, f]), &self.train_device)
        };
        let messages = quantise_straight_through(self.vib.encode(t(team, od)).mean, self.bits);
        let messages = if end_to_end { messages } else { messages.detach() };
        let mix = t(batch.mix, n).reshape([b, 1, n]);
        let context = mix.matmul(messages.reshape([b, n, md])).reshape([b, md]) + t(batch.noise, md);
        (t(z, d), Tensor::cat(vec![t(batch.obs, od), context, t(batch.fraction, 1)], 1))
    }

    /// `aux_updates` noise-prediction steps on replay samples drawn ∝ w (Eqs. 13–15); the mean
    /// loss. Without the bottleneck the loss also trains the messenger, end to end through the
    /// quantised messages (straight-through), otherwise the messages are constants here.
    pub(super) fn train_denoiser(&mut self) -> Result<f32, Error> {
        let (d, b) = (self.c.latent_dim, self.c.aux_batch);
        let all: Vec<f32> = self.replay.iter().flat_map(|r| r.w.iter().copied()).collect();
        let sampler = WeightedSampler::new(&all);
        let end_to_end = self.kinds.messages == CibKind::Deterministic;
        let mut total = 0.0;
        for _ in 0..self.c.aux_updates {
            let picks = sampler.sample_n(b, &mut self.rng);
            let (z, cond) = self.replay_batch(&picks, end_to_end);
            let (steps, eps) = draw_steps_and_noise(&mut self.rng, b, d, self.c.diffusion_steps);
            let eps = Tensor::<2>::from_data(TensorData::new(eps, [b, d]), &self.train_device);
            let loss = noise_prediction_loss(&self.denoiser, z, cond, &steps, eps)?;
            total += loss.clone().into_scalar::<f32>();
            let mut grads = loss.backward();
            let denoiser_grads = GradientsParams::from_module(&mut grads, &self.denoiser);
            self.denoiser = self.denoiser_optim.step(self.c.aux_lr, self.denoiser.clone(), denoiser_grads);
            if end_to_end {
                let vib_grads = GradientsParams::from_module(&mut grads, &self.vib);
                self.vib = self.vib_optim.step(self.c.aux_lr, self.vib.clone(), vib_grads);
            }
        }
        Ok(total / self.c.aux_updates as f32)
    }

    /// With the twin: the flow-belief errors of the denoiser and of the twin on up to
    /// [`HELD_OUT`] evenly spaced samples of the newest replay rollout (this iteration's, which
    /// neither has trained on), overall and on those whose g (`g`, per rollout sample) is in the
    /// top 10%.
    pub(super) fn held_out_errors(&self, g: &[f32]) -> Result<Option<HeldOutErrors>, Error> {
        let Some(twin) = &self.twin else { return Ok(None) };
        let d = self.c.latent_dim;
        let per = g.len();
        let count = per.min(HELD_OUT);
        let rows: Vec<usize> = (0..count).map(|k| k * per / count).collect();
        let offset = (self.replay.len() - 1) * per;
        let picks: Vec<usize> = rows.iter().map(|i| offset + i).collect();
        let (z, cond) = self.replay_batch(&picks, false);
        let z = host(z);
        let g: Vec<f32> = rows.iter().map(|&i| g[i]).collect();
        let errors = |beliefs: Vec<f32>| -> Vec<f32> {
            beliefs.chunks_exact(d).zip(z.chunks_exact(d)).map(|(b, z)| rms_distance(b, z)).collect()
        };
        let weighted = errors(flow_beliefs(&self.sampler, &self.denoiser, cond.clone())?);
        let uniform = errors(flow_beliefs(&self.sampler, &twin.denoiser, cond)?);
        let (w, w_top) = overall_and_top(&weighted, &g);
        let (u, u_top) = overall_and_top(&uniform, &g);
        Ok(Some(HeldOutErrors { weighted: w, weighted_top: w_top, uniform: u, uniform_top: u_top }))
    }

    /// With the twin: as many diffusion steps as the denoiser's, on uniform replay samples.
    pub(super) fn train_twin(&mut self) -> Result<(), Error> {
        let Some(mut twin) = self.twin.take() else { return Ok(()) };
        let len = self.replay.len() * self.replay[0].w.len();
        for _ in 0..self.c.aux_updates {
            let picks = twin.picks(self.c.aux_batch, len);
            let (z, cond) = self.replay_batch(&picks, false);
            twin.train_step(z, cond, self.c.aux_lr, self.c.diffusion_steps)?;
        }
        self.twin = Some(twin);
        Ok(())
    }

    /// `aux_updates` CIB steps (Eq. 19) on uniform rollout samples with targets `y`; the mean
    /// KL. Only with the bottleneck: without it the messenger has no value target.
    pub(super) fn train_messenger(&mut self, y: &[f32]) -> Result<f32, Error> {
        let (od, md, b) = (self.obs_dim, self.c.msg_dim, self.c.aux_batch);
        let mut total = 0.0;
        for _ in 0..self.c.aux_updates {
            let (mut obs, mut target) = (Vec::with_capacity(b * od), Vec::with_capacity(b));
            for _ in 0..b {
                let i = self.rng.random_range(0..y.len());
                obs.extend_from_slice(&self.record.heard.obs[i * od..(i + 1) * od]);
                target.push(y[i]);
            }
            let eps: Vec<f32> = (0..b * md).map(|_| self.rng.sample(StandardNormal)).collect();
            let t = |v: Vec<f32>, f: usize| {
                Tensor::<2>::from_data(TensorData::new(v, [b, f]), &self.train_device)
            };
            let loss = self.vib.loss(t(obs, od), t(target, 1), t(eps, md))?;
            total += loss.kl.into_scalar::<f32>();
            let grads = GradientsParams::from_grads(loss.total.backward(), &self.vib);
            self.vib = self.vib_optim.step(self.c.aux_lr, self.vib.clone(), grads);
        }
        Ok(total / self.c.aux_updates as f32)
    }
}
