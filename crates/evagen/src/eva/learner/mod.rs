//! EVA-Gen's learner beside the PPO core: per-step perception (CIB messages over the channel,
//! then a batched DDIM belief for every agent of every env), and per-rollout learning (value
//! sensitivity g → sampling weights w, rectification ρ, the diffusion replay and the denoiser
//! and messenger updates). The recipe's [`EvaKinds`] switch the three ablations.
//!
//! The diffusion model works in the standardised latent space: targets z = φ̄(s) are divided,
//! per dimension, by their running std after their running mean is taken off ([`Moments`]), so
//! the beliefs reach the actor on the scale of its other inputs, and belief spreads and errors
//! are read in units of the latent's own spread (comparable across runs and ablations whose
//! critics differ). The actor acts on [`BeliefKind`]'s summary of q(ẑ | o, c).

mod perceive;
mod state;
mod stats;
mod updates;

use std::collections::VecDeque;

use burn::optim::{AdamConfig, ModuleOptimizer};
use burn::tensor::{Device, Tensor, TensorData};
use rand::SeedableRng;

use super::channel::Channel;
use super::config::{CibTarget, EvaConfig, PpoSampling};
use super::denoiser::{DdimSampler, Denoiser};
use super::fused_acting::FusedActing;
use super::latent::{Ema, LatentCritic};
use super::moments::Moments;
use super::rectification::{Rectification, effective_sample_share, normalised};
use super::twin::UniformTwin;
use super::vib::Vib;
use super::weighted::sensitivity_weights;
use crate::envs::{EnvRng, EnvSpec, derive_seed};
use crate::error::Error;
use crate::nn::{Init, Net, NetConfig, host};
use crate::ppo::Rollout;
use crate::recipe::{CibKind, EvaKinds, RectifyKind, SamplingKind};

pub use stats::{EvaStats, HeldOutErrors};
use stats::{mean, overall_and_top, rms_distance, share};

/// What the channel did to one rollout's samples: each sample's observation `[S × obs_dim]`
/// (samples are env-major, so sample k's team is rows N·⌊k/N⌋ ..+ N) and its receptions
/// `mix [S × N]`, `noise [S × msg_dim]`, `fraction [S]` (see [`Reception`]). From these the
/// condition of any sample can be rebuilt with the current messenger.
#[derive(Clone, Default)]
struct Heard {
    obs: Vec<f32>,
    mix: Vec<f32>,
    noise: Vec<f32>,
    fraction: Vec<f32>,
}

/// One rollout in the diffusion replay: target latents `[S × d]`, what was heard, and the
/// sampling weights `[S]`.
struct Replayed {
    z: Vec<f32>,
    heard: Heard,
    w: Vec<f32>,
}

/// What perception recorded for each sample of the current rollout: the target latents (raw),
/// what was heard, the belief acted on (standardised) and the team's belief spread.
struct Record {
    z: Vec<f32>,
    heard: Heard,
    belief: Vec<f32>,
    sigma: Vec<f32>,
}

/// Held-out samples per iteration on which [`super::twin`]'s comparison runs.
const HELD_OUT: usize = 2048;

/// Stream of the twin's random draws (derived from the learner's seed).
const TWIN_STREAM: u64 = 1;

/// The denoiser the agents act through: the EMA copy if there is one, else the trained one.
fn acting_denoiser<'a>(ema: &'a Option<Ema<Denoiser>>, trained: &'a Denoiser) -> &'a Denoiser {
    ema.as_ref().map_or(trained, Ema::target)
}

