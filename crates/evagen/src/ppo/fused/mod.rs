//! The PPO minibatch gradient without autodiff: the actor and the critic as [`FusedNet`]s (a
//! plain critic is one net, EVA-Gen's V_ω(φ(s)) the chain encoder → head, a value head on the
//! actor's trunk the actor's second head), the loss of [`super::loss_grad`], and the minibatch
//! split by sequences over worker threads.
//!
//! A minibatch's units (sequences) are cut into `parts` contiguous pieces; each piece is
//! gathered, run forward and backward by its own worker with its own buffers, and the
//! workers' gradients and loss sums are added in piece order. The result depends on `parts`
//! but not on how the pool schedules the pieces, so a run is reproducible at a fixed
//! `threads` setting.

use burn::optim::GradientsParams;
use burn::tensor::Device;
use rayon::prelude::*;

use super::loss::LossCoefs;
use super::loss_grad::{LossSums, PolicySamples, ValueSamples, policy_grad, value_grad};
use super::{HostBatch, Rollout};
use crate::nn::fused::{FusedNet, Sequence, Tape};
use crate::nn::{Head, Net};

/// One worker's buffers.
#[derive(Debug, Default)]
struct Worker {
    batch: HostBatch,
    actor: Tape,
    /// One tape per net of the critic chain.
    critic: Vec<Tape>,
    d_logits: Vec<f32>,
    /// The gradient flowing down the critic chain.
    d_values: Vec<f32>,
    d_next: Vec<f32>,
    actor_grads: Vec<f32>,
    critic_grads: Vec<Vec<f32>>,
    sums: LossSums,
    /// With `Job::input_grads`: the rollout sample of every row run and the loss's gradient
    /// with respect to its actor input, pass after pass.
    inputs: InputGradients,
    d_pass: Vec<f32>,
}

/// The PPO loss's gradient with respect to the actor inputs of a minibatch's rows.
#[derive(Debug, Default)]
pub struct InputGradients {
    /// The rollout sample of every row.
    pub samples: Vec<usize>,
    /// `[rows × actor_in]`.
    pub d_input: Vec<f32>,
}

/// What one piece of a minibatch needs besides its units.
struct Job<'a> {
    actor: &'a FusedNet,
    critic: &'a [FusedNet],
    rollout: &'a Rollout,
    len: usize,
    old_values: &'a [f32],
    targets: &'a [f32],
    coefs: &'a LossCoefs,
    scale: f32,
    /// Rows per pass, if a test fixed them.
    rows_per_pass: Option<usize>,
    input_grads: bool,
}

/// Samples a worker runs forward and backward at a time with feed-forward nets: a piece is cut
/// into passes of at most this many rows, whose gradients add up, so that more of a pass's
/// buffers are still in the core's caches when its backward pass reads them. 512 rather than
/// 2048 made the feed-forward workloads 1.00–1.25× faster (results/training_throughput.md,
/// "Passes of 512 rows").
pub const ROWS_PER_PASS: usize = 512;

/// [`ROWS_PER_PASS`] for recurrent nets (passes of whole sequences): each step's products have
/// only a pass's sequences as rows, and with fewer of them the products cost more than the
/// cache saves (JaxMARL's IPPO-RNN settings on 3m ran 0.6× as fast at 512).
pub const RECURRENT_ROWS_PER_PASS: usize = 2048;

impl Worker {
    /// Adds the gradient of `units`' part of the loss to zeroed gradients, pass by pass.
    fn run(&mut self, job: &Job<'_>, units: &[(usize, usize)]) {
        self.sums = LossSums::default();
        self.inputs.samples.clear();
        self.inputs.d_input.clear();
        reset(&mut self.actor_grads, job.actor.len());
        self.critic_grads.resize_with(job.critic.len(), Vec::new);
        for (g, net) in self.critic_grads.iter_mut().zip(job.critic) {
            reset(g, net.len());
        }
        let per_unit = job.rollout.dims.agents * job.len;
        // Sequences longer than one step are a recurrent net's (feed-forward units are single steps).
        let rows =
            job.rows_per_pass.unwrap_or(if job.len > 1 { RECURRENT_ROWS_PER_PASS } else { ROWS_PER_PASS });
        for pass in units.chunks((rows / per_unit).max(1)) {
            self.accumulate(job, pass);
        }
    }

