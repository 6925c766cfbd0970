//! The CMiMC and ExplabOff baselines: their MI estimators on correlated Gaussians of known
//! mutual information, CMiMC's messages over the shared channel, ExplabOff's bonus.

mod common;

use burn::optim::{AdamConfig, GradientsParams};
use burn::tensor::{Device, Tensor, TensorData};
use evagen::cmimc::{Cmimc, CmimcConfig};
use evagen::envs::{EnvRng, MultiAgentEnv};
use evagen::eva::channel::Channel;
use evagen::extension::Extension;
use evagen::mi::{Club, PairCritic, dv_bound, jsd_loss};
use evagen::nn::{Init, NetConfig};
use evagen::{Error, Trainer};
use rand::SeedableRng;
use rand_distr::{Distribution, StandardNormal};

/// Dimensions of x and y.
const DIM: usize = 2;

/// `rows` pairs of DIM-dimensional standard normals with corr(x_d, y_d) = ρ per dimension:
/// I(X; Y) = −(DIM/2)·ln(1 − ρ²).
fn correlated(rows: usize, rho: f32, rng: &mut EnvRng) -> (Vec<f32>, Vec<f32>) {
    let (mut x, mut y) = (Vec::new(), Vec::new());
    for _ in 0..rows * DIM {
        let (a, b): (f32, f32) = (StandardNormal.sample(rng), StandardNormal.sample(rng));
        x.push(a);
        y.push(rho * a + (1.0 - rho * rho).sqrt() * b);
    }
    (x, y)
}

fn true_mi(rho: f32) -> f32 {
    -(DIM as f32) / 2.0 * (1.0 - rho * rho).ln()
}

fn tensor(v: Vec<f32>, device: &Device) -> Tensor<2> {
    let rows = v.len() / DIM;
    Tensor::from_data(TensorData::new(v, [rows, DIM]), device)
}

fn host(t: Tensor<1>) -> Vec<f32> {
    t.into_data().convert::<f32>().try_into_vec().unwrap()
}

fn estimator_net() -> NetConfig {
    NetConfig { hidden: 64, layers: 2, layer_norm: false, input_norm: false, ..NetConfig::default() }
}

/// The DV lower bound of a JSD-trained critic and the CLUB upper bound, each trained for 600
/// Adam steps on fresh batches of 256 and read on 4096 held-out pairs.
fn estimates(rho: f32, seed: u64) -> (f32, f32) {
    let device = Device::flex().autodiff();
    let mut rng = EnvRng::seed_from_u64(seed);
    let mut init_rng = EnvRng::seed_from_u64(seed + 100);
    let mut init = Init::new(&mut init_rng, &device);
    let mut critic = PairCritic::new(&mut init, DIM, DIM, &estimator_net());
    let mut club = Club::new(&mut init, DIM, DIM, &estimator_net());
    let (mut critic_optim, mut club_optim) = (AdamConfig::new().init(), AdamConfig::new().init());
    for _ in 0..600 {
        let (x, y) = correlated(256, rho, &mut rng);
        let (x, y) = (tensor(x, &device), tensor(y, &device));
        let (pos, neg) = critic.scores(x.clone(), y.clone());
        let grads = GradientsParams::from_grads(jsd_loss(pos, neg).backward(), &critic);
        critic = critic_optim.step(1e-3, critic, grads);
        let grads = GradientsParams::from_grads(club.nll(x, y).backward(), &club);
        club = club_optim.step(1e-3, club, grads);
    }
    let (x, y) = correlated(4096, rho, &mut rng);
    let (x, y) = (tensor(x, &device), tensor(y, &device));
    let (pos, neg) = critic.scores(x.clone(), y.clone());
    let lower = dv_bound(&host(pos), &host(neg));
    let terms = host(club.terms(x, y));
    (lower, terms.iter().sum::<f32>() / terms.len() as f32)
}

/// ρ = 0.8: I = 1.02 nats. The DV bound of the JSD critic is a lower bound close to it; CLUB
/// with a well-specified Gaussian q(y|x) = N(ρx, 1 − ρ²) is an upper bound whose population
/// value is DIM·ρ²/(1 − ρ²) = 3.56 nats (E over independent y of (y − ρx)² is 1 + ρ²).
/// Measured (seeds 0, 1, 2): lower 0.963, 0.977, 0.979; CLUB 3.466, 3.529, 3.495.
#[test]
fn mi_bounds_bracket_the_true_value_of_correlated_gaussians() {
    let rho = 0.8;
    let (truth, club_value) = (true_mi(rho), DIM as f32 * rho * rho / (1.0 - rho * rho));
    for seed in 0..3 {
        let (lower, upper) = estimates(rho, seed);
        eprintln!(
            "seed {seed}: lower {lower:.3} ≤ true {truth:.3} ≤ upper {upper:.3} (CLUB's value {club_value:.3})"
        );
        assert!(lower <= truth + 0.05 && lower > 0.85 * truth, "lower bound {lower} vs {truth}");
        assert!(
            upper >= truth && (upper - club_value).abs() < 0.05 * club_value,
            "CLUB {upper} vs {club_value}"
        );
    }
}