/// EVA-Gen's denoiser, messenger, target encoder, replay and random stream.
pub struct EvaGen {
    c: EvaConfig,
    kinds: EvaKinds,
    n: usize,
    obs_dim: usize,
    actor_dim: usize,
    device: Device,
    train_device: Device,
    denoiser: Denoiser,
    denoiser_optim: ModuleOptimizer,
    /// The uniformly trained twin, with `eva.compare_uniform`.
    twin: Option<UniformTwin>,
    /// The EMA copy of the denoiser the agents act through, with `eva.acting_ema > 0`.
    acting: Option<Ema<Denoiser>>,
    vib: Vib,
    vib_optim: ModuleOptimizer,
    target: Ema<Net>,
    sampler: DdimSampler,
    /// The acting path on fused copies of the networks (the fused CPU path), refreshed when
    /// they have trained.
    fused: Option<FusedActing>,
    channel: Channel,
    /// Bits per message dimension ([`EvaConfig::bits_per_dim`]).
    bits: u32,
    /// Running moments of the target latents z (the diffusion model's standardisation).
    latents: Moments,
    /// Running moments of the CIB target y.
    cib_targets: Moments,
    rectification: Rectification,
    rng: EnvRng,
    replay: VecDeque<Replayed>,
    record: Record,
}

impl EvaGen {
    /// The learner of a run with `samples` per rollout; `encoder` is the critic's online φ
    /// (its EMA copy starts equal to it). Fails on a config over the bit budget.
    #[allow(clippy::too_many_arguments)]
    pub fn new(
        init: &mut Init<'_>,
        spec: &EnvSpec,
        c: &EvaConfig,
        network: &NetConfig,
        kinds: EvaKinds,
        encoder: &Net,
        samples: usize,
        seed: u64,
        device: &Device,
        train_device: &Device,
    ) -> Result<Self, Error> {
        c.validate(network)?;
        c.check_budget(spec.n_agents)?;
        let cond_dim = spec.obs_dim + Channel::context_dim(c.msg_dim);
        let d = c.latent_dim;
        let denoiser = Denoiser::new(init, d, cond_dim, &c.diffusion())?;
        Ok(EvaGen {
            actor_dim: c.actor_dim(spec),
            twin: c.compare_uniform.then(|| UniformTwin::new(&denoiser, derive_seed(seed, TWIN_STREAM))),
            acting: match c.acting_ema {
                0.0 => None,
                tau => Some(Ema::new(&denoiser, tau)?),
            },
            denoiser,
            denoiser_optim: AdamConfig::new().init(),
            vib: Vib::new(init, spec.obs_dim, 1, &c.vib(network, c.beta))?,
            vib_optim: AdamConfig::new().init(),
            target: Ema::new(encoder, c.ema_tau)?,
            sampler: DdimSampler::new(&c.diffusion())?,
            fused: None,
            channel: Channel { drop_prob: c.drop_prob as f32, noise_std: c.noise_std as f32 },
            bits: c.bits_per_dim(spec.n_agents),
            latents: Moments::new(d, c.replay_rollouts * samples),
            cib_targets: Moments::new(1, c.replay_rollouts * samples),
            rectification: Rectification {
                rho_min: c.rho_min as f32,
                rho_max: c.rho_max as f32,
                lambda: c.rho_lambda as f32,
            },
            rng: EnvRng::seed_from_u64(seed),
            replay: VecDeque::new(),
            record: Record {
                z: vec![0.0; samples * d],
                heard: Heard {
                    obs: vec![0.0; samples * spec.obs_dim],
                    mix: vec![0.0; samples * spec.n_agents],
                    noise: vec![0.0; samples * c.msg_dim],
                    fraction: vec![0.0; samples],
                },
                belief: vec![0.0; samples * d],
                sigma: vec![0.0; samples],
            },
            n: spec.n_agents,
            obs_dim: spec.obs_dim,
            device: device.clone(),
            train_device: train_device.clone(),
            kinds,
            c: c.clone(),
        })
    }

    /// Width of one agent's actor input ([`EvaConfig::actor_dim`]).
    pub fn actor_dim(&self) -> usize {
        self.actor_dim
    }

    /// Acts through fused copies of the messenger, denoiser and target encoder
    /// ([`FusedActing`]) from now on.
    pub fn enable_fused_acting(&mut self) {
        let acting = acting_denoiser(&self.acting, &self.denoiser);
        self.fused = Some(FusedActing::new(&self.vib, acting, self.target.target()));
    }

    /// Marks the fused copies out of date, if there are any.
    fn networks_changed(&mut self) {
        if let Some(f) = &mut self.fused {
            f.mark_stale();
        }
    }

