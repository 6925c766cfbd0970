//! The project's network interface: grouped dense layers, LayerNorm, MLP and GRU on burn,
//! with a fused CPU twin of the same networks ([`fused`]).
//!
//! Every layer has a leading *group* dimension `G`: `G = 1` is one network shared by all agents
//! (MAPPO's parameter sharing), `G = N` gives every agent its own weights in one batched matmul.
//! Inputs are always agent-major `[N, rows, features]`; a network reshapes them to
//! `[G, N·rows/G, features]` internally, so the caller never depends on `G`.
//!
//! Weights are orthogonal (Saxe, McClelland & Ganguli 2014, "Exact solutions to the nonlinear
//! dynamics of learning in deep linear networks"), biases zero, as in MAPPO. Parameter ids are
//! sequential, so a model rebuilt from the same config has the same ids and an optimizer state
//! saved with one copy applies to another.

pub mod fused;
mod head;
pub mod kernels;
pub mod narrow_gemm;

pub use head::Head;

use burn::module::{Module, Param, ParamId};
use burn::tensor::{Device, Tensor, TensorData, activation};
use rand::Rng;
use rand_distr::StandardNormal;
use serde::{Deserialize, Serialize};

use crate::envs::EnvRng;

/// Hidden-layer nonlinearity.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Activation {
    /// max(0, x) (MAPPO default).
    Relu,
    /// tanh(x) (MACE default).
    Tanh,
}

impl Activation {
    fn apply<const D: usize>(self, x: Tensor<D>) -> Tensor<D> {
        match self {
            Activation::Relu => activation::relu(x),
            Activation::Tanh => x.tanh(),
        }
    }

    /// The orthogonal-init gain for layers followed by this nonlinearity (PyTorch's
    /// `calculate_gain`: √2 for ReLU, 5/3 for tanh).
    fn gain(self) -> f32 {
        match self {
            Activation::Relu => std::f32::consts::SQRT_2,
            Activation::Tanh => 5.0 / 3.0,
        }
    }
}

/// Shape of one network (actor or critic).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct NetConfig {
    /// Width of every hidden layer (and of the GRU).
    pub hidden: usize,
    /// Number of hidden dense layers.
    pub layers: usize,
    /// Hidden nonlinearity.
    pub activation: Activation,
    /// LayerNorm after every hidden layer.
    pub layer_norm: bool,
    /// LayerNorm on the input features.
    pub input_norm: bool,
    /// A GRU after the dense layers (recurrent policy and critic).
    pub gru: bool,
    /// BPTT chunk length when `gru` is on.
    pub chunk_len: usize,
    /// One actor for all agents (with a one-hot agent id) instead of one per agent.
    pub shared_actor: bool,
    /// One plain critic for all agents (its input carries the agent id) instead of one per
    /// agent (MACE's independent critics). EVA-Gen's latent critic is always shared.
    pub shared_critic: bool,
    /// One trunk (dense layers and GRU) for the actor and the critic, each with its own head on
    /// its features, as JaxMARL's IPPO-RNN `ActorCriticRNN`. Needs a critic on the actor's own
    /// inputs (ippo, mace) and `shared_critic = shared_actor`.
    pub shared_trunk: bool,
    /// Width of a hidden layer (with the nonlinearity) in every head before its output layer;
    /// 0: linear heads. JaxMARL's IPPO-RNN heads have 128 ([`Head`]).
    pub head_hidden: usize,
}

impl Default for NetConfig {
    /// MAPPO's SMAC networks (docs/specs.md §4.1) without the GRU.
    fn default() -> Self {
        NetConfig {
            hidden: 64,
            layers: 2,
            activation: Activation::Relu,
            layer_norm: true,
            input_norm: true,
            gru: false,
            chunk_len: 10,
            shared_actor: true,
            shared_critic: true,
            shared_trunk: false,
            head_hidden: 0,
        }
    }
}

/// Builds parameters: a seeded generator and sequential parameter ids.
pub struct Init<'a> {
    rng: &'a mut EnvRng,
    next_id: u64,
    device: &'a Device,
}

