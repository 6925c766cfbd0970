//! One run's learner: rollouts on a [`VecEnv`], PPO updates, evaluation and the state a
//! checkpoint holds.
//!
//! Random streams, all derived from the run seed ([`derive_seed`]): network initialisation,
//! action sampling + minibatch shuffling (one generator, saved in checkpoints), training envs
//! (re-seeded from the env-step count at every checkpoint boundary, so a resumed run sees the
//! same episodes as an uninterrupted one) and evaluation envs (the same seeds at every
//! evaluation). EVA-Gen adds its learner's stream (replay draws, diffusion and message noise);
//! its channel losses and DDIM start noise come from the action stream while training and from
//! a fixed stream at every evaluation.

mod evaluate;
mod rollout;
mod state;
mod stats;
mod update;

use std::sync::Arc;
use std::time::Instant;

use burn::optim::{AdamConfig, ModuleOptimizer};
use burn::tensor::Device;
use rand::SeedableRng;

use crate::bonus::{BonusKind, Mace};
use crate::cmimc::Cmimc;
use crate::components::CriticInput;
use crate::config::Config;
use crate::device::device;
use crate::envs::{EnvError, EnvRng, EnvSpec, MultiAgentEnv, VecEnv, derive_seed, make_env_with};
use crate::error::Error;
use crate::eva::channel::Channel;
use crate::eva::learner::EvaGen;
use crate::explaboff::ExplabOff;
use crate::extension::{Extension, Observation};
use crate::model::{ActorCritic, Critic};
use crate::nn::Init;
use crate::ppo::fused::FusedLearner;
use crate::ppo::{Dims, Rollout, ValueNorm};
use crate::recipe::{ExtensionKind, Recipe};

pub use evaluate::EvalActing;
pub use stats::{EpisodeRecord, EpisodeSummary, IterStats, LossStats, Timing};

/// Builds one environment of a run.
pub type EnvFactory = Arc<dyn Fn() -> Result<Box<dyn MultiAgentEnv>, EnvError> + Send + Sync>;

/// A factory for the registry environment of `config` (its `env` with its env options).
pub fn registry_factory(config: &Config) -> EnvFactory {
    let (name, options) = (config.env.clone(), config.env_options());
    Arc::new(move || make_env_with(&name, &options))
}

const INIT_STREAM: u64 = 1;
const TRAIN_STREAM: u64 = 2;
const ENV_STREAM: u64 = 3;
const EVAL_STREAM: u64 = 4;
/// The extension's own stream (EVA-Gen's learner, CMiMC's and ExplabOff's draws).
const EXTENSION_STREAM: u64 = 5;
const EVAL_ACTION_STREAM: u64 = 6;
const BONUS_STREAM: u64 = 7;

/// Caps the global rayon pool the CPU backend computes on (first call wins).
fn cap_threads(threads: usize) {
    // An already-built global pool (an earlier run in this process) is kept as it is.
    let _ = rayon::ThreadPoolBuilder::new().num_threads(threads).build_global();
}

/// Reusable host buffers of the acting path.
struct Scratch {
    actions: Vec<usize>,
}

/// A learner with its environments.
pub struct Trainer {
    config: Config,
    critic_input: Box<dyn CriticInput>,
    /// What the recipe adds to PPO (its hooks run at every step, rollout and optimizer step).
    ext: Box<dyn Extension>,
    /// MACE's intrinsic reward, if the run has it (it sees every step and adds to the rewards
    /// before GAE).
    bonus: Option<Mace>,
    factory: EnvFactory,
    spec: EnvSpec,
    metric_names: &'static [&'static str],
    device: Device,
    train_device: Device,
    model: ActorCritic,
    optim: ModuleOptimizer,
    /// The fused CPU path for a plain actor-critic (`config.fused` on `flex`), a copy of
    /// `model`'s parameters refreshed after every optimizer step.
    fused: Option<FusedLearner>,
    value_norm: Option<ValueNorm>,
    rng: EnvRng,
    venv: VecEnv,
    rollout: Rollout,
    /// GRU states, agent-major `[N × E × H]`.
    actor_h: Vec<f32>,
    critic_h: Vec<f32>,
    /// Whether each env's next step starts an episode.
    starts: Vec<bool>,
    env_steps: u64,
    /// The env-step count the training envs were last seeded at, and every action stepped in
    /// them since (env-major per step): a checkpoint between two reseeds replays them.
    reseeded_at: u64,
    replay: Vec<u32>,
    iteration: u64,
    scratch: Scratch,
}

