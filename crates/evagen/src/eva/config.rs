//! The `[eva]` table of a config: every EVA-Gen hyperparameter, with docs/method.md's defaults.

use serde::{Deserialize, Serialize};

use super::check;
use super::denoiser::DiffusionConfig;
use super::latent::LatentConfig;
use super::vib::VibConfig;
use crate::envs::EnvSpec;
use crate::error::Error;
use crate::nn::{Activation, NetConfig};

/// The value-relevant signal y the CIB messages are trained to predict (Eq. 18).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum CibTarget {
    /// y = V_ω(z_t).
    Value,
    /// y = the GAE advantage Â_t.
    Advantage,
    /// y = 1{g(z_t) ≥ mean g}, the criticality label.
    Critical,
}

/// What the actor sees besides its one-hot id.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum ActorInput {
    /// [ẑ_i, o_i, id] (docs/method.md's default).
    #[serde(rename = "belief+obs")]
    BeliefObs,
    /// [ẑ_i, id]: the paper's literal π(a|ẑ_i).
    #[serde(rename = "belief")]
    Belief,
}

/// Which summary of the belief distribution q(ẑ | o, c) the actor acts on, in training and in
/// evaluation alike.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum BeliefKind {
    /// DDIM from the fixed start z_K = 0: the probability-flow ODE's deterministic map from
    /// (o, c) to ẑ, so the same observation and context give the same belief. Training also
    /// draws the M random samples, for σ̄ only.
    Flow,
    /// The mean of the M belief samples.
    Mean,
    /// The first of the M samples: a fresh random belief at every decision.
    Sample,
}

/// How EVA-Gen draws the PPO minibatches from a rollout.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum PpoSampling {
    /// ∝ w(z), the value-biased D_val of Eq. 23, with ρ's 1/w undoing the bias.
    Value,
    /// Every sample once, as PPO shuffles; w then weights the diffusion replay only and ρ
    /// keeps only the uncertainty gate.
    Uniform,
}

/// EVA-Gen hyperparameters (docs/method.md §4.1–4.3 and their decisions).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct EvaConfig {
    /// Latent width d of z = φ(s).
    pub latent_dim: usize,
    /// EMA rate τ of the target encoder (one update per PPO minibatch step).
    pub ema_tau: f64,
    /// Hidden layers of the critic head V_ω(z) (φ has the run's `network.layers`).
    pub head_layers: usize,
    /// Diffusion training steps K.
    pub diffusion_steps: usize,
    /// DDIM steps K' per decision.
    pub ddim_steps: usize,
    /// Width of the sinusoidal step embedding.
    pub step_embed: usize,
    /// Hidden width of the denoiser (two ReLU layers).
    pub denoiser_hidden: usize,
    /// Rollouts R kept in the diffusion replay.
    pub replay_rollouts: usize,
    /// Gradient steps of the denoiser and of the messenger per iteration.
    pub aux_updates: usize,
    /// Rows per denoiser / messenger gradient step.
    pub aux_batch: usize,
    /// Adam learning rate of the denoiser and the messenger.
    pub aux_lr: f64,
    /// How the PPO minibatches are drawn.
    pub ppo_sampling: PpoSampling,
    /// Rate, per iteration, of an EMA copy of the denoiser that the agents act through (the
    /// Polyak-averaged weights diffusion models are commonly sampled with), so the belief map
    /// moves smoothly as the denoiser trains; 0: act through the trained weights.
    pub acting_ema: f64,
    /// Lower clip of g / mean g (Eq. 12); 1/ρ_max by default, so that ρ's clip of 1/w never
    /// cuts (the rectification exactly undoes the value-weighted sampling, up to the gate).
    pub w_min: f64,
    /// Upper clip of g / mean g (Eq. 12).
    pub w_max: f64,
    /// Exponent α of the sampling weight (Eq. 12).
    pub alpha: f64,
    /// Message width.
    pub msg_dim: usize,
    /// Bits per message dimension; 0: the most the budget allows, ⌊B / (N · msg_dim)⌋ (at most
    /// 16), so that the messages use the bandwidth and a B sweep is one key.
    pub msg_bits: u32,
    /// Bandwidth budget B: bits all agents may send per step (Eq. 16).
    pub bandwidth_bits: usize,
    /// Probability that a message fails to reach another agent.
    pub drop_prob: f64,
    /// Std of the Gaussian corruption of received messages.
    pub noise_std: f64,
    /// KL weight β of the CIB loss (Eq. 19). The target y is standardised (running mean and
    /// std), so with s = 1 a message that carries nothing about y costs 0.5 nats of likelihood
    /// over one that predicts it exactly: β = 1e-3 prices one nat of KL at 1/500 of that.
    pub beta: f64,
    /// Fixed std s of the CIB decoder's likelihood, in units of y's running std.
    pub decoder_std: f64,
    /// The CIB target y.
    pub cib_target: CibTarget,
    /// The actor's input.
    pub actor_input: ActorInput,
    /// The belief the actor acts on.
    pub belief: BeliefKind,
    /// Belief samples M per agent for the epistemic spread (Eq. 21).
    pub belief_samples: usize,
    /// Lower clip ρ_min of 1/w (Eq. 22).
    pub rho_min: f64,
    /// Upper clip ρ_max of 1/w (Eq. 22).
    pub rho_max: f64,
    /// Trains a uniformly sampled twin of the denoiser beside it and logs both denoisers'
    /// belief errors on the same held-out states (a measurement, see [`super::twin`]; it changes
    /// nothing else in the run).
    pub compare_uniform: bool,
    /// Gain λ of the uncertainty gate (Eq. 22), on the scale-free spread σ̄ (≈ 1 for a belief
    /// that knows nothing beyond the latent's marginal, see [`super::rectification`]).
    pub rho_lambda: f64,
}