impl<'a> Init<'a> {
    /// Parameters on `device` drawn from `rng`, with ids starting at 1.
    pub fn new(rng: &'a mut EnvRng, device: &'a Device) -> Self {
        Init { rng, next_id: 1, device }
    }

    fn param(&mut self, data: Vec<f32>, shape: [usize; 3]) -> Param<Tensor<3>> {
        let mut p = Param::from_data(TensorData::new(data, shape), self.device);
        p.id = ParamId::from(self.next_id);
        self.next_id += 1;
        p
    }

    fn constant(&mut self, shape: [usize; 3], value: f32) -> Param<Tensor<3>> {
        self.param(vec![value; shape.iter().product()], shape)
    }

    /// `groups` independent `[rows × cols]` orthogonal matrices scaled by `gain`.
    fn orthogonal(&mut self, groups: usize, rows: usize, cols: usize, gain: f32) -> Param<Tensor<3>> {
        let mut data = Vec::with_capacity(groups * rows * cols);
        for _ in 0..groups {
            data.extend(orthogonal_matrix(self.rng, rows, cols, gain));
        }
        self.param(data, [groups, rows, cols])
    }
}

/// A tensor's values on the host, as `f32`.
pub fn host<const D: usize>(t: Tensor<D>) -> Vec<f32> {
    t.into_data().convert::<f32>().try_into_vec().expect("f32 tensor")
}

/// A row-major `[rows × cols]` matrix with orthonormal rows (rows ≤ cols) or columns
/// (rows > cols), times `gain`: modified Gram–Schmidt on a standard-normal matrix.
pub fn orthogonal_matrix(rng: &mut EnvRng, rows: usize, cols: usize, gain: f32) -> Vec<f32> {
    // Orthonormalise the `short` vectors of length `long`, then lay them out as rows or columns.
    let (short, long) = (rows.min(cols), rows.max(cols));
    let mut q: Vec<Vec<f64>> = Vec::with_capacity(short);
    while q.len() < short {
        let mut v: Vec<f64> = (0..long).map(|_| rng.sample(StandardNormal)).collect();
        for u in &q {
            let dot: f64 = v.iter().zip(u).map(|(a, b)| a * b).sum();
            v.iter_mut().zip(u).for_each(|(a, b)| *a -= dot * b);
        }
        let norm = v.iter().map(|a| a * a).sum::<f64>().sqrt();
        if norm > 1e-6 {
            v.iter_mut().for_each(|a| *a /= norm);
            q.push(v);
        }
    }
    let mut out = vec![0.0; rows * cols];
    for r in 0..rows {
        for c in 0..cols {
            let x = if rows <= cols { q[r][c] } else { q[c][r] };
            out[r * cols + c] = gain * x as f32;
        }
    }
    out
}

/// `G` independent affine maps `x·W + b`, `W: [G, in, out]`.
#[derive(Module, Debug)]
pub struct Dense {
    weight: Param<Tensor<3>>,
    bias: Param<Tensor<3>>,
}

impl Dense {
    fn new(init: &mut Init<'_>, groups: usize, input: usize, output: usize, gain: f32) -> Self {
        Dense {
            weight: init.orthogonal(groups, input, output, gain),
            bias: init.constant([groups, 1, output], 0.0),
        }
    }

    fn forward(&self, x: Tensor<3>) -> Tensor<3> {
        x.matmul(self.weight.val()) + self.bias.val()
    }

    /// Multiply-add FLOPs of one row through this layer: 2·in·out.
    pub fn flops_per_row(&self) -> u64 {
        let [_, input, output] = self.weight.val().dims();
        2 * (input * output) as u64
    }
}

/// Layer normalisation over the last dimension with a per-group affine map.
#[derive(Module, Debug)]
pub struct LayerNorm {
    gamma: Param<Tensor<3>>,
    beta: Param<Tensor<3>>,
}

impl LayerNorm {
    const EPS: f32 = 1e-5;

    fn new(init: &mut Init<'_>, groups: usize, features: usize) -> Self {
        LayerNorm {
            gamma: init.constant([groups, 1, features], 1.0),
            beta: init.constant([groups, 1, features], 0.0),
        }
    }