/// Refuses a config whose buffers would not fit this machine: the training envs, a rollout of
/// `samples` agent-steps of `input_floats` network inputs each (plus actions, masks and PPO's
/// per-sample values), EVA-Gen's replay of `eva.replay_rollouts` rollouts, and the evaluation
/// envs (one per episode).
fn check_memory(config: &Config, spec: &EnvSpec, samples: usize, input_floats: usize) -> Result<(), Error> {
    let per_sample =
        input_floats + spec.n_actions + 2 * config.network.hidden * usize::from(config.network.gru) + 16;
    let replay = if Recipe::by_name(&config.algo)?.eva().is_some() { config.eva.replay_rollouts } else { 0 };
    let needs = crate::memory::env_bytes(spec, config.n_envs)
        .saturating_add(crate::memory::rollout_bytes(samples, per_sample))
        .saturating_add(crate::memory::rollout_bytes(samples.saturating_mul(replay), input_floats))
        .saturating_add(crate::memory::env_bytes(spec, config.eval_episodes));
    crate::memory::check(
        || {
            format!(
                "a run of n_envs = {} × rollout_len = {} on {} ({} agents) with eval_episodes = {}",
                config.n_envs, config.rollout_len, spec.name, spec.n_agents, config.eval_episodes
            )
        },
        needs,
    )
}

impl Trainer {
    /// A fresh learner for a validated `config`, with envs from `factory`.
    pub fn new(config: Config, factory: EnvFactory) -> Result<Trainer, Error> {
        Self::build(config, factory, 0)
    }