/// Independent variables: both bounds ≈ 0 (measured −0.0003 and 0.0003).
#[test]
fn mi_bounds_of_independent_variables_are_near_zero() {
    let (lower, upper) = estimates(0.0, 7);
    eprintln!("independent: lower {lower:.4}, upper {upper:.4}");
    assert!(lower.abs() < 0.05 && upper.abs() < 0.05, "lower {lower}, upper {upper}");
}

/// A CMiMC messenger for the corridor's 2 agents over `channel`.
fn cmimc(channel: Channel) -> (Cmimc, Box<dyn MultiAgentEnv>) {
    let env = (common::corridor(false))().unwrap();
    let spec = env.spec().clone();
    let device = Device::flex();
    let train = device.clone().autodiff();
    let mut init_rng = EnvRng::seed_from_u64(3);
    let mut init = Init::new(&mut init_rng, &train);
    let c = CmimcConfig::default();
    let ext =
        Cmimc::new(&mut init, &spec, &c, &NetConfig::default(), channel, 8, 4, 1e-3, 64, 9, &device, &train)
            .unwrap();
    (ext, env)
}

/// Agent 0's collaborative view h_0 for two teams that differ only in agent 1's observation.
fn views_of_agent_0(channel: Channel) -> (Vec<f32>, Vec<f32>) {
    let (mut ext, env) = cmimc(channel);
    let od = env.spec().obs_dim;
    let obs: Vec<f32> = (0..2 * od).map(|k| (k % 3) as f32).collect();
    let mut other = obs.clone();
    other[od..].iter_mut().for_each(|v| *v = 1.0 - *v);
    let width = ext.actor_dim();
    let mut view = |o: &[f32]| {
        let mut out = vec![0.0; 2 * width];
        ext.perceive(o, &[], &mut out, None, &mut EnvRng::seed_from_u64(1));
        out[..32].to_vec()
    };
    (view(&obs), view(&other))
}

/// CMiMC's messages go through EVA-Gen's channel: when every message is lost, agent 0's
/// collaborative view cannot depend on agent 1's observation; when none is, it does.
#[test]
fn cmimc_views_hear_only_what_the_channel_delivers() {
    let (a, b) = views_of_agent_0(Channel { drop_prob: 1.0, noise_std: 0.0 });
    assert_eq!(a, b, "a dead channel leaves h_0 a function of o_0");
    let (a, b) = views_of_agent_0(Channel { drop_prob: 0.0, noise_std: 0.0 });
    assert!(a.iter().zip(&b).any(|(x, y)| (x - y).abs() > 1e-4), "a perfect channel carries o_1 into h_0");
}

/// CMiMC's messages obey the same bandwidth budget as EVA-Gen's: too many bits is a config
/// error on `eva.bandwidth_bits`.
#[test]
fn cmimc_messages_respect_the_bit_budget() {
    let config = common::small_config("cmimc", 0, 1000, &["eva.msg_bits=8", "eva.bandwidth_bits=64"]);
    let err = Trainer::new(config, common::corridor(false)).err().expect("2 × 8 × 8 bits exceed 64");
    let msg = err.to_string();
    assert!(matches!(err, Error::InvalidValue { ref key, .. } if key == "eva.bandwidth_bits"), "{msg}");
    assert!(msg.contains("128 bits"), "{msg}");
}

/// ExplabOff's bonus is α·I_lower − β·I_upper of every sample: once the good buffer holds
/// `start` samples, every iteration's mean bonus is α·mean lower − β·mean upper (α = 3.5, β = 1).
#[test]
fn explaboff_bonus_is_the_weighted_difference_of_the_bounds() {
    let config = common::small_config("explaboff", 0, 4000, &["explaboff.start=16"]);
    let mut trainer = Trainer::new(config, common::corridor(false)).unwrap();
    let mut active = 0;
    while trainer.env_steps() < 4000 {
        let s = trainer.iterate().unwrap();
        if let [Some(lower), Some(upper), Some(bonus), Some(good)] = s.extension[..] {
            assert!(good >= 16.0);
            let want = 3.5 * lower - upper;
            assert!((bonus - want).abs() < 1e-4 * (1.0 + want.abs()), "bonus {bonus} vs {want}");
            active += 1;
        }
    }
    assert!(active >= 5, "the bonus ran in {active} iterations");
}
