//! A hand-fused forward and backward pass of a [`Net`] on flat `f32` buffers: the PPO
//! learner's hot path on the CPU.
//!
//! burn's autodiff runs every element-wise op of the small actor-critic as its own pass over a
//! fresh tensor; here each layer is one matrix product plus one fused pass, the GRU's input
//! projections for a whole BPTT chunk are one product, and every buffer lives in a reusable
//! [`Tape`]. The math is exactly [`Net::forward`]'s (tests compare outputs and gradients with
//! burn's autodiff on random networks); the parameters stay in the burn module, which remains
//! the single source of truth for the optimizer and checkpoints: [`FusedNet::refresh`] copies
//! them in, [`FusedNet::register`] hands gradients back.

mod gru;
mod layout;
mod tape;

use gru::GruAt;
use layout::{DenseAt, HeadAt, NormAt, Slot, pair_mut};
use tape::{LayerTape, scratch, sized, sized_norm};
pub use tape::{Sequence, Tape};

use super::Activation;
#[cfg(doc)]
use super::Net;
use super::kernels::{NormTape, dense_backward, dense_forward, layer_norm_backward, layer_norm_forward};

/// A [`Net`]'s parameters as one flat vector, with its forward and backward passes.
#[derive(Debug, Clone)]
pub struct FusedNet {
    params: Vec<f32>,
    slots: Vec<Slot>,
    groups: usize,
    activation: Activation,
    input_norm: Option<NormAt>,
    layers: Vec<DenseAt>,
    norms: Vec<NormAt>,
    gru: Option<GruAt>,
    head: HeadAt,
    /// A second head on the same features (a value head on a shared trunk).
    second: Option<HeadAt>,
}

impl FusedNet {
    /// Dense layer `d` over the group-major rows of `x` into `y`.
    fn dense(&self, d: &DenseAt, x: &[f32], y: &mut [f32]) {
        let (px, py) = (x.len() / self.groups, y.len() / self.groups);
        for g in 0..self.groups {
            dense_forward(
                &x[g * px..(g + 1) * px],
                &self.params[d.w(g)],
                &self.params[d.b(g)],
                &mut y[g * py..(g + 1) * py],
            );
        }
    }

    fn norm(&self, n: &NormAt, x: &[f32], tape: &mut NormTape) {
        let rows = x.len() / n.features;
        sized_norm(tape, rows, n.features);
        let per = x.len() / self.groups;
        for g in 0..self.groups {
            let first = g * rows / self.groups;
            layer_norm_forward(
                &x[g * per..(g + 1) * per],
                &self.params[n.gamma(g)],
                &self.params[n.beta(g)],
                tape,
                first,
            );
        }
    }

    /// Forward pass over agent-major rows `x [N × L·B × in]` (see [`Net::forward`]); the
    /// outputs are in `tape.output()`. A recurrent network needs `seq`.
    ///
    /// # Panics
    /// If `x` is not a whole number of rows per agent, or a GRU gets no `seq`.
    pub fn forward(&self, x: &[f32], agents: usize, seq: Option<Sequence<'_>>, tape: &mut Tape) {
        let f = self.input_width();
        assert!(
            x.len().is_multiple_of(f * agents),
            "fused forward: {} inputs for {agents} agents of {f}",
            x.len()
        );
        let rows = x.len() / f;
        tape.agents = agents;
        sized(&mut tape.input, x.len()).copy_from_slice(x);
        if let Some(n) = &self.input_norm {
            let mut t = std::mem::take(&mut tape.input_norm);
            self.norm(n, x, &mut t);
            tape.input_norm = t;
        }
        tape.layers.resize_with(self.layers.len(), LayerTape::default);
        for (l, d) in self.layers.iter().enumerate() {
            let (done, rest) = tape.layers.split_at_mut(l);
            let x = match done.last() {
                Some(prev) => prev.out(),
                None if self.input_norm.is_some() => &tape.input_norm.out,
                None => &tape.input,
            };
            let layer = &mut rest[0];
            self.dense(d, x, sized(&mut layer.act, rows * d.output));
            self.activation.forward_slice(&mut layer.act);
            match self.norms.get(l) {
                Some(n) => {
                    let mut t = layer.norm.take().unwrap_or_default();
                    self.norm(n, &layer.act, &mut t);
                    layer.norm = Some(t);
                }
                None => layer.norm = None,
            }
        }
        if let Some(gru) = &self.gru {
            let seq = seq.expect("a recurrent network needs its hidden state");
            tape.len = seq.len;
            let mut g = std::mem::take(&mut tape.gru);
            self.gru_forward(gru, self.trunk_out(tape), agents, seq, &mut g);
            tape.gru = g;
        } else {
            tape.len = 1;
        }
        let [mut out, mut second, mut act, mut second_act] =
            [&mut tape.out, &mut tape.second, &mut tape.head_act, &mut tape.second_act].map(std::mem::take);
        let features = self.features(tape);
        self.head_forward(&self.head, features, &mut act, &mut out);
        match &self.second {
            Some(s) => self.head_forward(s, features, &mut second_act, &mut second),
            None => second.clear(),
        }
        (tape.out, tape.second, tape.head_act, tape.second_act) = (out, second, act, second_act);
    }