    fn build(config: Config, factory: EnvFactory, env_steps: u64) -> Result<Trainer, Error> {
        cap_threads(config.threads);
        let recipe = Recipe::by_name(&config.algo)?;
        let critic_input = recipe.critic_input();
        let device = device(&config.device)?;
        let train_device = device.clone().autodiff();
        let probe = factory()?;
        let (spec, metric_names) = (probe.spec().clone(), probe.metric_names());
        let critic_in = critic_input.dim(&spec);
        let c = &config.network;
        let mut init_rng = EnvRng::seed_from_u64(derive_seed(config.seed, INIT_STREAM));
        let latent = recipe.eva().map(|_| config.eva.latent(c));
        let actor_in = match recipe.extension {
            ExtensionKind::EvaGen(_) => config.eva.actor_dim(&spec),
            ExtensionKind::Cmimc => Cmimc::actor_dim(&config.cmimc, &spec),
            ExtensionKind::Observation | ExtensionKind::ExplabOff => Observation::new(&spec).actor_dim(),
        };
        let mut init = Init::new(&mut init_rng, &train_device);
        let model = ActorCritic::new(
            &mut init,
            spec.n_agents,
            actor_in,
            critic_in,
            spec.n_actions,
            c,
            latent.as_ref(),
        )?;
        let samples = config.rollout_len.saturating_mul(config.n_envs).saturating_mul(spec.n_agents);
        check_memory(&config, &spec, samples, actor_in + critic_in)?;
        let eva = config.eva.over_links(probe.message_loss());
        let ext_seed = derive_seed(config.seed, EXTENSION_STREAM);
        let mut ext: Box<dyn Extension> = match (recipe.extension, &model.critic) {
            (ExtensionKind::EvaGen(kinds), Critic::Latent(lc)) => Box::new(EvaGen::new(
                &mut init,
                &spec,
                &eva,
                c,
                kinds,
                &lc.encoder,
                samples,
                ext_seed,
                &device,
                &train_device,
            )?),
            (ExtensionKind::Cmimc, _) => {
                eva.check_budget(spec.n_agents)?;
                let channel = Channel { drop_prob: eva.drop_prob as f32, noise_std: eva.noise_std as f32 };
                Box::new(Cmimc::new(
                    &mut init,
                    &spec,
                    &config.cmimc,
                    c,
                    channel,
                    eva.msg_dim,
                    eva.bits_per_dim(spec.n_agents),
                    config.ppo.lr,
                    samples,
                    ext_seed,
                    &device,
                    &train_device,
                )?)
            }
            (ExtensionKind::ExplabOff, _) => Box::new(ExplabOff::new(
                &mut init,
                &spec,
                &config.explaboff,
                c,
                config.n_envs,
                config.rollout_len,
                ext_seed,
                &device,
                &train_device,
            )?),
            _ => Box::new(Observation::new(&spec)),
        };
        debug_assert_eq!(ext.actor_dim(), actor_in);
        // The fused loss has no auxiliary term.
        let fused = (config.fused && config.device == "flex" && !ext.has_aux_loss()).then(|| {
            FusedLearner::new(&model.actor, model.critic.value_head(), &model.critic.nets(), config.threads)
        });
        if fused.is_some() {
            ext.enable_fused();
        }
        let optim = AdamConfig::new().with_epsilon(config.ppo.adam_eps as f32).init();
        let hidden = if c.gru { c.hidden } else { 0 };
        let dims = Dims {
            steps: config.rollout_len,
            envs: config.n_envs,
            agents: spec.n_agents,
            actor_in,
            critic_in,
            actions: spec.n_actions,
            hidden,
        };
        let venv = Self::make_venv(&config, &factory, env_steps)?;
        let bonus = match config.bonus()? {
            BonusKind::None => None,
            BonusKind::Mace => Some(Mace::new(
                &config.mace,
                &spec,
                config.n_envs,
                config.rollout_len,
                config.ppo.gamma as f32,
                venv.count_keys().is_some(),
                derive_seed(config.seed, BONUS_STREAM),
            )?),
        };
        let state_len = config.n_envs * spec.n_agents * hidden;
        Ok(Trainer {
            value_norm: config.ppo.value_norm.then(|| ValueNorm::new(config.ppo.value_norm_beta)),
            rng: EnvRng::seed_from_u64(derive_seed(config.seed, TRAIN_STREAM)),
            rollout: Rollout::new(dims),
            actor_h: vec![0.0; state_len],
            critic_h: vec![0.0; state_len],
            starts: vec![true; config.n_envs],
            scratch: Scratch { actions: vec![0; config.n_envs * spec.n_agents] },
            env_steps,
            reseeded_at: env_steps,
            replay: Vec::new(),
            iteration: 0,
            config,
            critic_input,
            ext,
            bonus,
            factory,
            spec,
            metric_names,
            device,
            train_device,
            model,
            optim,
            fused,
            venv,
        })
    }

    /// The training envs; they compute count keys only for a count-based bonus.
    fn make_venv(config: &Config, factory: &EnvFactory, env_steps: u64) -> Result<VecEnv, Error> {
        let envs = (0..config.n_envs).map(|_| factory()).collect::<Result<Vec<_>, _>>()?;
        let seed = derive_seed(derive_seed(config.seed, ENV_STREAM), env_steps);
        let venv = VecEnv::new(envs, seed, 1);
        Ok(if config.bonus()? == BonusKind::Mace { venv.counting() } else { venv })
    }

