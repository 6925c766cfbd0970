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

use std::ops::Range;

use burn::module::{Param, ParamId};
use burn::optim::GradientsParams;
use burn::tensor::{Device, Tensor, TensorData};

mod gru;

use gru::{GruAt, GruScratch, GruTape};

use super::kernels::{NormTape, dense_backward, dense_forward, layer_norm_backward, layer_norm_forward};
use super::{Activation, Dense, LayerNorm, Net};

/// Where a dense layer's weight `[G × in × out]` and bias `[G × out]` start in the flat vector.
#[derive(Debug, Clone, Copy)]
struct DenseAt {
    w: usize,
    b: usize,
    input: usize,
    output: usize,
}

impl DenseAt {
    fn w(&self, g: usize) -> Range<usize> {
        let s = self.w + g * self.input * self.output;
        s..s + self.input * self.output
    }
    fn b(&self, g: usize) -> Range<usize> {
        let s = self.b + g * self.output;
        s..s + self.output
    }
}

/// Where a LayerNorm's γ and β `[G × F]` start.
#[derive(Debug, Clone, Copy)]
struct NormAt {
    gamma: usize,
    beta: usize,
    features: usize,
}

impl NormAt {
    fn gamma(&self, g: usize) -> Range<usize> {
        self.gamma + g * self.features..self.gamma + (g + 1) * self.features
    }
    fn beta(&self, g: usize) -> Range<usize> {
        self.beta + g * self.features..self.beta + (g + 1) * self.features
    }
}

/// One parameter tensor of the burn module: its id and its place in the flat vector.
#[derive(Debug, Clone, Copy)]
struct Slot {
    id: ParamId,
    offset: usize,
    dims: [usize; 3],
}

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
    head: DenseAt,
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
    fn norm(&mut self, n: &LayerNorm) -> NormAt {
        let features = n.gamma.val().dims()[2];
        NormAt { gamma: self.push(&n.gamma), beta: self.push(&n.beta), features }
    }
}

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
struct LayerTape {
    act: Vec<f32>,
    norm: Option<NormTape>,
}

impl LayerTape {
    fn out(&self) -> &[f32] {
        self.norm.as_ref().map_or(&self.act, |n| &n.out)
    }
}

/// Every intermediate value of one forward pass, kept for the backward pass; reused across
/// calls so that a pass allocates nothing once the sizes have been seen.
#[derive(Debug, Default)]
pub struct Tape {
    agents: usize,
    len: usize,
    input: Vec<f32>,
    input_norm: NormTape,
    layers: Vec<LayerTape>,
    gru: GruTape,
    out: Vec<f32>,
    grad_a: Vec<f32>,
    grad_b: Vec<f32>,
    gru_scratch: GruScratch,
}

impl Tape {
    /// The network's outputs of the last forward pass, `[rows × out]`.
    pub fn output(&self) -> &[f32] {
        &self.out
    }
}

fn sized(v: &mut Vec<f32>, len: usize) -> &mut [f32] {
    v.resize(len, 0.0);
    &mut v[..len]
}

/// `v[..len]`, growing `v` if it is shorter (scratch whose every element is written before it
/// is read, so a shorter use keeps the longer buffer).
fn scratch(v: &mut Vec<f32>, len: usize) -> &mut [f32] {
    if v.len() < len {
        v.resize(len, 0.0);
    }
    &mut v[..len]
}

fn sized_norm(t: &mut NormTape, rows: usize, features: usize) {
    t.xhat.resize(rows * features, 0.0);
    t.out.resize(rows * features, 0.0);
    t.rstd.resize(rows, 0.0);
}

/// Two disjoint mutable ranges of `v`, the first before the second.
fn pair_mut(v: &mut [f32], first: Range<usize>, second: Range<usize>) -> (&mut [f32], &mut [f32]) {
    assert!(first.end <= second.start);
    let (a, b) = v.split_at_mut(second.start);
    (&mut a[first], &mut b[..second.end - second.start])
}