    fn accumulate(&mut self, job: &Job<'_>, units: &[(usize, usize)]) {
        let n = job.rollout.dims.agents;
        self.batch.fill(job.rollout, units, job.len, job.old_values, job.targets);
        let b = &self.batch;
        let seq = |h0| (job.actor.hidden() > 0).then_some(Sequence { h0, keep: Some(&b.keep), len: job.len });
        job.actor.forward(&b.actor_in, n, seq(&b.actor_h0), &mut self.actor);
        let logits = self.actor.output();
        self.d_logits.resize(logits.len(), 0.0);
        let samples = PolicySamples {
            logits,
            unavailable: &b.unavailable,
            actions: &b.actions,
            old_log_probs: &b.old_log_probs,
            advantages: &b.advantages,
            weights: &b.weights,
        };
        policy_grad(&samples, job.coefs, job.scale, &mut self.d_logits, &mut self.sums);
        // A value head on the actor's trunk: its values came with the logits, and both heads'
        // gradients go down the trunk together.
        let shared = job.critic.is_empty();
        if shared {
            self.value_loss(job, true);
        }
        let d_pass = job.input_grads.then_some(&mut self.d_pass);
        let d_values = shared.then_some(&self.d_values[..]);
        job.actor.backward_both(&mut self.actor, &self.d_logits, d_values, &mut self.actor_grads, d_pass);
        if job.input_grads {
            self.inputs.samples.extend_from_slice(&self.batch.samples);
            self.inputs.d_input.extend_from_slice(&self.d_pass);
        }
        if shared {
            return;
        }

        let b = &self.batch;
        let chain = job.critic.len();
        self.critic.resize_with(chain, Tape::default);
        for (k, net) in job.critic.iter().enumerate() {
            let (done, rest) = self.critic.split_at_mut(k);
            let x = done.last().map_or(&b.critic_in[..], |t| t.output());
            let seq = (net.hidden() > 0).then_some(Sequence {
                h0: &b.critic_h0,
                keep: Some(&b.keep),
                len: job.len,
            });
            net.forward(x, n, seq, &mut rest[0]);
        }
        self.value_loss(job, false);
        for (k, net) in job.critic.iter().enumerate().rev() {
            let d_input = (k > 0).then_some(&mut self.d_next);
            net.backward(&mut self.critic[k], &self.d_values, &mut self.critic_grads[k], d_input);
            std::mem::swap(&mut self.d_values, &mut self.d_next);
        }
    }

    /// The value loss of the pass's values — the actor's second head's (`shared`) or the critic
    /// chain's last outputs — into the sums, its gradient into `d_values`.
    fn value_loss(&mut self, job: &Job<'_>, shared: bool) {
        let b = &self.batch;
        let values =
            if shared { self.actor.second_output() } else { self.critic[job.critic.len() - 1].output() };
        self.d_values.resize(values.len(), 0.0);
        let samples =
            ValueSamples { values, old_values: &b.old_values, targets: &b.targets, weights: &b.weights };
        value_grad(&samples, job.coefs, job.scale, &mut self.d_values, &mut self.sums);
    }
}

fn reset(v: &mut Vec<f32>, len: usize) {
    v.clear();
    v.resize(len, 0.0);
}

/// The actor and the critic as fused networks, with a worker per piece of a minibatch.
#[derive(Debug)]
pub struct FusedLearner {
    /// The policy network.
    pub actor: FusedNet,
    /// The value network: one net, or a chain whose outputs feed the next; none when the value
    /// is the actor's second head.
    pub critic: Vec<FusedNet>,
    workers: Vec<Worker>,
    actor_grads: Vec<f32>,
    critic_grads: Vec<Vec<f32>>,
    actor_tape: Tape,
    critic_tape: Tape,
    /// Rows per pass, if a test fixed them (else [`ROWS_PER_PASS`] or
    /// [`RECURRENT_ROWS_PER_PASS`]).
    rows_per_pass: Option<usize>,
    inputs: InputGradients,
}

impl FusedLearner {
    /// Copies of `actor` and of the critic chain `critic`, or (with an empty chain) of the
    /// `value_head` on the actor's trunk; minibatches are cut into `parts` pieces.
    ///
    /// # Panics
    /// If there is neither a critic chain nor a value head, or both.
    pub fn new(actor: &Net, value_head: Option<&Head>, critic: &[&Net], parts: usize) -> FusedLearner {
        assert_ne!(value_head.is_some(), !critic.is_empty(), "a value head or a critic chain");
        FusedLearner {
            actor: FusedNet::with_second(actor, value_head),
            critic: critic.iter().map(|c| FusedNet::of(c)).collect(),
            workers: (0..parts.max(1)).map(|_| Worker::default()).collect(),
            actor_grads: Vec::new(),
            critic_grads: Vec::new(),
            actor_tape: Tape::default(),
            critic_tape: Tape::default(),
            rows_per_pass: None,
            inputs: InputGradients::default(),
        }
    }

    /// The same learner running at most `rows` samples per pass (default [`ROWS_PER_PASS`] or
    /// [`RECURRENT_ROWS_PER_PASS`]); tests use it to cut small minibatches into several passes.
    #[cfg(test)]
    pub fn with_rows_per_pass(self, rows: usize) -> FusedLearner {
        FusedLearner { rows_per_pass: Some(rows), ..self }
    }

    /// One acting step of the actor over agent-major rows (see [`FusedNet::step`]).
    pub fn act(&mut self, x: &[f32], agents: usize, h: Option<&[f32]>) -> (Vec<f32>, Option<Vec<f32>>) {
        self.actor.step(&mut self.actor_tape, x, agents, h)
    }