    /// The run's config.
    pub fn config(&self) -> &Config {
        &self.config
    }
    /// The environment's spec.
    pub fn spec(&self) -> &EnvSpec {
        &self.spec
    }
    /// Names of the env's episode metrics.
    pub fn metric_names(&self) -> &'static [&'static str] {
        self.metric_names
    }

    /// Names of the extension's own `train.csv` columns (none for most recipes).
    pub fn extension_columns(&self) -> &'static [&'static str] {
        self.ext.columns()
    }
    /// Env steps done.
    pub fn env_steps(&self) -> u64 {
        self.env_steps
    }
    /// Iterations done.
    pub fn iteration(&self) -> u64 {
        self.iteration
    }

    /// The actor-critic's matmul FLOPs per env step: for each of the N agents, one actor and
    /// one critic forward while acting, and forward + backward (3× a forward) in each of the
    /// update's epochs. Biases, norms, nonlinearities, bootstrap values and EVA-Gen's own
    /// networks are not counted.
    pub fn flops_per_env_step(&self) -> u64 {
        let per_sample = self.model.actor.matmul_flops_per_row() + self.model.critic.matmul_flops_per_row();
        self.spec.n_agents as u64 * per_sample * (1 + 3 * self.config.ppo.epochs as u64)
    }

    /// Whether the fused CPU path runs the actor-critic.
    pub fn is_fused(&self) -> bool {
        self.fused.is_some()
    }

    /// EVA-Gen's belief sampler FLOPs per decision (one sample of one agent), if any.
    pub fn belief_flops_per_decision(&self) -> Option<u64> {
        self.ext.flops_per_decision()
    }

    /// The per-sample weights of the last rollout's PPO loss (EVA-Gen: ρ; otherwise ones).
    pub fn sample_weights(&self) -> &[f32] {
        &self.rollout.weights
    }

    /// Starts fresh episodes in every training env, seeded from the env-step count.
    pub fn reseed_envs(&mut self) -> Result<(), Error> {
        self.venv = Self::make_venv(&self.config, &self.factory, self.env_steps)?;
        self.reseeded_at = self.env_steps;
        self.replay.clear();
        if let Some(bonus) = &mut self.bonus {
            bonus.envs_reset();
        }
        self.starts.fill(true);
        self.actor_h.fill(0.0);
        self.critic_h.fill(0.0);
        Ok(())
    }

    /// One iteration: a rollout of `rollout_len` steps in every env, then a PPO update.
    pub fn iterate(&mut self) -> Result<IterStats, Error> {
        let mut timing = Timing::default();
        let t0 = Instant::now();
        let episodes = self.collect(&mut timing);
        let t1 = Instant::now();
        timing.act_s = (t1 - t0).as_secs_f64() - timing.env_s - timing.belief_s;
        let bonus = self.bonus.as_mut().map(|b| {
            let r = &mut self.rollout;
            let done: Vec<bool> = r.terminated.iter().zip(&r.truncated).map(|(a, b)| a | b).collect();
            b.add_rewards(&r.actions, &r.log_probs, &done, &mut r.rewards)
        });
        self.ext.before_advantages(&mut self.rollout)?;
        let p = &self.config.ppo;
        self.rollout.compute_advantages(p.gamma as f32, p.gae_lambda as f32);
        self.rollout.weights.fill(1.0);
        let t2 = Instant::now();
        timing.advantage_s = (t2 - t1).as_secs_f64();
        let after = self.ext.after_advantages(&self.model.critic, &mut self.rollout)?;
        if let Some(stats) = &after.eva {
            for (loss, value) in [("diffusion", stats.diffusion_loss), ("message KL", stats.kl)] {
                if !value.is_finite() {
                    return Err(Error::NonFiniteLoss {
                        loss,
                        value,
                        step: self.env_steps,
                        last_checkpoint: None,
                    });
                }
            }
        }
        let t3 = Instant::now();
        timing.eva_learn_s = (t3 - t2).as_secs_f64();
        let losses = self.update(after.sampling.as_deref())?;
        timing.update_s = t3.elapsed().as_secs_f64();
        self.iteration += 1;
        Ok(IterStats {
            env_steps: self.env_steps,
            iteration: self.iteration,
            train: EpisodeSummary::of(&episodes, self.metric_names),
            losses,
            timing,
            eva: after.eva,
            bonus,
            extension: self.ext.column_values(),
        })
    }

    /// Copies the model's parameters into the fused path (after they changed).
    fn refresh_fused(&mut self) {
        if let Some(f) = &mut self.fused {
            f.refresh(&self.model.actor, self.model.critic.value_head(), &self.model.critic.nets());
        }
    }
}
