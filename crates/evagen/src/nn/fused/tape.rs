//! The buffers of one forward pass, kept for its backward pass and reused across calls.

use crate::nn::kernels::NormTape;

use super::gru::{GruScratch, GruTape};

/// The recurrent context of a sequence pass (see [`super::Recurrence`]), on slices.
#[derive(Debug, Clone, Copy)]
pub struct Sequence<'a> {
    /// Hidden state before the first step, `[N × B × H]`.
    pub h0: &'a [f32],
    /// 0 where an episode starts at that row (reset the state), else 1, `[N × L·B]`; `None`:
    /// all 1.
    pub keep: Option<&'a [f32]>,
    /// Sequence length L.
    pub len: usize,
}

/// One dense layer's saved values: its activation output and, with LayerNorm, the norm's.
#[derive(Debug, Default)]
pub(super) struct LayerTape {
    pub(super) act: Vec<f32>,
    pub(super) norm: Option<NormTape>,
}

impl LayerTape {
    pub(super) fn out(&self) -> &[f32] {
        self.norm.as_ref().map_or(&self.act, |n| &n.out)
    }
}

/// Every intermediate value of one forward pass, kept for the backward pass; reused across
/// calls so that a pass allocates nothing once the sizes have been seen.
#[derive(Debug, Default)]
pub struct Tape {
    pub(super) agents: usize,
    pub(super) len: usize,
    pub(super) input: Vec<f32>,
    pub(super) input_norm: NormTape,
    pub(super) layers: Vec<LayerTape>,
    pub(super) gru: GruTape,
    pub(super) out: Vec<f32>,
    /// The second head's outputs (a value head on the trunk), if the net has one.
    pub(super) second: Vec<f32>,
    /// The heads' hidden-layer activations (empty for linear heads).
    pub(super) head_act: Vec<f32>,
    pub(super) second_act: Vec<f32>,
    pub(super) grad_a: Vec<f32>,
    pub(super) grad_b: Vec<f32>,
    /// The gradient of a head's hidden layer.
    pub(super) grad_head: Vec<f32>,
    pub(super) gru_scratch: GruScratch,
}

impl Tape {
    /// The network's outputs of the last forward pass, `[rows × out]`.
    pub fn output(&self) -> &[f32] {
        &self.out
    }

    /// The second head's outputs of the last forward pass, `[rows × out₂]` (empty without one).
    pub fn second_output(&self) -> &[f32] {
        &self.second
    }
}

pub(super) fn sized(v: &mut Vec<f32>, len: usize) -> &mut [f32] {
    v.resize(len, 0.0);
    &mut v[..len]
}

/// `v[..len]`, growing `v` if it is shorter (scratch whose every element is written before it
/// is read, so a shorter use keeps the longer buffer).
pub(super) fn scratch(v: &mut Vec<f32>, len: usize) -> &mut [f32] {
    if v.len() < len {
        v.resize(len, 0.0);
    }
    &mut v[..len]
}

pub(super) fn sized_norm(t: &mut NormTape, rows: usize, features: usize) {
    t.xhat.resize(rows * features, 0.0);
    t.out.resize(rows * features, 0.0);
    t.rstd.resize(rows, 0.0);
}