impl Default for EvaConfig {
    fn default() -> Self {
        EvaConfig {
            latent_dim: 32,
            ema_tau: 0.005,
            head_layers: 1,
            diffusion_steps: 100,
            ddim_steps: 5,
            step_embed: 32,
            denoiser_hidden: 128,
            replay_rollouts: 4,
            aux_updates: 8,
            aux_batch: 256,
            aux_lr: 3e-4,
            ppo_sampling: PpoSampling::Value,
            acting_ema: 0.0,
            w_min: 0.1,
            w_max: 10.0,
            alpha: 1.0,
            msg_dim: 8,
            msg_bits: 0,
            bandwidth_bits: 64,
            drop_prob: 0.0,
            noise_std: 0.0,
            beta: 1e-3,
            decoder_std: 1.0,
            cib_target: CibTarget::Value,
            actor_input: ActorInput::BeliefObs,
            belief: BeliefKind::Flow,
            belief_samples: 2,
            rho_min: 0.1,
            rho_max: 10.0,
            compare_uniform: false,
            rho_lambda: 1.0,
        }
    }
}

impl EvaConfig {
    /// Checks every range that does not depend on the environment (the bit budget does:
    /// [`EvaConfig::check_budget`]).
    pub fn validate(&self, network: &NetConfig) -> Result<(), Error> {
        check(!network.gru, "network.gru", network.gru, "EVA-Gen recipes are feed-forward")?;
        self.latent(network).validate()?;
        self.diffusion().validate()?;
        self.vib(network, self.beta).validate()?;
        let counts = [
            ("eva.replay_rollouts", self.replay_rollouts),
            ("eva.aux_updates", self.aux_updates),
            ("eva.aux_batch", self.aux_batch),
        ];
        for (key, v) in counts {
            check(v >= 1, key, v, "must be at least 1")?;
        }
        check(self.belief_samples >= 2, "eva.belief_samples", self.belief_samples, "must be at least 2")?;
        check(self.aux_lr > 0.0 && self.aux_lr.is_finite(), "eva.aux_lr", self.aux_lr, "must be > 0")?;
        check(
            self.w_min > 0.0 && self.w_min <= self.w_max && self.w_max.is_finite(),
            "eva.w_min",
            self.w_min,
            "must satisfy 0 < w_min <= w_max < inf",
        )?;
        check(self.alpha >= 0.0 && self.alpha.is_finite(), "eva.alpha", self.alpha, "must be >= 0")?;
        check(
            (0.0..=1.0).contains(&self.acting_ema),
            "eva.acting_ema",
            self.acting_ema,
            "must be in [0, 1]",
        )?;
        check(
            self.rho_min > 0.0 && self.rho_min <= self.rho_max && self.rho_max.is_finite(),
            "eva.rho_min",
            self.rho_min,
            "must satisfy 0 < rho_min <= rho_max < inf",
        )?;
        check(self.rho_lambda > 0.0, "eva.rho_lambda", self.rho_lambda, "must be > 0")?;
        self.validate_channel()
    }