    /// With a value head on the actor's trunk: the (normalised, agent-major) values of the last
    /// [`Self::act`]'s rows, which the same pass computed.
    pub fn acted_values(&self) -> Option<&[f32]> {
        self.critic.is_empty().then(|| self.actor_tape.second_output())
    }

    /// One step of the critic chain (or of the actor's trunk and value head) over agent-major
    /// rows (normalised values).
    pub fn value(&mut self, x: &[f32], agents: usize, h: Option<&[f32]>) -> (Vec<f32>, Option<Vec<f32>>) {
        if self.critic.is_empty() {
            let (_, h) = self.actor.step(&mut self.critic_tape, x, agents, h);
            return (self.critic_tape.second_output().to_vec(), h);
        }
        let (mut out, mut h_out) = (x.to_vec(), None);
        for net in &self.critic {
            (out, h_out) = net.step(&mut self.critic_tape, &out, agents, h.filter(|_| net.hidden() > 0));
        }
        (out, h_out)
    }

    /// Copies the current parameters of `actor` (with its `value_head`) and of the critic chain
    /// in.
    pub fn refresh(&mut self, actor: &Net, value_head: Option<&Head>, critic: &[&Net]) {
        self.actor.refresh_with(actor, value_head);
        self.critic.iter_mut().zip(critic).for_each(|(f, c)| f.refresh(c));
    }

    /// Computes the gradient of the PPO loss of the minibatch `units` of `rollout` (see
    /// [`HostBatch::fill`]), the mean over its samples as [`super::loss::ppo_loss`], for
    /// [`FusedLearner::clip_and_register`]; returns the loss sums and the sample count. With
    /// `input_grads` the gradient with respect to the actor inputs is kept too
    /// ([`FusedLearner::input_gradients`]).
    #[allow(clippy::too_many_arguments)]
    pub fn gradients(
        &mut self,
        rollout: &Rollout,
        units: &[(usize, usize)],
        len: usize,
        old_values: &[f32],
        targets: &[f32],
        coefs: &LossCoefs,
        input_grads: bool,
    ) -> (LossSums, usize) {
        let samples = rollout.dims.agents * len * units.len();
        let job = Job {
            actor: &self.actor,
            critic: &self.critic,
            rollout,
            len,
            old_values,
            targets,
            coefs,
            scale: 1.0 / samples as f32,
            rows_per_pass: self.rows_per_pass,
            input_grads,
        };
        let pieces: Vec<&[(usize, usize)]> = units.chunks(units.len().div_ceil(self.workers.len())).collect();
        let busy = &mut self.workers[..pieces.len()];
        busy.par_iter_mut().zip(&pieces).for_each(|(w, units)| w.run(&job, units));
        reset(&mut self.actor_grads, self.actor.len());
        self.critic_grads.resize_with(self.critic.len(), Vec::new);
        for (g, net) in self.critic_grads.iter_mut().zip(&self.critic) {
            reset(g, net.len());
        }
        let mut sums = LossSums::default();
        for w in busy.iter() {
            self.actor_grads.iter_mut().zip(&w.actor_grads).for_each(|(t, g)| *t += g);
            for (total, part) in self.critic_grads.iter_mut().zip(&w.critic_grads) {
                total.iter_mut().zip(part).for_each(|(t, g)| *t += g);
            }
            sums.add(&w.sums);
        }
        self.inputs.samples.clear();
        self.inputs.d_input.clear();
        for w in busy.iter().filter(|_| input_grads) {
            self.inputs.samples.extend_from_slice(&w.inputs.samples);
            self.inputs.d_input.extend_from_slice(&w.inputs.d_input);
        }
        (sums, samples)
    }

    /// The actor-input gradient of the last [`Self::gradients`] call that asked for it.
    pub fn input_gradients(&self) -> &InputGradients {
        &self.inputs
    }

    /// Scales the last gradient so that its global L2 norm is at most `max_norm` (as
    /// [`super::clip_global_norm`]) and registers it into `out` on `device`; returns the norm
    /// before clipping.
    pub fn clip_and_register(&mut self, max_norm: f32, device: &Device, out: &mut GradientsParams) -> f32 {
        let grads = self.actor_grads.iter().chain(self.critic_grads.iter().flatten());
        let norm = grads.map(|g| f64::from(*g) * f64::from(*g)).sum::<f64>().sqrt() as f32;
        if norm > max_norm {
            let scale = max_norm / (norm + 1e-6);
            let grads = self.actor_grads.iter_mut().chain(self.critic_grads.iter_mut().flatten());
            grads.for_each(|g| *g *= scale);
        }
        self.actor.register(&self.actor_grads, device, out);
        for (net, g) in self.critic.iter().zip(&self.critic_grads) {
            net.register(g, device, out);
        }
        norm
    }
}

#[cfg(test)]
mod tests;
