//! The fused learner's gradients against burn's autodiff of the same minibatches.

use super::*;
use crate::envs::EnvRng;
use crate::nn::{Activation, Init, NetConfig};
use crate::ppo::loss::ValueLoss;
use crate::ppo::{Dims, MiniBatch};
use burn::module::list_param_ids;
use rand::{Rng, SeedableRng};

/// A rollout of random content (with episode starts inside the chunks).
fn rollout(dims: Dims, rng: &mut EnvRng) -> Rollout {
    let mut r = Rollout::new(dims);
    let mut fill = |v: &mut Vec<f32>, s: f32| v.iter_mut().for_each(|x| *x = rng.random_range(-s..s));
    fill(&mut r.actor_in, 1.0);
    fill(&mut r.critic_in, 1.0);
    fill(&mut r.actor_h, 1.0);
    fill(&mut r.critic_h, 1.0);
    fill(&mut r.advantages, 2.0);
    fill(&mut r.log_probs, 0.5);
    r.log_probs.iter_mut().for_each(|x| *x -= 1.1);
    r.weights.iter_mut().enumerate().for_each(|(k, w)| *w = 0.5 + (k % 3) as f32 * 0.5);
    for (k, a) in r.avail.iter_mut().enumerate() {
        *a = k % 4 != 1;
    }
    // Behaviour actions are available ones: the first from `k mod A` on.
    let n_actions = dims.actions;
    for (k, a) in r.actions.iter_mut().enumerate() {
        *a = (0..n_actions).map(|j| (j + k) % n_actions).find(|j| r.avail[k * n_actions + j]).unwrap();
    }
    for (k, s) in r.starts.iter_mut().enumerate() {
        *s = k % 7 == 3;
    }
    r
}

/// The critic of a gradient test.
#[derive(Clone, Copy, PartialEq)]
enum Shape {
    /// One net on the critic input.
    Plain,
    /// Two nets, the first's outputs feeding the second (EVA-Gen's encoder → head).
    Chain,
    /// A value head on the actor's trunk.
    Head,
}

/// The fused learner's gradient (cut into `parts`) equals burn's autodiff of the same
/// minibatch, parameter by parameter and with respect to every actor input, and so do the
/// loss means, for a critic of `shape`.
fn matches_autodiff(c: NetConfig, shape: Shape, parts: usize, rows_per_pass: usize) {
    let hidden = if c.gru { c.hidden } else { 0 };
    let dims = Dims { steps: 8, envs: 3, agents: 2, actor_in: 4, critic_in: 5, actions: 3, hidden };
    let mut rng = EnvRng::seed_from_u64(17);
    let r = rollout(dims, &mut rng);
    let device = burn::tensor::Device::flex().autodiff();
    let mut init = Init::new(&mut rng, &device);
    let groups = |shared: bool| if shared { 1 } else { 2 };
    let actor = Net::new(&mut init, groups(c.shared_actor), 4, 3, 0.01, &c);
    let critic: Vec<Net> = match shape {
        Shape::Chain => {
            let head = NetConfig { input_norm: false, layers: 1, ..c.clone() };
            vec![Net::new(&mut init, 1, 5, 3, 1.0, &c), Net::new(&mut init, 1, 3, 1, 1.0, &head)]
        }
        Shape::Plain => vec![Net::new(&mut init, groups(c.shared_critic), 5, 1, 1.0, &c)],
        Shape::Head => Vec::new(),
    };
    let value_head = (shape == Shape::Head).then(|| actor.second_head(&mut init, 1, 1.0));
    let values: Vec<f32> = (0..dims.samples()).map(|k| (k % 5) as f32 * 0.3 - 0.6).collect();
    let targets: Vec<f32> = (0..dims.samples()).map(|k| (k % 9) as f32 * 2.0 - 8.0).collect();
    let len = if c.gru { 4 } else { 1 };
    let units: Vec<(usize, usize)> = vec![(1, 2), (0, 0), (1, 1), (0, 2), (1, 0)];
    let units = if c.gru { units } else { units.iter().map(|&(t, e)| (t + 3, e)).collect() };
    let coefs = LossCoefs {
        clip: 0.2,
        value_clip: Some(0.2),
        value_loss: ValueLoss::Huber,
        huber_delta: 3.0,
        value_coef: 1.0,
        entropy_coef: 0.05,
    };

    let mut fused = FusedLearner::new(&actor, value_head.as_ref(), &critic.iter().collect::<Vec<_>>(), parts)
        .with_rows_per_pass(rows_per_pass);
    let (sums, samples) = fused.gradients(&r, &units, len, &values, &targets, &coefs, true);
    let mut got = GradientsParams::new();
    fused.clip_and_register(f32::INFINITY, &Device::flex(), &mut got);

    let mut mb = MiniBatch::gather(&r, &units, len, &values, &targets, &device);
    mb.actor_in = mb.actor_in.require_grad();
    let (actor_rec, critic_rec) = match &mb.recurrence {
        Some((a, c)) => (Some(a.clone()), Some(c.clone())),
        None => (None, None),
    };
    let (logits, v) = match &value_head {
        Some(head) => {
            let (logits, v, _) = actor.forward_with(head, mb.actor_in.clone(), actor_rec);
            (logits, v)
        }
        None => {
            let (logits, _) = actor.forward(mb.actor_in.clone(), actor_rec);
            let mut v = critic[0].forward(mb.critic_in.clone(), critic_rec).0;
            if shape == Shape::Chain {
                v = critic[1].forward(v, None).0;
            }
            (logits, v)
        }
    };
    let terms = mb.loss(logits, v, &coefs);
    let total = terms.total.clone().into_scalar::<f32>();
    let mut want = terms.total.backward();
    assert!((sums.means(samples, &coefs)[0] - total).abs() < 1e-5 * (1.0 + total.abs()));
    let inputs = fused.input_gradients();
    let mut rows = inputs.samples.clone();
    rows.sort_unstable();
    let mut expected = mb.samples.clone();
    expected.sort_unstable();
    assert_eq!(rows, expected, "every row's sample, once");
    let d_want: Vec<f32> = mb.actor_in.grad(&want).unwrap().into_data().try_into_vec().unwrap();
    for (r, &k) in inputs.samples.iter().enumerate() {
        let w = mb.samples.iter().position(|&s| s == k).unwrap();
        for f in 0..4 {
            let (a, b) = (inputs.d_input[r * 4 + f], d_want[w * 4 + f]);
            assert!((a - b).abs() < 1e-6 + 2e-4 * b.abs(), "sample {k} input {f}: fused {a} vs autodiff {b}");
        }
    }
    let mut modules: Vec<_> = std::iter::once(&actor)
        .chain(&critic)
        .map(|net| (GradientsParams::from_module(&mut want, net), list_param_ids(net)))
        .collect();
    if let Some(head) = &value_head {
        modules.push((GradientsParams::from_module(&mut want, head), list_param_ids(head)));
    }
    for (want, ids) in modules {
        for id in ids {
            let read = |g: &GradientsParams| -> Vec<f32> {
                g.get::<3>(id).unwrap().into_data().try_into_vec().unwrap()
            };
            for (k, (a, b)) in read(&got).iter().zip(read(&want)).enumerate() {
                assert!((a - b).abs() < 1e-5 + 2e-4 * b.abs(), "param {id} [{k}]: fused {a} vs autodiff {b}");
            }
        }
    }
}