    /// Checks the channel's keys (shared by every messenger: EVA-Gen's CIB and CMiMC's views).
    pub fn validate_channel(&self) -> Result<(), Error> {
        check(self.msg_dim >= 1, "eva.msg_dim", self.msg_dim, "must be at least 1")?;
        check((0.0..=1.0).contains(&self.drop_prob), "eva.drop_prob", self.drop_prob, "must be in [0, 1]")?;
        check(self.noise_std >= 0.0, "eva.noise_std", self.noise_std, "must be >= 0")?;
        check(
            self.msg_bits <= 16,
            "eva.msg_bits",
            self.msg_bits,
            "must lie in 0..=16 (0: as many as B allows)",
        )
    }

    /// This config on an env whose own links lose a message with probability `link_loss`
    /// (UAV-MEC's p): a message must survive both, so the channel drops it with probability
    /// 1 − (1 − drop_prob)(1 − link_loss) — the preset's p at the default drop_prob = 0.
    pub fn over_links(&self, link_loss: f64) -> EvaConfig {
        EvaConfig { drop_prob: 1.0 - (1.0 - self.drop_prob) * (1.0 - link_loss), ..self.clone() }
    }

    /// Bits per message dimension for `n_agents` agents: `msg_bits`, or with 0 the most that
    /// fit the budget (at most 16; 0 when not even one fits, which [`Self::check_budget`]
    /// refuses).
    pub fn bits_per_dim(&self, n_agents: usize) -> u32 {
        match self.msg_bits {
            0 => (self.bandwidth_bits / (n_agents * self.msg_dim).max(1)).min(16) as u32,
            bits => bits,
        }
    }

    /// The bandwidth constraint Σ_i bits(u_i) ≤ B for `n_agents` agents, as a config error on
    /// `eva.bandwidth_bits` that names the numbers.
    pub fn check_budget(&self, n_agents: usize) -> Result<(), Error> {
        let bits = self.bits_per_dim(n_agents);
        super::channel::check_budget(n_agents, self.msg_dim, bits, self.bandwidth_bits).map_err(|reason| {
            Error::InvalidValue {
                key: "eva.bandwidth_bits".into(),
                value: self.bandwidth_bits.to_string(),
                reason,
            }
        })
    }

    /// Width of one agent's actor input: [ẑ_i, o_i, one-hot id] or [ẑ_i, one-hot id].
    pub fn actor_dim(&self, spec: &EnvSpec) -> usize {
        let obs = match self.actor_input {
            ActorInput::BeliefObs => spec.obs_dim,
            ActorInput::Belief => 0,
        };
        self.latent_dim + obs + spec.n_agents
    }

    /// The latent encoder and critic head: the run's network shape, fed forward.
    pub fn latent(&self, network: &NetConfig) -> LatentConfig {
        LatentConfig {
            dim: self.latent_dim,
            ema_tau: self.ema_tau,
            head_layers: self.head_layers,
            net: network.clone(),
        }
    }

    /// The Backward Flow denoiser.
    pub fn diffusion(&self) -> DiffusionConfig {
        DiffusionConfig {
            steps: self.diffusion_steps,
            ddim_steps: self.ddim_steps,
            step_embed: self.step_embed,
            net: NetConfig {
                hidden: self.denoiser_hidden,
                layers: 2,
                activation: Activation::Relu,
                layer_norm: false,
                input_norm: false,
                ..NetConfig::default()
            },
        }
    }

    /// The messenger with KL weight `beta` (0 for the deterministic ablation).
    pub fn vib(&self, network: &NetConfig, beta: f64) -> VibConfig {
        VibConfig { msg_dim: self.msg_dim, beta, decoder_std: self.decoder_std, net: network.clone() }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn link_loss_compounds_with_the_configured_drop() {
        let c = EvaConfig::default();
        assert_eq!(c.over_links(0.0), c);
        assert!((c.over_links(0.15).drop_prob - 0.15).abs() < 1e-12);
        let stressed = EvaConfig { drop_prob: 0.3, ..c.clone() }.over_links(0.1);
        assert!((stressed.drop_prob - 0.37).abs() < 1e-12, "1 − 0.7 · 0.9");
    }
}
