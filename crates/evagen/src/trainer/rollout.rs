//! Collecting a rollout: actor and critic inputs, acting, env steps, bootstrap values.

use std::time::Instant;

use burn::module::Module;
use burn::tensor::{Device, Tensor, TensorData};

use super::{Timing, Trainer};
use crate::components::CriticInput;
use crate::envs::{EnvSpec, EpisodeMetrics, FinishedEpisode};
use crate::model::ActorCritic;
use crate::nn::Net;
use crate::nn::Recurrence;
use crate::ppo::Rollout;
use crate::ppo::dist::{masked_log_softmax, sample};

/// Writes `[E × N × Fc]` critic inputs.
pub(super) fn write_critic_inputs(
    critic: &dyn CriticInput,
    spec: &EnvSpec,
    obs: &[f32],
    state: &[f32],
    out: &mut [f32],
) {
    let (n, od, sd) = (spec.n_agents, spec.obs_dim, spec.state_dim);
    let width = critic.dim(spec);
    for (e, env_out) in out.chunks_exact_mut(n * width).enumerate() {
        for (i, row) in env_out.chunks_exact_mut(width).enumerate() {
            critic.write(spec, &obs[e * n * od..(e + 1) * n * od], &state[e * sd..(e + 1) * sd], i, row);
        }
    }
}

/// `[E × N × F]` → agent-major `[N × E × F]` (and back, with `from_agent_major`).
pub(super) fn transpose(src: &[f32], outer: usize, inner: usize, f: usize) -> Vec<f32> {
    let mut dst = vec![0.0; src.len()];
    for o in 0..outer {
        for i in 0..inner {
            let s = (o * inner + i) * f;
            let d = (i * outer + o) * f;
            dst[d..d + f].copy_from_slice(&src[s..s + f]);
        }
    }
    dst
}

/// One inference pass of a network's `forward` over agent-major rows `[N × rows × F]`, with GRU state
/// `[N × rows × H]` if the net is recurrent. Returns outputs `[N × rows × out]` and the new state.
pub(super) fn infer(
    forward: impl Fn(Tensor<3>, Option<Recurrence>) -> (Tensor<3>, Option<Tensor<3>>),
    device: &Device,
    x: Vec<f32>,
    n: usize,
    f: usize,
    h: Option<&[f32]>,
) -> (Vec<f32>, Option<Vec<f32>>) {
    let rows = x.len() / (n * f);
    let x = Tensor::<3>::from_data(TensorData::new(x, [n, rows, f]), device);
    let rec = h.map(|h| {
        let hidden = h.len() / (n * rows);
        Recurrence {
            h0: Tensor::from_data(TensorData::new(h.to_vec(), [n, rows, hidden]), device),
            keep: Tensor::ones([n, rows, 1], device),
            len: 1,
        }
    });
    let (out, h) = forward(x, rec);
    let read = |t: Tensor<3>| t.into_data().try_into_vec::<f32>().expect("f32 output");
    (read(out), h.map(read))
}

/// For every agent of every env, in env-major order `k = e·N + i`: the masked log-softmax of
/// its row of the agent-major `logits` `[N × E × A]` under its actions' availability `avail`
/// (env-major `[E × N × A]`), handed to `pick(k, log_probs)`.
pub(super) fn each_policy(
    logits: &[f32],
    avail: &[bool],
    agents: usize,
    actions: usize,
    mut pick: impl FnMut(usize, &[f32]),
) {
    let envs = avail.len() / (agents * actions);
    let mut log_probs = vec![0.0; actions];
    for e in 0..envs {
        for i in 0..agents {
            let k = e * agents + i;
            let row = (i * envs + e) * actions;
            masked_log_softmax(
                &logits[row..row + actions],
                &avail[k * actions..(k + 1) * actions],
                &mut log_probs,
            );
            pick(k, &log_probs);
        }
    }
}