    fn forward(&self, x: Tensor<3>) -> Tensor<3> {
        let (var, mean) = x.clone().var_mean_bias(2);
        (x - mean) / (var + Self::EPS).sqrt() * self.gamma.val() + self.beta.val()
    }
}

/// Dense layers with a nonlinearity and optional LayerNorm after each (MAPPO's `MLPBase`).
#[derive(Module, Debug)]
pub struct Mlp {
    input_norm: Option<LayerNorm>,
    layers: Vec<Dense>,
    norms: Vec<LayerNorm>,
    #[module(skip)]
    activation: Activation,
}

impl Mlp {
    fn new(init: &mut Init<'_>, groups: usize, input: usize, c: &NetConfig) -> Self {
        let input_norm = c.input_norm.then(|| LayerNorm::new(init, groups, input));
        let mut layers = Vec::with_capacity(c.layers);
        let mut norms = Vec::new();
        for l in 0..c.layers {
            let width_in = if l == 0 { input } else { c.hidden };
            layers.push(Dense::new(init, groups, width_in, c.hidden, c.activation.gain()));
            if c.layer_norm {
                norms.push(LayerNorm::new(init, groups, c.hidden));
            }
        }
        Mlp { input_norm, layers, norms, activation: c.activation }
    }

    fn forward(&self, x: Tensor<3>) -> Tensor<3> {
        let mut x = match &self.input_norm {
            Some(n) => n.forward(x),
            None => x,
        };
        for (l, layer) in self.layers.iter().enumerate() {
            x = self.activation.apply(layer.forward(x));
            if let Some(n) = self.norms.get(l) {
                x = n.forward(x);
            }
        }
        x
    }
}

/// A one-layer GRU (PyTorch's gate equations) with LayerNorm on its output (MAPPO's `RNNLayer`).
#[derive(Module, Debug)]
pub struct Gru {
    input: Dense,
    hidden: Dense,
    norm: LayerNorm,
}

impl Gru {
    fn new(init: &mut Init<'_>, groups: usize, input: usize, hidden: usize) -> Self {
        Gru {
            input: Dense::new(init, groups, input, 3 * hidden, 1.0),
            hidden: Dense::new(init, groups, hidden, 3 * hidden, 1.0),
            norm: LayerNorm::new(init, groups, hidden),
        }
    }

    /// One step: `x [G, B, in]`, `h [G, B, H]` → the new hidden state.
    fn step(&self, x: Tensor<3>, h: Tensor<3>) -> Tensor<3> {
        let gi = self.input.forward(x).chunk(3, 2);
        let gh = self.hidden.forward(h.clone()).chunk(3, 2);
        let r = activation::sigmoid(gi[0].clone() + gh[0].clone());
        let z = activation::sigmoid(gi[1].clone() + gh[1].clone());
        let n = (gi[2].clone() + r * gh[2].clone()).tanh();
        n.clone() + z * (h - n)
    }
}

/// One trunk + optional GRU + head, for `G` groups.
#[derive(Module, Debug)]
pub struct Net {
    trunk: Mlp,
    gru: Option<Gru>,
    head: Head,
    #[module(skip)]
    groups: usize,
}

/// Recurrent context of a sequence forward pass.
#[derive(Clone)]
pub struct Recurrence {
    /// Hidden state before the first step, `[N, B, H]`.
    pub h0: Tensor<3>,
    /// 0 where an episode starts at that step (reset the hidden state), else 1: `[N, L·B, 1]`.
    pub keep: Tensor<3>,
    /// Sequence length L (rows are step-major: row `l·B + b`).
    pub len: usize,
}

impl Net {
    /// A network from `input` features to `output` values; `head_gain` scales the output layer.
    pub fn new(
        init: &mut Init<'_>,
        groups: usize,
        input: usize,
        output: usize,
        head_gain: f32,
        c: &NetConfig,
    ) -> Self {
        let trunk = Mlp::new(init, groups, input, c);
        let width = if c.layers == 0 { input } else { c.hidden };
        let gru = c.gru.then(|| Gru::new(init, groups, width, c.hidden));
        let width = if c.gru { c.hidden } else { width };
        Net { trunk, gru, head: Head::new(init, groups, width, output, head_gain, c), groups }
    }

