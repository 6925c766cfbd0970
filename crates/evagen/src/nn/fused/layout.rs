//! Where a [`FusedNet`]'s parameters live in its flat vector, and how they come from and go
//! back to the burn module: copied in by [`FusedNet::of`] and [`FusedNet::refresh`], gradients
//! registered per tensor by [`FusedNet::register`].

use std::ops::Range;

use burn::module::{Param, ParamId};
use burn::optim::GradientsParams;
use burn::tensor::{Device, Tensor, TensorData};

use super::FusedNet;
use super::gru::GruAt;
use crate::nn::{Dense, Head, LayerNorm, Net};

/// Where a dense layer's weight `[G × in × out]` and bias `[G × out]` start in the flat vector.
#[derive(Debug, Clone, Copy)]
pub(super) struct DenseAt {
    pub(super) w: usize,
    pub(super) b: usize,
    pub(super) input: usize,
    pub(super) output: usize,
}

impl DenseAt {
    pub(super) fn w(&self, g: usize) -> Range<usize> {
        let s = self.w + g * self.input * self.output;
        s..s + self.input * self.output
    }
    pub(super) fn b(&self, g: usize) -> Range<usize> {
        let s = self.b + g * self.output;
        s..s + self.output
    }
}

/// Where a head's layers start: its hidden layer (if any), then its output layer.
#[derive(Debug, Clone, Copy)]
pub(super) struct HeadAt {
    pub(super) hidden: Option<DenseAt>,
    pub(super) out: DenseAt,
}

impl HeadAt {
    /// Width of the features the head reads.
    pub(super) fn input(&self) -> usize {
        self.hidden.map_or(self.out.input, |d| d.input)
    }
}

/// Where a LayerNorm's γ and β `[G × F]` start.
#[derive(Debug, Clone, Copy)]
pub(super) struct NormAt {
    pub(super) gamma: usize,
    pub(super) beta: usize,
    pub(super) features: usize,
}

impl NormAt {
    pub(super) fn gamma(&self, g: usize) -> Range<usize> {
        self.gamma + g * self.features..self.gamma + (g + 1) * self.features
    }
    pub(super) fn beta(&self, g: usize) -> Range<usize> {
        self.beta + g * self.features..self.beta + (g + 1) * self.features
    }
}

/// One parameter tensor of the burn module: its id and its place in the flat vector.
#[derive(Debug, Clone, Copy)]
pub(super) struct Slot {
    pub(super) id: ParamId,
    pub(super) offset: usize,
    pub(super) dims: [usize; 3],
}

/// Collects parameters into the flat vector in a fixed order.
#[derive(Default)]
struct Builder {
    params: Vec<f32>,
    slots: Vec<Slot>,
}

impl Builder {
    fn push(&mut self, p: &Param<Tensor<3>>) -> usize {
        let t = p.val();
        let dims = t.dims();
        let offset = self.params.len();
        self.params.extend(t.into_data().try_into_vec::<f32>().expect("f32 parameters"));
        self.slots.push(Slot { id: p.id, offset, dims });
        offset
    }
    fn dense(&mut self, d: &Dense) -> DenseAt {
        let [_, input, output] = d.weight.val().dims();
        DenseAt { w: self.push(&d.weight), b: self.push(&d.bias), input, output }
    }
    fn head(&mut self, h: &Head) -> HeadAt {
        let hidden = h.hidden.as_ref().map(|d| self.dense(d));
        let [_, input, output] = h.weight.val().dims();
        HeadAt { hidden, out: DenseAt { w: self.push(&h.weight), b: self.push(&h.bias), input, output } }
    }
    fn norm(&mut self, n: &LayerNorm) -> NormAt {
        let features = n.gamma.val().dims()[2];
        NormAt { gamma: self.push(&n.gamma), beta: self.push(&n.beta), features }
    }
}

/// Two disjoint mutable ranges of `v`, the first before the second.
pub(super) fn pair_mut(v: &mut [f32], first: Range<usize>, second: Range<usize>) -> (&mut [f32], &mut [f32]) {
    assert!(first.end <= second.start);
    let (a, b) = v.split_at_mut(second.start);
    (&mut a[first], &mut b[..second.end - second.start])
}

impl FusedNet {
    /// The parameters of `net`, copied.
    pub fn of(net: &Net) -> FusedNet {
        FusedNet::with_second(net, None)
    }

    /// The parameters of `net` and of a `second` head on its features (see
    /// [`Net::second_head`]), copied.
    pub fn with_second(net: &Net, second: Option<&Head>) -> FusedNet {
        let mut b = Builder::default();
        let input_norm = net.trunk.input_norm.as_ref().map(|n| b.norm(n));
        let layers = net.trunk.layers.iter().map(|d| b.dense(d)).collect();
        let norms = net.trunk.norms.iter().map(|n| b.norm(n)).collect();
        let gru = net.gru.as_ref().map(|g| GruAt {
            input: b.dense(&g.input),
            hidden: b.dense(&g.hidden),
            norm: b.norm(&g.norm),
        });
        let head = b.head(&net.head);
        let second = second.map(|h| b.head(h));
        FusedNet {
            params: b.params,
            slots: b.slots,
            groups: net.groups,
            activation: net.trunk.activation,
            input_norm,
            layers,
            norms,
            gru,
            head,
            second,
        }
    }

    /// Copies `net`'s current parameter values in (after an optimizer step).
    pub fn refresh(&mut self, net: &Net) {
        self.refresh_with(net, None);
    }

    /// Copies the current parameter values of `net` and of its `second` head in.
    pub fn refresh_with(&mut self, net: &Net, second: Option<&Head>) {
        self.params = FusedNet::with_second(net, second).params;
    }

    /// Number of parameters (the length of a gradient vector).
    pub fn len(&self) -> usize {
        self.params.len()
    }

    /// Whether the network has no parameters (never true for a built [`Net`]).
    pub fn is_empty(&self) -> bool {
        self.params.is_empty()
    }

    /// Width of the GRU state (0 without a GRU).
    pub fn hidden(&self) -> usize {
        self.gru.map_or(0, |g| g.norm.features)
    }

    /// Registers the flat gradient `grads` (this net's layout) into `out`, one tensor per
    /// parameter, on `device`.
    pub fn register(&self, grads: &[f32], device: &Device, out: &mut GradientsParams) {
        for s in &self.slots {
            let len: usize = s.dims.iter().product();
            let data = TensorData::new(grads[s.offset..s.offset + len].to_vec(), s.dims);
            out.register(s.id, Tensor::<3>::from_data(data, device));
        }
    }

    pub(super) fn input_width(&self) -> usize {
        self.input_norm.map_or_else(
            || {
                self.layers
                    .first()
                    .map_or_else(|| self.gru.map_or(self.head.input(), |g| g.input.input), |d| d.input)
            },
            |n| n.features,
        )
    }
}