#[test]
fn per_agent_mlp_gradient_equals_autodiff_in_two_parts() {
    matches_autodiff(
        NetConfig { hidden: 8, shared_actor: false, ..NetConfig::default() },
        Shape::Plain,
        2,
        ROWS_PER_PASS,
    );
}

#[test]
fn shared_gru_gradient_equals_autodiff_over_chunks_with_resets() {
    let c = NetConfig { hidden: 8, gru: true, activation: Activation::Tanh, ..NetConfig::default() };
    matches_autodiff(c.clone(), Shape::Plain, 1, RECURRENT_ROWS_PER_PASS);
    // Two sequences of 2 agents × 4 steps per pass: three passes in one piece.
    matches_autodiff(c.clone(), Shape::Plain, 1, 16);
    matches_autodiff(c, Shape::Plain, 3, RECURRENT_ROWS_PER_PASS);
}

#[test]
fn mace_networks_gradient_equals_autodiff() {
    // MACE's: per-agent tanh actor and critic, no MLP or input norms, GRU.
    let c = NetConfig {
        hidden: 8,
        gru: true,
        activation: Activation::Tanh,
        layer_norm: false,
        input_norm: false,
        shared_actor: false,
        shared_critic: false,
        ..NetConfig::default()
    };
    matches_autodiff(c, Shape::Plain, 2, RECURRENT_ROWS_PER_PASS);
}

#[test]
fn critic_chain_gradient_equals_autodiff() {
    matches_autodiff(NetConfig { hidden: 8, ..NetConfig::default() }, Shape::Chain, 2, 4);
}

/// JaxMARL's IPPO-RNN layout: one trunk and GRU, the policy and value heads on its features;
/// both losses' gradients reach the trunk (and per-agent groups, and several passes).
#[test]
fn shared_trunk_gradient_equals_autodiff() {
    let c = NetConfig { hidden: 8, gru: true, layers: 1, shared_trunk: true, ..NetConfig::default() };
    matches_autodiff(c.clone(), Shape::Head, 2, RECURRENT_ROWS_PER_PASS);
    matches_autodiff(NetConfig { shared_actor: false, ..c.clone() }, Shape::Head, 1, 16);
    matches_autodiff(NetConfig { gru: false, ..c.clone() }, Shape::Head, 2, 4);
    // JaxMARL's heads exactly: a hidden layer in the policy head and in the value head.
    matches_autodiff(NetConfig { head_hidden: 6, ..c.clone() }, Shape::Head, 2, 16);
    matches_autodiff(NetConfig { head_hidden: 6, gru: false, shared_actor: false, ..c }, Shape::Head, 1, 4);
}