    /// Matrix-multiply FLOPs of one input row through the network, 2·Σ(in·out) over its dense
    /// layers (GRU gates and the head's hidden layer included); biases, norms and nonlinearities
    /// are not counted.
    pub fn matmul_flops_per_row(&self) -> u64 {
        let gru = self.gru.as_ref().map_or(0, |g| g.input.flops_per_row() + g.hidden.flops_per_row());
        self.trunk.layers.iter().map(Dense::flops_per_row).sum::<u64>() + gru + self.head.flops_per_row()
    }

    /// Forward pass of a feed-forward network over plain rows `x [B, F]` → `[B, out]` (with
    /// several groups the rows are agent-major, as in [`Net::forward`]).
    ///
    /// # Panics
    /// If the network has a GRU.
    pub fn forward_rows(&self, x: Tensor<2>) -> Tensor<2> {
        let [rows, features] = x.dims();
        let (out, _) = self.forward(x.reshape([1, rows, features]), None);
        let width = out.dims()[2];
        out.reshape([rows, width])
    }

    fn grouped(&self, x: Tensor<3>) -> Tensor<3> {
        let [n, rows, f] = x.dims();
        x.reshape([self.groups, n * rows / self.groups, f])
    }

    /// Forward pass over agent-major inputs `x [N, L·B, F]`.
    ///
    /// Without a GRU `rec` is ignored and the result's hidden state is `None`. With one, the rows
    /// form `L` steps of `B` sequences; returns the outputs `[N, L·B, out]` and the hidden state
    /// after the last step `[N, B, H]`.
    pub fn forward(&self, x: Tensor<3>, rec: Option<Recurrence>) -> (Tensor<3>, Option<Tensor<3>>) {
        let [n, rows, _] = x.dims();
        let (features, h) = self.features(x, rec);
        (self.apply(&self.head, features, n, rows), h)
    }

    /// [`Net::forward`] with a second head on the same features (a value head on a shared
    /// trunk, see [`Net::second_head`]): both heads' outputs `[N, L·B, ·]` and the hidden state.
    pub fn forward_with(
        &self,
        second: &Head,
        x: Tensor<3>,
        rec: Option<Recurrence>,
    ) -> (Tensor<3>, Tensor<3>, Option<Tensor<3>>) {
        let [n, rows, _] = x.dims();
        let (features, h) = self.features(x, rec);
        (self.apply(&self.head, features.clone(), n, rows), self.apply(second, features, n, rows), h)
    }

    /// A head of `output` values with output gain `gain` on this network's features, shaped as
    /// its own head (groups, width, hidden layer): a critic's value head on an actor's trunk.
    pub fn second_head(&self, init: &mut Init<'_>, output: usize, gain: f32) -> Head {
        self.head.like(init, output, gain)
    }

    /// `head` over group-major `features`, reshaped agent-major `[N, rows, out]`.
    fn apply(&self, head: &Head, features: Tensor<3>, n: usize, rows: usize) -> Tensor<3> {
        let out = head.forward(features);
        let width = out.dims()[2];
        out.reshape([n, rows, width])
    }