    /// The DDIM sampler's matmul FLOPs per decision, one agent's belief sample (C_comp).
    pub fn flops_per_decision(&self) -> u64 {
        self.sampler.flops_per_decision(&self.denoiser)
    }

    fn cond_dim(&self) -> usize {
        self.obs_dim + Channel::context_dim(self.c.msg_dim)
    }

    /// Moves the target encoder towards the critic's online φ (one EMA step).
    pub fn track(&mut self, encoder: &Net) -> Result<(), Error> {
        self.networks_changed();
        self.target.update(encoder)
    }

    /// Learning from a rollout whose advantages are computed and whose critic inputs are the
    /// states: g(z) for z = φ(s) of `critic`, w (≡ 1 for w/o BF), ρ written to
    /// `rollout.weights` (≡ 1 for w/o RSR), the rollout into the replay, then the denoiser's
    /// and messenger's updates. Returns the PPO minibatches' sampling weights (w, or `None`
    /// with `eva.ppo_sampling = "uniform"`) and the stats.
    pub fn learn(
        &mut self,
        critic: &LatentCritic,
        rollout: &mut Rollout,
    ) -> Result<(Option<Vec<f32>>, EvaStats), Error> {
        // The denoiser and the messenger train below.
        self.networks_changed();
        let dims = rollout.dims;
        let s = dims.samples();
        let states = Tensor::<2>::from_data(
            TensorData::new(rollout.critic_in.clone(), [s, dims.critic_in]),
            &self.device,
        );
        let g = critic.sensitivity(critic.encode(states));
        let w = self.sampling_weights(&g);
        let (ppo_w, raw) = self.ppo_weights(&w);
        let rho = normalised(&raw);
        rollout.weights.copy_from_slice(&rho);
        // Errors against z standardised as acting saw it, then the moments take this rollout.
        let (belief_error, belief_error_top) = self.belief_errors(&g);
        self.latents.update(&self.record.z);
        self.replay.push_back(Replayed {
            z: self.record.z.clone(),
            heard: self.record.heard.clone(),
            w: w.clone(),
        });
        if self.replay.len() > self.c.replay_rollouts {
            self.replay.pop_front();
        }
        let held_out = self.held_out_errors(&g)?;
        let diffusion_loss = self.train_denoiser()?;
        if let Some(ema) = &mut self.acting {
            ema.update(&self.denoiser)?;
        }
        self.train_twin()?;
        let kl = match self.kinds.messages {
            CibKind::Bottleneck => {
                let mut y: Vec<f32> = match self.c.cib_target {
                    CibTarget::Value => rollout.values.clone(),
                    CibTarget::Advantage => rollout.advantages.clone(),
                    CibTarget::Critical => {
                        let mean = mean(&g);
                        g.iter().map(|&v| f32::from(u8::from(v >= mean))).collect()
                    }
                };
                self.cib_targets.update(&y);
                self.cib_targets.standardise(&mut y);
                self.train_messenger(&y)?
            }
            CibKind::Deterministic => 0.0,
        };
        let stats = EvaStats {
            g: mean(&g),
            w: mean(&w),
            rho_raw: mean(&raw),
            rho_min: rho.iter().copied().fold(f32::INFINITY, f32::min),
            rho_small: share(&rho, 0.1),
            rho_tiny: share(&rho, 1e-3),
            ess: effective_sample_share(&rho),
            sigma: mean(&self.record.sigma),
            kl,
            diffusion_loss,
            belief_error,
            belief_error_top,
            held_out,
        };
        Ok((ppo_w, stats))
    }

    /// w = clip(g / mean g, w_min, w_max)^α (Eq. 12), or all ones without Backward Flow.
    pub fn sampling_weights(&self, g: &[f32]) -> Vec<f32> {
        match self.kinds.sampling {
            SamplingKind::ValueWeighted => {
                sensitivity_weights(g, self.c.w_min as f32, self.c.w_max as f32, self.c.alpha as f32)
            }
            SamplingKind::Uniform => vec![1.0; g.len()],
        }
    }

