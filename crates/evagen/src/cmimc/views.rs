//! CMiMC's local and collaborative views of a batch of teams: each agent's local embedding
//! e_i = f(o_i), its message u_i = quantise(g(e_i)) over the channel, the received messages
//! decoded to views v_ij = P(ũ_ij), and the collaborative view h_i = Σ_j a_ij v_ij with a
//! learned softmax weighting a_ij ∝ exp s([e_i, v_ij]) over the senders i heard (itself
//! included) — DiscoNet's per-pixel `PixelWeightedFusion` (softmax over agents of a score of
//! [ego, neighbour] features) with the pixel grid gone.

use burn::module::Module;
use burn::tensor::activation::softmax;
use burn::tensor::{Device, Int, Tensor, TensorData};

use crate::eva::channel::quantise_straight_through;
use crate::nn::{Init, Net, NetConfig};

/// What a batch of teams heard: rows are receivers, team-major (`t·N + i`).
pub struct Heard<'a> {
    /// Observations `[T·N × obs_dim]`.
    pub obs: &'a [f32],
    /// 1 where receiver i got sender j's message (its own always), else 0: `[T·N × N]`.
    pub received: &'a [f32],
    /// The corruption of each received message `[T·N × N × msg_dim]`.
    pub noise: &'a [f32],
}

/// The networks of CMiMC's views.
#[derive(Module, Debug)]
pub struct Views {
    encoder: Net,
    message: Net,
    decoder: Net,
    fusion: Net,
    #[module(skip)]
    agents: usize,
    #[module(skip)]
    obs_dim: usize,
    #[module(skip)]
    msg_dim: usize,
    #[module(skip)]
    bits: u32,
}

/// A linear map (a network without hidden layers or norms).
fn linear(init: &mut Init<'_>, input: usize, output: usize) -> Net {
    let c = NetConfig { layers: 0, input_norm: false, layer_norm: false, gru: false, ..NetConfig::default() };
    Net::new(init, 1, input, output, 1.0, &c)
}

impl Views {
    /// Views of `agents` agents' `obs_dim`-wide observations: `embed`-wide embeddings from an
    /// encoder of the run's shape `c`, `msg_dim`-wide messages of `bits` bits per dimension.
    pub fn new(
        init: &mut Init<'_>,
        agents: usize,
        obs_dim: usize,
        embed: usize,
        msg_dim: usize,
        bits: u32,
        c: &NetConfig,
    ) -> Self {
        let feed_forward = NetConfig { gru: false, ..c.clone() };
        let score = NetConfig { layers: 1, input_norm: false, layer_norm: false, ..feed_forward.clone() };
        Views {
            encoder: Net::new(init, 1, obs_dim, embed, 1.0, &feed_forward),
            message: linear(init, embed, msg_dim),
            decoder: linear(init, msg_dim, embed),
            fusion: Net::new(init, 1, 2 * embed, 1, 1.0, &score),
            agents,
            obs_dim,
            msg_dim,
            bits,
        }
    }

    /// The local embeddings e `[T·N × embed]` and collaborative views h `[T·N × embed]` of the
    /// teams that heard `heard`, on `device`.
    pub fn forward(&self, heard: &Heard<'_>, device: &Device) -> (Tensor<2>, Tensor<2>) {
        let n = self.agents;
        let rows = heard.obs.len() / self.obs_dim;
        let tensor = |v: &[f32], cols: usize| {
            Tensor::<2>::from_data(TensorData::new(v.to_vec(), [v.len() / cols, cols]), device)
        };
        let e = self.encoder.forward_rows(tensor(heard.obs, self.obs_dim));
        let u = quantise_straight_through(self.message.forward_rows(e.clone()), self.bits);
        let (senders, receivers): (Vec<i64>, Vec<i64>) =
            (0..rows * n).map(|p| ((p / n / n * n + p % n) as i64, (p / n) as i64)).unzip();
        let index = |v: Vec<i64>| Tensor::<1, Int>::from_data(TensorData::new(v, [rows * n]), device);
        let received = u.select(0, index(senders)) + tensor(heard.noise, self.msg_dim);
        let views = self.decoder.forward_rows(received);
        let embed = views.dims()[1];
        let pairs = Tensor::cat(vec![e.clone().select(0, index(receivers)), views.clone()], 1);
        let deaf: Vec<f32> = heard.received.iter().map(|&r| (r - 1.0) * 1e9).collect();
        let scores = self.fusion.forward_rows(pairs).reshape([rows, n]) + tensor(&deaf, n);
        let weights = softmax(scores, 1).reshape([rows, n, 1]);
        let h = (weights * views.reshape([rows, n, embed])).sum_dim(1).reshape([rows, embed]);
        (e, h)
    }
}