    /// The features the head reads, group-major `[G, N·L·B/G, W]`, and the hidden state after
    /// the last step (see [`Net::forward`]).
    fn features(&self, x: Tensor<3>, rec: Option<Recurrence>) -> (Tensor<3>, Option<Tensor<3>>) {
        let [n, rows, _] = x.dims();
        let features = self.trunk.forward(self.grouped(x));
        match (&self.gru, rec) {
            (Some(gru), Some(rec)) => {
                let width = features.dims()[2];
                let features = features.reshape([n, rows, width]);
                let b = rows / rec.len;
                let mut h = rec.h0;
                let mut outs = Vec::with_capacity(rec.len);
                for l in 0..rec.len {
                    let keep = rec.keep.clone().narrow(1, l * b, b);
                    let hidden = h.dims()[2];
                    let xl = self.grouped(features.clone().narrow(1, l * b, b));
                    let hl = self.grouped(h * keep);
                    let hn = gru.step(xl, hl).reshape([n, b, hidden]);
                    outs.push(gru.norm.forward(self.grouped(hn.clone())).reshape([n, b, hidden]));
                    h = hn;
                }
                (self.grouped(Tensor::cat(outs, 1)), Some(h))
            }
            (Some(_), None) => panic!("a recurrent network needs its hidden state"),
            (None, _) => (features, None),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;

    #[test]
    fn orthogonal_rows_and_columns() {
        let mut rng = EnvRng::seed_from_u64(3);
        for (rows, cols) in [(3, 5), (5, 3), (4, 4)] {
            let m = orthogonal_matrix(&mut rng, rows, cols, 2.0);
            let (short, long) = (rows.min(cols), rows.max(cols));
            let at = |i: usize, k: usize| {
                if rows <= cols { m[i * cols + k] } else { m[k * cols + i] }
            };
            for i in 0..short {
                for j in 0..short {
                    let dot: f32 = (0..long).map(|k| at(i, k) * at(j, k)).sum();
                    let want = if i == j { 4.0 } else { 0.0 };
                    assert!((dot - want).abs() < 1e-4, "{rows}x{cols} ({i},{j}) {dot}");
                }
            }
        }
    }

    #[test]
    fn shared_and_per_agent_nets_map_agents_to_their_groups() {
        let device = Device::flex();
        let mut rng = EnvRng::seed_from_u64(1);
        let mut init = Init::new(&mut rng, &device);
        let c = NetConfig { hidden: 8, ..NetConfig::default() };
        let net = Net::new(&mut init, 2, 3, 4, 1.0, &c);
        let x = Tensor::<3>::from_data(
            TensorData::new((0..12).map(|v| v as f32 * 0.1).collect::<Vec<_>>(), [2, 2, 3]),
            &device,
        );
        let (out, h) = net.forward(x.clone(), None);
        assert_eq!(out.dims(), [2, 2, 4]);
        assert!(h.is_none());
        // Agent 1's rows alone give agent 1's outputs: groups do not mix.
        let (one, _) = net.forward(x.clone().narrow(0, 1, 1).repeat_dim(0, 2), None);
        let a: Vec<f32> = out.narrow(0, 1, 1).into_data().try_into_vec().unwrap();
        let b: Vec<f32> = one.narrow(0, 1, 1).into_data().try_into_vec().unwrap();
        assert_eq!(a, b);
    }

    #[test]
    fn flops_count_every_dense_layer_and_rows_forward_matches_the_grouped_forward() {
        let device = Device::flex();
        let mut rng = EnvRng::seed_from_u64(5);
        let mut init = Init::new(&mut rng, &device);
        let c = NetConfig { hidden: 6, layers: 2, ..NetConfig::default() };
        let net = Net::new(&mut init, 1, 3, 4, 1.0, &c);
        assert_eq!(net.matmul_flops_per_row(), 2 * (3 * 6 + 6 * 6 + 6 * 4));
        let gru = Net::new(&mut init, 1, 3, 4, 1.0, &NetConfig { gru: true, ..c.clone() });
        assert_eq!(gru.matmul_flops_per_row(), 2 * (3 * 6 + 6 * 6 + 6 * 18 + 6 * 18 + 6 * 4));
        let hidden_heads = Net::new(&mut init, 1, 3, 4, 1.0, &NetConfig { head_hidden: 5, ..c.clone() });
        assert_eq!(hidden_heads.matmul_flops_per_row(), 2 * (3 * 6 + 6 * 6 + 6 * 5 + 5 * 4));
        let value = hidden_heads.second_head(&mut init, 1, 1.0);
        assert_eq!(value.flops_per_row(), 2 * (6 * 5 + 5));
        let x = Tensor::<2>::from_data(
            TensorData::new((0..6).map(|v| v as f32).collect::<Vec<_>>(), [2, 3]),
            &device,
        );
        let a: Vec<f32> = net.forward_rows(x.clone()).into_data().try_into_vec().unwrap();
        let b: Vec<f32> = net.forward(x.reshape([1, 2, 3]), None).0.into_data().try_into_vec().unwrap();
        assert_eq!(a, b);
    }
}