/// Zeroes the agent-major GRU state `[N × E × H]` of every env in `reset`.
pub(super) fn reset_hidden(h: &mut [f32], reset: &[bool], hidden: usize) {
    let e_count = reset.len();
    for (row, chunk) in h.chunks_exact_mut(hidden).enumerate() {
        if reset[row % e_count] {
            chunk.fill(0.0);
        }
    }
}

impl Trainer {
    /// The actor's agent-major logits `[N × E × A]` for agent-major inputs `x [N × E × Fa]`
    /// under GRU state `h`, through the fused path or burn, and the new state.
    pub(super) fn actor_logits(
        &mut self,
        actor: &Net,
        x: Vec<f32>,
        h: Option<&[f32]>,
    ) -> (Vec<f32>, Option<Vec<f32>>) {
        let (n, f) = (self.spec.n_agents, self.rollout.dims.actor_in);
        match &mut self.fused {
            Some(fused) => fused.act(&x, n, h),
            None => infer(|x, r| actor.forward(x, r), &self.device, x, n, f, h),
        }
    }

    /// Values (de-normalised) of the critic inputs `[E × N × Fc]` under GRU state `h`.
    pub(super) fn values(
        &mut self,
        model: &ActorCritic,
        critic_in: &[f32],
        h: Option<&[f32]>,
    ) -> (Vec<f32>, Option<Vec<f32>>) {
        let d = self.rollout.dims;
        let x = transpose(critic_in, d.envs, d.agents, d.critic_in);
        let (v, h) = match &mut self.fused {
            Some(f) => f.value(&x, d.agents, h),
            None => infer(|x, r| model.values(x, r), &self.device, x, d.agents, d.critic_in, h),
        };
        (self.env_major_values(&v), h)
    }

    /// Agent-major normalised values `[N × E]` as env-major de-normalised ones.
    fn env_major_values(&self, v: &[f32]) -> Vec<f32> {
        let d = self.rollout.dims;
        let v = transpose(v, d.agents, d.envs, 1);
        match &self.value_norm {
            Some(vn) => v.into_iter().map(|x| vn.denormalize(x)).collect(),
            None => v,
        }
    }

