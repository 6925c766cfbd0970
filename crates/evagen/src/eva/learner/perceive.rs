//! EVA-Gen's per-step perception: messages over the channel, then the batched DDIM beliefs of
//! every agent of every env, and what a rollout records of them.

use burn::module::Module;
use burn::tensor::{Tensor, TensorData};
use rand::Rng;
use rand_distr::StandardNormal;

use super::{EvaGen, acting_denoiser, host};
use crate::components::write_one_hot;
use crate::envs::EnvRng;
use crate::eva::channel::{Channel, Reception, quantise};
use crate::eva::config::BeliefKind;
use crate::eva::rectification::belief_spread;

impl EvaGen {
    /// Perception for observations `obs [E × N × obs_dim]` and states `state [E × state_dim]`:
    /// writes the actor inputs `[E × N × actor_dim]`. With `record = Some(s)` the targets,
    /// conditions, beliefs and spreads are kept as rollout samples `s..s + E·N`. Channel losses
    /// and the DDIM start noise are drawn from `rng`.
    pub fn perceive(
        &mut self,
        obs: &[f32],
        state: &[f32],
        out: &mut [f32],
        record: Option<usize>,
        rng: &mut EnvRng,
    ) {
        let (n, od, md, d, m) =
            (self.n, self.obs_dim, self.c.msg_dim, self.c.latent_dim, self.c.belief_samples);
        let rows = obs.len() / od;
        let cd = Channel::context_dim(md);
        if let Some(f) = &mut self.fused {
            f.refresh(&self.vib, acting_denoiser(&self.acting, &self.denoiser), self.target.target());
        }
        let means = match &mut self.fused {
            Some(f) => f.message_means(obs, md),
            None => {
                let obs_t = Tensor::<2>::from_data(TensorData::new(obs.to_vec(), [rows, od]), &self.device);
                host(self.vib.valid().encode(obs_t).mean)
            }
        };
        let messages: Vec<f32> = means.into_iter().map(|x| quantise(x, self.bits)).collect();
        let mut contexts = vec![0.0; rows * cd];
        let mut receptions = Vec::with_capacity(rows / n);
        for (msg, ctx) in messages.chunks_exact(n * md).zip(contexts.chunks_exact_mut(n * cd)) {
            let mut r = Reception::new(n, md);
            self.channel.transmit(rng, &mut r);
            r.aggregate(msg, ctx);
            receptions.push(r);
        }
        let cw = self.cond_dim();
        let mut cond = Vec::with_capacity(rows * cw);
        for r in 0..rows {
            cond.extend_from_slice(&obs[r * od..(r + 1) * od]);
            cond.extend_from_slice(&contexts[r * cd..(r + 1) * cd]);
        }
        // DDIM chains, each a block of `rows` rows: with the flow belief first one from z_K = 0,
        // then the random ones: M while training (for σ̄), else as many as the belief is made of.
        let flow = self.c.belief == BeliefKind::Flow;
        let fixed = usize::from(flow);
        let random = match (record, self.c.belief) {
            (Some(_), _) | (None, BeliefKind::Mean) => m,
            (None, BeliefKind::Sample) => 1,
            (None, BeliefKind::Flow) => 0,
        };
        let mut z = vec![0.0; (fixed + random) * rows * d];
        z[fixed * rows * d..].iter_mut().for_each(|v| *v = rng.sample(StandardNormal));
        self.sample_beliefs(&mut z, &cond);
        let (start_at_zero, samples) = z.split_at(fixed * rows * d);
        let belief: Vec<f32> = match self.c.belief {
            BeliefKind::Flow => start_at_zero.to_vec(),
            BeliefKind::Mean => (0..rows * d)
                .map(|k| (0..m).map(|s| samples[s * rows * d + k]).sum::<f32>() / m as f32)
                .collect(),
            BeliefKind::Sample => samples[..rows * d].to_vec(),
        };
        let width = out.len() / rows;
        for (r, row) in out.chunks_exact_mut(width).enumerate() {
            row[..d].copy_from_slice(&belief[r * d..(r + 1) * d]);
            let rest = &mut row[d..];
            let obs_part = rest.len() - n;
            rest[..obs_part].copy_from_slice(&obs[r * od..r * od + obs_part]);
            write_one_hot(r % n, &mut rest[obs_part..]);
        }
        let Some(s0) = record else { return };
        let mut spread = vec![0.0; rows];
        let mut one = vec![0.0; m * d];
        for (r, s) in spread.iter_mut().enumerate() {
            for k in 0..m {
                one[k * d..(k + 1) * d].copy_from_slice(&samples[(k * rows + r) * d..(k * rows + r + 1) * d]);
            }
            *s = belief_spread(&one, m, d);
        }
        let envs = rows / n;
        let sd = state.len() / envs;
        let targets = match &mut self.fused {
            Some(f) => f.target_latents(state),
            None => {
                let states =
                    Tensor::<2>::from_data(TensorData::new(state.to_vec(), [envs, sd]), &self.device);
                host(self.target.target().forward_rows(states))
            }
        };
        let rec = &mut self.record;
        for r in 0..rows {
            let k = s0 + r;
            let e = r / n;
            rec.z[k * d..(k + 1) * d].copy_from_slice(&targets[e * d..(e + 1) * d]);
            rec.belief[k * d..(k + 1) * d].copy_from_slice(&belief[r * d..(r + 1) * d]);
            let (i, reception, heard) = (r % n, &receptions[e], &mut rec.heard);
            heard.obs[k * od..(k + 1) * od].copy_from_slice(&obs[r * od..(r + 1) * od]);
            heard.mix[k * n..(k + 1) * n].copy_from_slice(&reception.mix[i * n..(i + 1) * n]);
            heard.noise[k * md..(k + 1) * md].copy_from_slice(&reception.noise[i * md..(i + 1) * md]);
            heard.fraction[k] = reception.fraction[i];
            let agents = &spread[e * n..(e + 1) * n];
            rec.sigma[k] = agents.iter().sum::<f32>() / n as f32;
        }
    }

    /// Replaces the DDIM starts `z` (blocks of B rows `[chains·B × d]`) by the beliefs, row r of
    /// every block conditioned on row r of `cond` `[B × cond_dim]`.
    fn sample_beliefs(&mut self, z: &mut [f32], cond: &[f32]) {
        let (d, cw) = (self.c.latent_dim, self.cond_dim());
        let (rows, b) = (z.len() / d, cond.len() / cw);
        if rows == 0 {
            return;
        }
        match &mut self.fused {
            Some(f) => f.ddim.sample(&self.sampler, acting_denoiser(&self.acting, &self.denoiser), z, cond),
            None => {
                let start = Tensor::<2>::from_data(TensorData::new(z.to_vec(), [rows, d]), &self.device);
                let cond = Tensor::<2>::from_data(TensorData::new(cond.to_vec(), [b, cw]), &self.device)
                    .repeat_dim(0, rows / b);
                let acting = acting_denoiser(&self.acting, &self.denoiser);
                let beliefs = self.sampler.sample(&acting.valid(), start, cond);
                z.copy_from_slice(&host(beliefs.expect("shapes are the learner's own")));
            }
        }
    }
}