    /// The PPO minibatches' sampling weights (`None`: uniform) and ρ before normalisation for
    /// replay weights `w`: ρ's 1/w undoes sampling ∝ w, so with uniform minibatches it keeps only
    /// the uncertainty gate.
    fn ppo_weights(&self, w: &[f32]) -> (Option<Vec<f32>>, Vec<f32>) {
        match self.c.ppo_sampling {
            PpoSampling::Value => (Some(w.to_vec()), self.rectification_weights(w)),
            PpoSampling::Uniform => (None, self.rectification_weights(&vec![1.0; w.len()])),
        }
    }

    /// ρ of Eq. 22 before normalisation from `w` and the recorded belief spreads, or all ones
    /// without RSR.
    pub fn rectification_weights(&self, w: &[f32]) -> Vec<f32> {
        match self.kinds.rectify {
            RectifyKind::RiskSensitive => self.rectification.raw(w, &self.record.sigma),
            RectifyKind::None => vec![1.0; w.len()],
        }
    }

    /// Mean RMS error of the acted-on belief against the standardised target latent, over the
    /// rollout and over its top-10% samples by `g`.
    fn belief_errors(&self, g: &[f32]) -> (f32, f32) {
        let d = self.c.latent_dim;
        let mut z = self.record.z.clone();
        self.latents.standardise(&mut z);
        let errors: Vec<f32> = self
            .record
            .belief
            .chunks_exact(d)
            .zip(z.chunks_exact(d))
            .map(|(b, z)| rms_distance(b, z))
            .collect();
        overall_and_top(&errors, g)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::eva::config::BeliefKind;
    use crate::recipe::Recipe;

    /// The learner of recipe `algo` for 2 agents with 3-wide observations and 4-wide states.
    fn learner(algo: &str) -> EvaGen {
        let spec = EnvSpec {
            name: "t".into(),
            n_agents: 2,
            obs_dim: 3,
            state_dim: 4,
            n_actions: 2,
            episode_limit: 5,
        };
        let device = Device::flex();
        let train = device.clone().autodiff();
        let mut rng = EnvRng::seed_from_u64(1);
        let mut init = Init::new(&mut rng, &train);
        let c = EvaConfig { latent_dim: 4, denoiser_hidden: 8, ..EvaConfig::default() };
        let net = NetConfig { hidden: 8, ..NetConfig::default() };
        let critic = LatentCritic::new(&mut init, 4, &c.latent(&net)).unwrap();
        let kinds = Recipe::by_name(algo).unwrap().eva().unwrap();
        EvaGen::new(&mut init, &spec, &c, &net, kinds, &critic.encoder, 8, 3, &device, &train).unwrap()
    }

    const G: [f32; 8] = [0.1, 2.0, 0.5, 0.0, 3.0, 1.0, 0.2, 0.7];

    #[test]
    fn without_backward_flow_every_sampling_weight_is_one() {
        let full = learner("eva-gen").sampling_weights(&G);
        assert!(full.iter().any(|&w| (w - 1.0).abs() > 1e-3), "{full:?}");
        assert_eq!(learner("eva-gen-wo-bf").sampling_weights(&G), vec![1.0; 8]);
    }

    #[test]
    fn without_rectification_every_rho_is_one() {
        let full = learner("eva-gen");
        let w = full.sampling_weights(&G);
        let rho = full.rectification_weights(&w);
        assert!(rho.iter().any(|&r| (r - 1.0).abs() > 1e-3), "{rho:?}");
        let ablated = learner("eva-gen-wo-rsr");
        assert_eq!(ablated.rectification_weights(&ablated.sampling_weights(&G)), vec![1.0; 8]);
    }

    #[test]
    fn uniform_ppo_sampling_draws_no_weights_and_keeps_only_the_gate() {
        let mut l = learner("eva-gen");
        let w = l.sampling_weights(&G);
        let (sampling, rho) = l.ppo_weights(&w);
        assert_eq!(sampling.as_deref(), Some(&w[..]));
        assert!(rho.iter().any(|&r| (r - 1.0).abs() > 1e-3), "{rho:?}");
        l.c.ppo_sampling = PpoSampling::Uniform;
        // No belief spread recorded yet: the gate is 1 everywhere, and nothing else is left.
        assert_eq!(l.ppo_weights(&w), (None, vec![1.0; 8]));
    }

    /// The messenger's outputs on a fixed observation and a fixed message: (encoder mean,
    /// decoder mean).
    fn messenger_outputs(l: &EvaGen) -> (Vec<f32>, Vec<f32>) {
        let obs = Tensor::<2>::from_data(TensorData::new(vec![0.3f32, -0.2, 0.9], [1, 3]), &l.train_device);
        let u = Tensor::<2>::from_data(
            TensorData::new(vec![0.5f32; l.c.msg_dim], [1, l.c.msg_dim]),
            &l.train_device,
        );
        (host(l.vib.encode(obs).mean), host(l.vib.decode(u)))
    }

    #[test]
    fn only_without_cib_does_the_diffusion_loss_train_the_messenger() {
        for (algo, moves) in [("eva-gen", false), ("eva-gen-wo-cib", true)] {
            let mut l = learner(algo);
            let (s, md) = (8, l.c.msg_dim);
            l.replay.push_back(Replayed {
                z: (0..s * 4).map(|v| (v as f32 * 0.37).sin()).collect(),
                heard: Heard {
                    obs: (0..s * 3).map(|v| (v as f32 * 0.11).cos()).collect(),
                    mix: vec![0.5; s * 2],
                    noise: vec![0.0; s * md],
                    fraction: vec![1.0; s],
                },
                w: vec![1.0; s],
            });
            let (enc, dec) = messenger_outputs(&l);
            l.train_denoiser().unwrap();
            let (enc2, dec2) = messenger_outputs(&l);
            assert_eq!(enc != enc2, moves, "{algo}: encoder moved = {}", enc != enc2);
            assert_eq!(dec, dec2, "{algo}: the decoder has no part in the diffusion loss");
        }
    }

    /// The actor inputs of one evaluation step (no record) on fixed observations, with the
    /// channel's and the DDIM start's randomness drawn from stream `seed`.
    fn acting_inputs(l: &mut EvaGen, seed: u64) -> Vec<f32> {
        let obs: Vec<f32> = (0..2 * 2 * 3).map(|v| (v as f32 * 0.3).sin()).collect();
        let mut out = vec![0.0; 2 * 2 * (4 + 3 + 2)];
        l.perceive(&obs, &[0.5; 2 * 4], &mut out, None, &mut EnvRng::seed_from_u64(seed));
        out
    }

    #[test]
    fn the_flow_belief_is_a_function_of_observation_and_context() {
        let mut l = learner("eva-gen");
        assert_eq!(l.c.belief, BeliefKind::Flow);
        assert_eq!(acting_inputs(&mut l, 1), acting_inputs(&mut l, 2));
        for kind in [BeliefKind::Sample, BeliefKind::Mean] {
            l.c.belief = kind;
            assert_ne!(acting_inputs(&mut l, 1), acting_inputs(&mut l, 2), "{kind:?}");
        }
    }

    #[test]
    fn perception_writes_belief_obs_and_id_and_records_every_sample() {
        let mut l = learner("eva-gen");
        let obs: Vec<f32> = (0..2 * 2 * 3).map(|v| v as f32 * 0.1).collect();
        let state = vec![0.5; 2 * 4];
        let mut out = vec![0.0; 2 * 2 * (4 + 3 + 2)];
        let mut rng = EnvRng::seed_from_u64(9);
        l.perceive(&obs, &state, &mut out, Some(4), &mut rng);
        for (r, row) in out.chunks_exact(9).enumerate() {
            assert_eq!(&row[4..7], &obs[r * 3..r * 3 + 3]);
            assert_eq!(row[7 + r % 2], 1.0);
            // The belief is the recorded one of this sample (records start at row 4), and a
            // sampled one: not the zero start.
            assert_eq!(&row[..4], &l.record.belief[(4 + r) * 4..(5 + r) * 4]);
            assert!(row[..4].iter().any(|&v| v != 0.0), "{row:?}");
        }
        assert!(l.record.sigma[4..].iter().all(|&s| s > 0.0), "{:?}", l.record.sigma);
        assert_eq!(l.record.sigma[..4], [0.0; 4]);
    }
}