    /// Collects one rollout; returns the episodes that ended during it.
    pub(super) fn collect(&mut self, timing: &mut Timing) -> Vec<EpisodeMetrics> {
        let model = self.model.valid();
        let d = self.rollout.dims;
        let (n, e_count, a) = (d.agents, d.envs, d.actions);
        let per_step = e_count * n;
        let recurrent = d.hidden > 0;
        let mut ended = Vec::new();
        let mut critic_final = vec![0.0; per_step * d.critic_in];
        if let Some(bonus) = &mut self.bonus {
            bonus.begin_rollout(&self.venv);
        }
        for t in 0..d.steps {
            let s = t * per_step;
            let r = &mut self.rollout;
            let actor_in = &mut r.actor_in[s * d.actor_in..(s + per_step) * d.actor_in];
            let start = Instant::now();
            self.ext.perceive(self.venv.obs(), self.venv.state(), actor_in, Some(s), &mut self.rng);
            timing.belief_s += start.elapsed().as_secs_f64();
            write_critic_inputs(
                &*self.critic_input,
                &self.spec,
                self.venv.obs(),
                self.venv.state(),
                &mut r.critic_in[s * d.critic_in..(s + per_step) * d.critic_in],
            );
            r.avail[s * a..(s + per_step) * a].copy_from_slice(self.venv.avail());
            r.starts[t * e_count..(t + 1) * e_count].copy_from_slice(&self.starts);
            if recurrent {
                reset_hidden(&mut self.actor_h, &self.starts, d.hidden);
                reset_hidden(&mut self.critic_h, &self.starts, d.hidden);
                let hs = s * d.hidden..(s + per_step) * d.hidden;
                r.actor_h[hs.clone()].copy_from_slice(&transpose(&self.actor_h, n, e_count, d.hidden));
                r.critic_h[hs].copy_from_slice(&transpose(&self.critic_h, n, e_count, d.hidden));
            }
            let x =
                transpose(&r.actor_in[s * d.actor_in..(s + per_step) * d.actor_in], e_count, n, d.actor_in);
            // The states are replaced by the step's new ones below, so they can be moved out.
            let h = recurrent.then(|| std::mem::take(&mut self.actor_h));
            let (logits, actor_h) = self.actor_logits(&model.actor, x, h.as_deref());
            // A value head on the actor's trunk read the actor's features in the same pass.
            let shared = self.fused.as_ref().and_then(|f| f.acted_values()).map(|v| self.env_major_values(v));
            let (values, critic_h) = match shared {
                Some(values) => (values, actor_h.clone()),
                None => {
                    let critic_in = &self.rollout.critic_in[s * d.critic_in..(s + per_step) * d.critic_in];
                    let critic_in = critic_in.to_vec();
                    let critic_h = recurrent.then(|| std::mem::take(&mut self.critic_h));
                    self.values(&model, &critic_in, critic_h.as_deref())
                }
            };
            let Rollout { avail, actions, log_probs, .. } = &mut self.rollout;
            let (rng, step_actions) = (&mut self.rng, &mut self.scratch.actions);
            each_policy(&logits, &avail[s * a..(s + per_step) * a], n, a, |k, logp| {
                let (action, lp) = sample(logp, rng);
                step_actions[k] = action;
                actions[s + k] = action;
                log_probs[s + k] = lp;
            });
            let r = &mut self.rollout;
            r.values[s..s + per_step].copy_from_slice(&values);
            let start = Instant::now();
            let finished: Vec<FinishedEpisode> = self.venv.step(&self.scratch.actions).to_vec();
            self.replay.extend(self.scratch.actions.iter().map(|&a| a as u32));
            timing.env_s += start.elapsed().as_secs_f64();
            if let Some(bonus) = &mut self.bonus {
                bonus.after_step(t, &self.venv);
            }
            ended.extend(finished.iter().map(|f| f.metrics));
            let r = &mut self.rollout;
            for e in 0..e_count {
                r.rewards[s + e * n..s + (e + 1) * n].fill(self.venv.reward()[e]);
            }
            r.terminated[t * e_count..(t + 1) * e_count].copy_from_slice(self.venv.terminated());
            r.truncated[t * e_count..(t + 1) * e_count].copy_from_slice(self.venv.truncated());
            if self.venv.truncated().iter().any(|&x| x) {
                write_critic_inputs(
                    &*self.critic_input,
                    &self.spec,
                    self.venv.final_obs(),
                    self.venv.final_state(),
                    &mut critic_final,
                );
                let h = critic_h.clone();
                let (boot, _) = self.values(&model, &critic_final, h.as_deref());
                self.rollout.bootstrap[s..s + per_step].copy_from_slice(&boot);
            }
            for e in 0..e_count {
                self.starts[e] = self.venv.terminated()[e] || self.venv.truncated()[e];
            }
            if let (Some(ah), Some(ch)) = (actor_h, critic_h) {
                self.actor_h = ah;
                self.critic_h = ch;
            }
        }
        let mut last_in = vec![0.0; per_step * d.critic_in];
        write_critic_inputs(
            &*self.critic_input,
            &self.spec,
            self.venv.obs(),
            self.venv.state(),
            &mut last_in,
        );
        if recurrent {
            reset_hidden(&mut self.critic_h, &self.starts, d.hidden);
        }
        let h = recurrent.then(|| self.critic_h.clone());
        let (last, _) = self.values(&model, &last_in, h.as_deref());
        self.rollout.last_values.copy_from_slice(&last);
        self.env_steps += (d.steps * e_count) as u64;
        ended
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    pub(super) fn transpose_round_trips() {
        let src: Vec<f32> = (0..12).map(|v| v as f32).collect();
        let t = transpose(&src, 3, 2, 2);
        assert_eq!(&t[..4], &[0.0, 1.0, 4.0, 5.0]);
        assert_eq!(transpose(&t, 2, 3, 2), src);
    }
}