    /// Head `h` over `features`: its hidden layer's activations into `act` (emptied without
    /// one), its outputs into `out`.
    fn head_forward(&self, h: &HeadAt, features: &[f32], act: &mut Vec<f32>, out: &mut Vec<f32>) {
        let rows = features.len() / h.input();
        let x = match &h.hidden {
            Some(d) => {
                self.dense(d, features, sized(act, rows * d.output));
                self.activation.forward_slice(act);
                &act[..]
            }
            None => {
                act.clear();
                features
            }
        };
        self.dense(&h.out, x, sized(out, rows * h.out.output));
    }

    /// Head `h`'s backward from its outputs' gradient `d_out`: adds its parameters' gradients
    /// to `grads` and writes its input features' gradient to `d_features`, through `d_hidden`
    /// (scratch) with a hidden layer whose activations were `act`.
    #[allow(clippy::too_many_arguments)]
    fn head_back(
        &self,
        h: &HeadAt,
        features: &[f32],
        act: &[f32],
        d_out: &[f32],
        grads: &mut [f32],
        d_hidden: &mut Vec<f32>,
        d_features: &mut [f32],
    ) {
        match &h.hidden {
            Some(d) => {
                let dh = scratch(d_hidden, act.len());
                self.dense_back(&h.out, act, d_out, grads, Some(&mut *dh));
                self.activation.backward_slice(act, dh);
                self.dense_back(d, features, dh, grads, Some(d_features));
            }
            None => self.dense_back(&h.out, features, d_out, grads, Some(d_features)),
        }
    }

