//! The fused GRU: a whole BPTT chunk's input projections as one matmul, then per step the
//! hidden projection and the gate kernel; backpropagation through time in reverse.

use super::{DenseAt, FusedNet, NormAt, Sequence, Tape, pair_mut, scratch, sized};
use crate::nn::kernels::{
    NormTape, dense_forward, dense_input_grad, dense_param_grads, gru_carry, gru_gates, gru_gates_backward,
    transpose_into,
};

/// The GRU's two projections and its output norm.
#[derive(Debug, Clone, Copy)]
pub(super) struct GruAt {
    pub(super) input: DenseAt,
    pub(super) hidden: DenseAt,
    pub(super) norm: NormAt,
}

/// The GRU's saved values, rows agent-major `[N × L × B]`.
#[derive(Debug, Default)]
pub(super) struct GruTape {
    /// Input projections `[rows × 3H]` (r, z, n).
    pub(super) gi: Vec<f32>,
    /// Hidden projections `[rows × 3H]`.
    pub(super) gh: Vec<f32>,
    /// Gate values r, z, n `[rows × 3H]`.
    pub(super) gates: Vec<f32>,
    /// Hidden state entering each row's step, after the reset mask `[rows × H]`.
    pub(super) h_in: Vec<f32>,
    /// Hidden state after each row's step `[rows × H]`.
    pub(super) h_new: Vec<f32>,
    /// The reset mask of each row (1: keep the state).
    pub(super) keep: Vec<f32>,
    /// The output LayerNorm.
    pub(super) norm: NormTape,
}

/// The GRU backward pass's buffers.
#[derive(Debug, Default)]
pub(super) struct GruScratch {
    /// Gradients of the input projections `[rows × 3H]`.
    pub(super) d_gi: Vec<f32>,
    /// Gradients of the hidden projections `[rows × 3H]`.
    pub(super) d_gh: Vec<f32>,
    /// Gradient reaching one step's entering state directly, `[B × H]`.
    pub(super) direct: Vec<f32>,
    /// Gradient reaching one step's entering state through the hidden projection, `[B × H]`.
    pub(super) through: Vec<f32>,
    /// Gradient flowing into the previous step's output state, `[B × H]`.
    pub(super) carry: Vec<f32>,
    /// The hidden projection's weights transposed, `[3H × H]`, once per group and pass.
    pub(super) hidden_t: Vec<f32>,
}

impl FusedNet {
    /// The GRU over the trunk's outputs `x` (rows `[N × L × B]`), from `seq`'s state, into `t`.
    pub(super) fn gru_forward(
        &self,
        at: &GruAt,
        x: &[f32],
        agents: usize,
        seq: Sequence<'_>,
        t: &mut GruTape,
    ) {
        let h = at.norm.features;
        let rows = x.len() / at.input.input;
        let (len, b) = (seq.len, rows / (agents * seq.len));
        self.dense(&at.input, x, sized(&mut t.gi, rows * 3 * h));
        sized(&mut t.gh, rows * 3 * h);
        sized(&mut t.gates, rows * 3 * h);
        sized(&mut t.h_in, rows * h);
        sized(&mut t.h_new, rows * h);
        match seq.keep {
            Some(keep) => sized(&mut t.keep, rows).copy_from_slice(&keep[..rows]),
            None => sized(&mut t.keep, rows).fill(1.0),
        }
        for i in 0..agents {
            let g = i * self.groups / agents;
            let (wh, bh) = (&self.params[at.hidden.w(g)], &self.params[at.hidden.b(g)]);
            for l in 0..len {
                let r0 = (i * len + l) * b;
                let block = r0 * h..(r0 + b) * h;
                if l == 0 {
                    t.h_in[block.clone()].copy_from_slice(&seq.h0[i * b * h..(i + 1) * b * h]);
                } else {
                    t.h_in[block.clone()].copy_from_slice(&t.h_new[(r0 - b) * h..r0 * h]);
                }
                for (row, k) in t.h_in[block.clone()].chunks_exact_mut(h).zip(&t.keep[r0..r0 + b]) {
                    row.iter_mut().for_each(|v| *v *= k);
                }
                let gates = r0 * 3 * h..(r0 + b) * 3 * h;
                dense_forward(&t.h_in[block.clone()], wh, bh, &mut t.gh[gates.clone()]);
                gru_gates(
                    h,
                    &t.gi[gates.clone()],
                    &t.gh[gates.clone()],
                    &t.h_in[block.clone()],
                    &mut t.gates[gates],
                    &mut t.h_new[block],
                );
            }
        }
        let mut norm = std::mem::take(&mut t.norm);
        self.norm(&at.norm, &t.h_new, &mut norm);
        t.norm = norm;
    }

    /// Backpropagation through time. On entry `da` holds the gradient of the GRU's normed
    /// outputs; on return it holds the gradient of the trunk's outputs (`db` is scratch).
    pub(super) fn gru_backward(
        &self,
        at: &GruAt,
        tape: &Tape,
        s: &mut GruScratch,
        da: &mut Vec<f32>,
        db: &mut Vec<f32>,
        grads: &mut [f32],
    ) {
        let t = &tape.gru;
        let h = at.norm.features;
        let rows = t.h_new.len() / h;
        let (agents, len) = (tape.agents, tape.len);
        let b = rows / (agents * len);
        // db: the gradient of every step's output state through the output norm.
        self.norm_back(&at.norm, &t.norm, &da[..rows * h], grads, scratch(db, rows * h));
        sized(&mut s.d_gi, rows * 3 * h);
        sized(&mut s.d_gh, rows * 3 * h);
        sized(&mut s.direct, b * h);
        sized(&mut s.through, b * h);
        for i in 0..agents {
            let g = i * self.groups / agents;
            if i == 0 || g != (i - 1) * self.groups / agents {
                transpose_into(&self.params[at.hidden.w(g)], h, 3 * h, &mut s.hidden_t);
            }
            sized(&mut s.carry, b * h).fill(0.0);
            for l in (0..len).rev() {
                let r0 = (i * len + l) * b;
                let (block, gates) = (r0 * h..(r0 + b) * h, r0 * 3 * h..(r0 + b) * 3 * h);
                gru_gates_backward(
                    h,
                    &db[block.clone()],
                    &s.carry,
                    &t.gates[gates.clone()],
                    &t.gh[gates.clone()],
                    &t.h_in[block],
                    &mut s.d_gi[gates.clone()],
                    &mut s.d_gh[gates],
                    &mut s.direct,
                );
                let (dw, dbias) = pair_mut(grads, at.hidden.w(g), at.hidden.b(g));
                let d_gh = &s.d_gh[r0 * 3 * h..(r0 + b) * 3 * h];
                dense_param_grads(&t.h_in[r0 * h..(r0 + b) * h], d_gh, dw, dbias);
                dense_input_grad(d_gh, &s.hidden_t, 3 * h, &mut s.through);
                gru_carry(&s.direct, &s.through, &t.keep[r0..r0 + b], &mut s.carry);
            }
        }
        let x = self.trunk_out(tape);
        self.dense_back(&at.input, x, &s.d_gi, grads, Some(scratch(da, rows * at.input.input)));
    }
}