impl FusedNet {
    /// The parameters of `net`, copied.
    pub fn of(net: &Net) -> FusedNet {
        let mut b = Builder::default();
        let input_norm = net.trunk.input_norm.as_ref().map(|n| b.norm(n));
        let layers = net.trunk.layers.iter().map(|d| b.dense(d)).collect();
        let norms = net.trunk.norms.iter().map(|n| b.norm(n)).collect();
        let gru = net.gru.as_ref().map(|g| GruAt {
            input: b.dense(&g.input),
            hidden: b.dense(&g.hidden),
            norm: b.norm(&g.norm),
        });
        let head = b.dense(&net.head);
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
        }
    }

    /// Copies `net`'s current parameter values in (after an optimizer step).
    pub fn refresh(&mut self, net: &Net) {
        self.params = FusedNet::of(net).params;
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

    fn input_width(&self) -> usize {
        self.input_norm.map_or_else(
            || {
                self.layers
                    .first()
                    .map_or_else(|| self.gru.map_or(self.head.input, |g| g.input.input), |d| d.input)
            },
            |n| n.features,
        )
    }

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
        let mut out = std::mem::take(&mut tape.out);
        if let Some(gru) = &self.gru {
            let seq = seq.expect("a recurrent network needs its hidden state");
            tape.len = seq.len;
            let mut g = std::mem::take(&mut tape.gru);
            self.gru_forward(gru, self.trunk_out(tape), agents, seq, &mut g);
            tape.gru = g;
            self.dense(&self.head, &tape.gru.norm.out, sized(&mut out, rows * self.head.output));
        } else {
            tape.len = 1;
            self.dense(&self.head, self.trunk_out(tape), sized(&mut out, rows * self.head.output));
        }
        tape.out = out;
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
        assert_eq!(grads.len(), self.params.len(), "gradient layout");
        let rows = d_out.len() / self.head.output;
        let mut da = std::mem::take(&mut tape.grad_a);
        let mut db = std::mem::take(&mut tape.grad_b);
        let head_in = if self.gru.is_some() { &tape.gru.norm.out } else { self.trunk_out(tape) };
        self.dense_back(&self.head, head_in, d_out, grads, Some(scratch(&mut da, rows * self.head.input)));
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
mod tests {
    use super::*;
    use crate::envs::EnvRng;
    use crate::nn::{Init, NetConfig, Recurrence};
    use rand::{Rng, SeedableRng};

    /// A random network with inputs, output weights, initial state and reset mask.
    struct Case {
        net: Net,
        agents: usize,
        len: usize,
        batch: usize,
        x: Vec<f32>,
        coef: Vec<f32>,
        h0: Vec<f32>,
        keep: Vec<f32>,
    }

    const INPUT: usize = 5;
    const OUTPUT: usize = 3;

    fn case(c: &NetConfig, groups: usize, agents: usize, len: usize, batch: usize, seed: u64) -> Case {
        let device = Device::flex().autodiff();
        let mut rng = EnvRng::seed_from_u64(seed);
        let net = Net::new(&mut Init::new(&mut rng, &device), groups, INPUT, OUTPUT, 1.0, c);
        let mut draw =
            |n: usize, scale: f32| -> Vec<f32> { (0..n).map(|_| rng.random_range(-scale..scale)).collect() };
        let rows = agents * len * batch;
        Case {
            x: draw(rows * INPUT, 2.0),
            coef: draw(rows * OUTPUT, 1.0),
            h0: draw(agents * batch * c.hidden, 1.0),
            // Resets at the first step of some sequences and in the middle of others.
            keep: (0..rows).map(|k| if k % 5 == 2 { 0.0 } else { 1.0 }).collect(),
            net,
            agents,
            len,
            batch,
        }
    }

    fn run_fused(f: &FusedNet, c: &Case, tape: &mut Tape) -> f32 {
        let seq = f.gru.map(|_| Sequence { h0: &c.h0, keep: Some(&c.keep), len: c.len });
        f.forward(&c.x, c.agents, seq, tape);
        tape.output().iter().zip(&c.coef).map(|(o, k)| o * k).sum()
    }

    fn assert_close(what: &str, got: &[f32], want: &[f32], tol: f32) {
        assert_eq!(got.len(), want.len(), "{what}: lengths");
        for (k, (g, w)) in got.iter().zip(want).enumerate() {
            assert!((g - w).abs() <= tol * (1.0 + w.abs()), "{what}[{k}]: fused {g} vs burn {w}");
        }
    }

    /// Outputs, final state and every parameter's gradient of Σ coef·output equal burn's.
    fn matches_burn(c: NetConfig, groups: usize, agents: usize, len: usize) {
        let case = case(&c, groups, agents, len, 4, 3);
        let device = case.net.head.weight.val().device();
        let rows = len * case.batch;
        let t3 = |v: &[f32], d: [usize; 3]| Tensor::<3>::from_data(TensorData::new(v.to_vec(), d), &device);
        let rec = c.gru.then(|| Recurrence {
            h0: t3(&case.h0, [agents, case.batch, c.hidden]),
            keep: t3(&case.keep, [agents, rows, 1]),
            len,
        });
        let x = t3(&case.x, [agents, rows, INPUT]).require_grad();
        let (out, h_last) = case.net.forward(x.clone(), rec);
        let want_out: Vec<f32> = out.clone().into_data().try_into_vec().unwrap();
        let loss = (out * t3(&case.coef, [agents, rows, OUTPUT])).sum();
        let grads = loss.backward();
        let want_dx: Vec<f32> = x.grad(&grads).expect("input gradient").into_data().try_into_vec().unwrap();
        let grads = GradientsParams::from_grads(grads, &case.net);

        let fused = FusedNet::of(&case.net);
        let mut tape = Tape::default();
        // Twice through one tape: a reused tape gives the same result.
        for _ in 0..2 {
            run_fused(&fused, &case, &mut tape);
            assert_close("output", tape.output(), &want_out, 1e-5);
        }
        if let Some(h) = h_last {
            let mut got = Vec::new();
            fused.final_hidden(&tape, &mut got);
            assert_close("final state", &got, &h.into_data().try_into_vec::<f32>().unwrap(), 1e-5);
        }
        let (mut g, mut dx) = (vec![0.0; fused.len()], Vec::new());
        fused.backward(&mut tape, &case.coef, &mut g, Some(&mut dx));
        assert_close("input gradient", &dx, &want_dx, 2e-4);
        for s in &fused.slots {
            let want: Vec<f32> =
                grads.get::<3>(s.id).expect("a gradient").into_data().try_into_vec().unwrap();
            let len: usize = s.dims.iter().product();
            assert_close(&format!("gradient of {:?}", s.dims), &g[s.offset..s.offset + len], &want, 2e-4);
        }
    }

    fn mlp() -> NetConfig {
        NetConfig { hidden: 8, ..NetConfig::default() }
    }

    #[test]
    fn shared_relu_mlp_with_layer_norms_matches_burn() {
        matches_burn(mlp(), 1, 2, 1);
    }

    #[test]
    fn per_agent_tanh_mlp_without_norms_matches_burn() {
        let c = NetConfig {
            activation: Activation::Tanh,
            layer_norm: false,
            input_norm: false,
            layers: 1,
            ..mlp()
        };
        matches_burn(c, 3, 3, 1);
    }

    #[test]
    fn gru_across_chunk_steps_and_resets_matches_burn() {
        matches_burn(NetConfig { gru: true, activation: Activation::Tanh, ..mlp() }, 1, 2, 5);
        matches_burn(NetConfig { gru: true, layer_norm: false, ..mlp() }, 2, 2, 3);
    }

    #[test]
    fn gradients_match_finite_differences() {
        let c = NetConfig { gru: true, activation: Activation::Tanh, ..mlp() };
        let case = case(&c, 2, 2, 3, 2, 9);
        let fused = FusedNet::of(&case.net);
        let mut tape = Tape::default();
        run_fused(&fused, &case, &mut tape);
        let mut g = vec![0.0; fused.len()];
        fused.backward(&mut tape, &case.coef, &mut g, None);
        let h = 1e-2;
        for s in &fused.slots {
            let len: usize = s.dims.iter().product();
            for k in [s.offset, s.offset + len / 2, s.offset + len - 1] {
                let at = |delta: f32| {
                    let mut f = fused.clone();
                    f.params[k] += delta;
                    run_fused(&f, &case, &mut Tape::default())
                };
                let fd = (at(h) - at(-h)) / (2.0 * h);
                assert!(
                    (fd - g[k]).abs() < 2e-3 + 2e-2 * fd.abs(),
                    "param {k}: analytic {} vs fd {fd}",
                    g[k]
                );
            }
        }
    }
}