    /// The features the heads read in the tape's last forward pass: the GRU's (normalised)
    /// output, or the trunk's.
    fn features<'t>(&self, tape: &'t Tape) -> &'t [f32] {
        if self.gru.is_some() { &tape.gru.norm.out } else { self.trunk_out(tape) }
    }

    /// The trunk's output of the tape's last forward pass.
    fn trunk_out<'t>(&self, tape: &'t Tape) -> &'t [f32] {
        match tape.layers.last() {
            Some(l) => l.out(),
            None if self.input_norm.is_some() => &tape.input_norm.out,
            None => &tape.input,
        }
    }

    /// One inference step over agent-major rows `x [N × B × in]` with GRU state
    /// `h [N × B × H]` for a recurrent net: the outputs `[N × B × out]` and the new state.
    pub fn step(
        &self,
        tape: &mut Tape,
        x: &[f32],
        agents: usize,
        h: Option<&[f32]>,
    ) -> (Vec<f32>, Option<Vec<f32>>) {
        self.forward(x, agents, h.map(|h0| Sequence { h0, keep: None, len: 1 }), tape);
        let h = h.map(|_| {
            let mut out = Vec::new();
            self.final_hidden(tape, &mut out);
            out
        });
        (tape.output().to_vec(), h)
    }

    /// The hidden state after the last step of the tape's last forward pass, `[N × B × H]`.
    pub fn final_hidden(&self, tape: &Tape, out: &mut Vec<f32>) {
        let h = self.hidden();
        let rows = tape.gru.h_new.len() / h;
        let b = rows / (tape.agents * tape.len);
        out.clear();
        for i in 0..tape.agents {
            let r0 = (i * tape.len + tape.len - 1) * b;
            out.extend_from_slice(&tape.gru.h_new[r0 * h..(r0 + b) * h]);
        }
    }

    /// Backward pass of the tape's last forward pass: adds to `grads` (this net's layout) the
    /// gradient of a loss whose gradient with respect to the outputs is `d_out` `[rows × out]`.
    /// The initial hidden state gets no gradient; the inputs get theirs in `d_input` when
    /// asked (chained networks), `[rows × in]`.
    pub fn backward(
        &self,
        tape: &mut Tape,
        d_out: &[f32],
        grads: &mut [f32],
        d_input: Option<&mut Vec<f32>>,
    ) {
        self.backward_both(tape, d_out, None, grads, d_input);
    }

    /// [`FusedNet::backward`] of a net with a second head, whose outputs' gradient is
    /// `d_second` `[rows × out₂]`: both heads' gradients flow into the shared features.
    ///
    /// # Panics
    /// If `d_second` is given to a net without a second head, or not to one with it.
    pub fn backward_both(
        &self,
        tape: &mut Tape,
        d_out: &[f32],
        d_second: Option<&[f32]>,
        grads: &mut [f32],
        d_input: Option<&mut Vec<f32>>,
    ) {
        assert_eq!(grads.len(), self.params.len(), "gradient layout");
        let rows = d_out.len() / self.head.out.output;
        let mut da = std::mem::take(&mut tape.grad_a);
        let mut db = std::mem::take(&mut tape.grad_b);
        let mut dh = std::mem::take(&mut tape.grad_head);
        let head_in = self.features(tape);
        let width = rows * self.head.input();
        self.head_back(&self.head, head_in, &tape.head_act, d_out, grads, &mut dh, scratch(&mut da, width));
        match (&self.second, d_second) {
            (Some(s), Some(d)) => {
                self.head_back(s, head_in, &tape.second_act, d, grads, &mut dh, scratch(&mut db, width));
                da[..width].iter_mut().zip(&db[..width]).for_each(|(a, b)| *a += b);
            }
            (None, None) => {}
            _ => panic!("a second head's gradient goes with a net that has one"),
        }
        if let Some(gru) = &self.gru {
            let mut scratch = std::mem::take(&mut tape.gru_scratch);
            self.gru_backward(gru, tape, &mut scratch, &mut da, &mut db, grads);
            tape.gru_scratch = scratch;
        }
        for (l, d) in self.layers.iter().enumerate().rev() {
            let layer = &tape.layers[l];
            if let (Some(n), Some(t)) = (self.norms.get(l), &layer.norm) {
                self.norm_back(n, t, &da[..rows * n.features], grads, scratch(&mut db, rows * n.features));
                std::mem::swap(&mut da, &mut db);
            }
            let dy = &mut da[..rows * d.output];
            self.activation.backward_slice(&layer.act, dy);
            let x = match l {
                0 if self.input_norm.is_some() => &tape.input_norm.out,
                0 => &tape.input,
                _ => tape.layers[l - 1].out(),
            };
            let dx = (l > 0 || self.input_norm.is_some() || d_input.is_some())
                .then(|| scratch(&mut db, rows * d.input));
            self.dense_back(d, x, dy, grads, dx);
            std::mem::swap(&mut da, &mut db);
        }
        if let Some(n) = &self.input_norm {
            self.norm_back(
                n,
                &tape.input_norm,
                &da[..rows * n.features],
                grads,
                scratch(&mut db, rows * n.features),
            );
            std::mem::swap(&mut da, &mut db);
        }
        if let Some(out) = d_input {
            out.clear();
            out.extend_from_slice(&da[..rows * self.input_width()]);
        }
        tape.grad_a = da;
        tape.grad_b = db;
        tape.grad_head = dh;
    }

    /// Dense layer `d`'s backward over group-major rows.
    fn dense_back(&self, d: &DenseAt, x: &[f32], dy: &[f32], grads: &mut [f32], mut dx: Option<&mut [f32]>) {
        let (px, py) = (x.len() / self.groups, dy.len() / self.groups);
        for g in 0..self.groups {
            let (dw, dbias) = pair_mut(grads, d.w(g), d.b(g));
            dense_backward(
                &x[g * px..(g + 1) * px],
                &self.params[d.w(g)],
                &dy[g * py..(g + 1) * py],
                dw,
                dbias,
                dx.as_deref_mut().map(|dx| &mut dx[g * px..(g + 1) * px]),
            );
        }
    }

    /// LayerNorm `n`'s backward over group-major rows.
    fn norm_back(&self, n: &NormAt, t: &NormTape, dy: &[f32], grads: &mut [f32], dx: &mut [f32]) {
        let rows = dy.len() / n.features;
        let per = dy.len() / self.groups;
        for g in 0..self.groups {
            let (dgamma, dbeta) = pair_mut(grads, n.gamma(g), n.beta(g));
            layer_norm_backward(
                &dy[g * per..(g + 1) * per],
                t,
                g * rows / self.groups,
                &self.params[n.gamma(g)],
                dgamma,
                dbeta,
                &mut dx[g * per..(g + 1) * per],
            );
        }
    }
}

#[cfg(test)]
mod tests;
