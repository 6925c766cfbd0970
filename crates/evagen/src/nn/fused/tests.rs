//! The fused passes against burn's autodiff and finite differences.

use burn::optim::GradientsParams;
use burn::tensor::{Device, Tensor, TensorData};

use super::{FusedNet, Sequence, Tape};
use crate::envs::EnvRng;
use crate::nn::{Activation, Init, Net, NetConfig, Recurrence};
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
        let want: Vec<f32> = grads.get::<3>(s.id).expect("a gradient").into_data().try_into_vec().unwrap();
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
    let c =
        NetConfig { activation: Activation::Tanh, layer_norm: false, input_norm: false, layers: 1, ..mlp() };
    matches_burn(c, 3, 3, 1);
}

#[test]
fn gru_across_chunk_steps_and_resets_matches_burn() {
    matches_burn(NetConfig { gru: true, activation: Activation::Tanh, ..mlp() }, 1, 2, 5);
    matches_burn(NetConfig { gru: true, layer_norm: false, ..mlp() }, 2, 2, 3);
}

#[test]
fn heads_with_a_hidden_layer_match_burn() {
    matches_burn(NetConfig { head_hidden: 6, ..mlp() }, 1, 2, 1);
    matches_burn(NetConfig { head_hidden: 4, activation: Activation::Tanh, layers: 0, ..mlp() }, 2, 2, 1);
    matches_burn(NetConfig { head_hidden: 5, gru: true, layer_norm: false, ..mlp() }, 1, 2, 3);
}

#[test]
fn gradients_match_finite_differences() {
    let c = NetConfig { gru: true, activation: Activation::Tanh, head_hidden: 4, ..mlp() };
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
            assert!((fd - g[k]).abs() < 2e-3 + 2e-2 * fd.abs(), "param {k}: analytic {} vs fd {fd}", g[k]);
        }
    }
}
