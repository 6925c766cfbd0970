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

use std::sync::Arc;
use std::time::Instant;

use burn::module::Module;
use burn::optim::{AdamConfig, GradientsParams, ModuleOptimizer};
use burn::store::ModuleRecord;
use burn::tensor::{Bytes, Device, Tensor, TensorData};
use rand::SeedableRng;
use rand::seq::SliceRandom;
use serde::{Deserialize, Serialize};

use crate::checkpoint;
use crate::components::{Components, write_one_hot};
use crate::config::{Config, EvalPolicy};
use crate::device::device;
use crate::envs::{
    EnvError, EnvRng, EnvSpec, EpisodeMetrics, FinishedEpisode, MultiAgentEnv, VecEnv, derive_seed, make_env,
};
use crate::error::Error;
use crate::eva::learner::{EvaGen, EvaStats};
use crate::eva::weighted::WeightedSampler;
use crate::model::{ActorCritic, Critic};
use crate::nn::{Init, Recurrence};
use crate::ppo::dist::{greedy, masked_log_softmax, sample};
use crate::ppo::fused::FusedLearner;
use crate::ppo::loss::LossCoefs;
use crate::ppo::{Dims, MiniBatch, Rollout, ValueNorm, clip_global_norm};
use crate::recipe::{AuxKind, Recipe};

/// Builds one environment of a run.
pub type EnvFactory = Arc<dyn Fn() -> Result<Box<dyn MultiAgentEnv>, EnvError> + Send + Sync>;

/// A factory for the registry environment `name`.
pub fn registry_factory(name: &str) -> EnvFactory {
    let name = name.to_string();
    Arc::new(move || make_env(&name))
}

const INIT_STREAM: u64 = 1;
const TRAIN_STREAM: u64 = 2;
const ENV_STREAM: u64 = 3;
const EVAL_STREAM: u64 = 4;
const EVA_STREAM: u64 = 5;
const EVAL_ACTION_STREAM: u64 = 6;

/// Caps the global rayon pool the CPU backend computes on (first call wins).
fn cap_threads(threads: usize) {
    // An already-built global pool (an earlier run in this process) is kept as it is.
    let _ = rayon::ThreadPoolBuilder::new().num_threads(threads).build_global();
}

/// Means of the loss terms over one update's minibatches.
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize)]
pub struct LossStats {
    /// Clipped surrogate loss.
    pub policy: f32,
    /// Value loss.
    pub value: f32,
    /// Policy entropy.
    pub entropy: f32,
    /// KL(old‖new) estimate.
    pub approx_kl: f32,
    /// Fraction of clipped ratios.
    pub clip_frac: f32,
    /// Global gradient norm before clipping.
    pub grad_norm: f32,
}

/// Aggregate of finished episodes.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct EpisodeSummary {
    /// Number of episodes.
    pub episodes: usize,
    /// Fraction that succeeded (SR).
    pub success_rate: f32,
    /// Mean team return (ER).
    pub mean_return: f32,
    /// Mean length.
    pub mean_length: f32,
    /// Means of the env's own metrics, by name (in the env's order; a JSON object).
    #[serde(serialize_with = "as_map")]
    pub metrics: Vec<(String, f32)>,
}

fn as_map<S: serde::Serializer>(pairs: &[(String, f32)], s: S) -> Result<S::Ok, S::Error> {
    s.collect_map(pairs.iter().map(|(k, v)| (k, v)))
}

impl EpisodeSummary {
    fn of(episodes: &[EpisodeMetrics], names: &[&str]) -> Option<EpisodeSummary> {
        if episodes.is_empty() {
            return None;
        }
        let n = episodes.len() as f32;
        let mean = |f: &dyn Fn(&EpisodeMetrics) -> f32| episodes.iter().map(f).sum::<f32>() / n;
        Some(EpisodeSummary {
            episodes: episodes.len(),
            success_rate: mean(&|m| f32::from(u8::from(m.success))),
            mean_return: mean(&|m| m.episode_return),
            mean_length: mean(&|m| m.length as f32),
            metrics: names
                .iter()
                .enumerate()
                .map(|(k, name)| (name.to_string(), mean(&|m| m.extra[k])))
                .collect(),
        })
    }
}

/// Wall seconds of one iteration, by phase.
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize)]
pub struct Timing {
    /// Stepping the training envs.
    pub env_s: f64,
    /// Acting: building inputs, network forwards, sampling, storing the rollout (EVA-Gen's
    /// belief sampling excluded).
    pub act_s: f64,
    /// EVA-Gen's belief sampling and messages while acting.
    pub belief_s: f64,
    /// Bonus, GAE and sample weights.
    pub advantage_s: f64,
    /// EVA-Gen's learner: diffusion model, messenger, sample weights.
    pub eva_learn_s: f64,
    /// The PPO update.
    pub update_s: f64,
}

impl Timing {
    /// Seconds collecting the rollout (env stepping, acting and belief sampling).
    pub fn rollout_s(&self) -> f64 {
        self.env_s + self.act_s + self.belief_s
    }

    /// All phases.
    pub fn total_s(&self) -> f64 {
        self.rollout_s() + self.advantage_s + self.eva_learn_s + self.update_s
    }

    /// Adds `other`'s seconds.
    pub fn add(&mut self, other: &Timing) {
        self.env_s += other.env_s;
        self.act_s += other.act_s;
        self.belief_s += other.belief_s;
        self.advantage_s += other.advantage_s;
        self.eva_learn_s += other.eva_learn_s;
        self.update_s += other.update_s;
    }
}

/// What one training iteration did.
#[derive(Debug, Clone)]
pub struct IterStats {
    /// Env steps after it.
    pub env_steps: u64,
    /// Iterations done after it.
    pub iteration: u64,
    /// Training episodes that ended during its rollout.
    pub train: Option<EpisodeSummary>,
    /// Loss terms of its update.
    pub losses: LossStats,
    /// Where its wall time went.
    pub timing: Timing,
    /// EVA-Gen's means (EVA-Gen recipes only).
    pub eva: Option<EvaStats>,
}

/// The checkpoint header.
#[derive(Debug, Serialize, Deserialize)]
struct Header {
    crate_version: String,
    config: Config,
    env_steps: u64,
    iteration: u64,
    rng: EnvRng,
    value_norm: Option<ValueNorm>,
}

/// Reusable host buffers of the acting path.
struct Scratch {
    features: Vec<f32>,
    messages: Vec<f32>,
    actions: Vec<usize>,
    log_probs: Vec<f32>,
}

/// A learner with its environments.
pub struct Trainer {
    config: Config,
    components: Components,
    factory: EnvFactory,
    spec: EnvSpec,
    metric_names: &'static [&'static str],
    device: Device,
    train_device: Device,
    model: ActorCritic,
    optim: ModuleOptimizer,
    /// EVA-Gen's learner (EVA-Gen recipes only).
    eva: Option<EvaGen>,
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
    iteration: u64,
    scratch: Scratch,
}

/// Sizes of the actor's inputs: features, messages, then the one-hot agent id.
fn actor_dims(components: &Components, spec: &EnvSpec) -> (usize, usize, usize) {
    let f = components.perception.dim(spec);
    let m = components.messenger.dim(spec);
    (f, m, f + m + spec.n_agents)
}

/// Writes `[E × N × Fa]` actor inputs for the observations `obs` `[E × N × obs_dim]`.
fn write_actor_inputs(
    components: &mut Components,
    spec: &EnvSpec,
    obs: &[f32],
    scratch: &mut Scratch,
    out: &mut [f32],
) {
    let (fd, md, width) = actor_dims(components, spec);
    let (n, od) = (spec.n_agents, spec.obs_dim);
    scratch.features.resize(n * fd, 0.0);
    scratch.messages.resize(n * md, 0.0);
    for (env_obs, env_out) in obs.chunks_exact(n * od).zip(out.chunks_exact_mut(n * width)) {
        for i in 0..n {
            components
                .perception
                .perceive(&env_obs[i * od..(i + 1) * od], &mut scratch.features[i * fd..(i + 1) * fd]);
        }
        components.messenger.exchange(&scratch.features, &mut scratch.messages);
        for (i, row) in env_out.chunks_exact_mut(width).enumerate() {
            row[..fd].copy_from_slice(&scratch.features[i * fd..(i + 1) * fd]);
            row[fd..fd + md].copy_from_slice(&scratch.messages[i * md..(i + 1) * md]);
            write_one_hot(i, &mut row[fd + md..]);
        }
    }
}

/// Writes `[E × N × Fc]` critic inputs.
fn write_critic_inputs(components: &Components, spec: &EnvSpec, obs: &[f32], state: &[f32], out: &mut [f32]) {
    let (n, od, sd) = (spec.n_agents, spec.obs_dim, spec.state_dim);
    let width = components.critic.dim(spec);
    for (e, env_out) in out.chunks_exact_mut(n * width).enumerate() {
        for (i, row) in env_out.chunks_exact_mut(width).enumerate() {
            components.critic.write(
                spec,
                &obs[e * n * od..(e + 1) * n * od],
                &state[e * sd..(e + 1) * sd],
                i,
                row,
            );
        }
    }
}

/// `[E × N × F]` → agent-major `[N × E × F]` (and back, with `from_agent_major`).
fn transpose(src: &[f32], outer: usize, inner: usize, f: usize) -> Vec<f32> {
    let mut dst = vec![0.0; src.len()];
    for o in 0..outer {
        for i in 0..inner {
            let s = (o * inner + i) * f;
            let d = (i * outer + o) * f;
            dst[d..d + f].copy_from_slice(&src[s..s + f]);
        }
    }
    dst
}

/// One inference pass of a network's `forward` over agent-major rows `[N × rows × F]`, with GRU state
/// `[N × rows × H]` if the net is recurrent. Returns outputs `[N × rows × out]` and the new state.
fn infer(
    forward: impl Fn(Tensor<3>, Option<Recurrence>) -> (Tensor<3>, Option<Tensor<3>>),
    device: &Device,
    x: Vec<f32>,
    n: usize,
    f: usize,
    h: Option<&[f32]>,
) -> (Vec<f32>, Option<Vec<f32>>) {
    let rows = x.len() / (n * f);
    let x = Tensor::<3>::from_data(TensorData::new(x, [n, rows, f]), device);
    let rec = h.map(|h| {
        let hidden = h.len() / (n * rows);
        Recurrence {
            h0: Tensor::from_data(TensorData::new(h.to_vec(), [n, rows, hidden]), device),
            keep: Tensor::ones([n, rows, 1], device),
            len: 1,
        }
    });
    let (out, h) = forward(x, rec);
    let read = |t: Tensor<3>| t.into_data().try_into_vec::<f32>().expect("f32 output");
    (read(out), h.map(read))
}

/// Zeroes the agent-major GRU state `[N × E × H]` of every env in `reset`.
fn reset_hidden(h: &mut [f32], reset: &[bool], hidden: usize) {
    let e_count = reset.len();
    for (row, chunk) in h.chunks_exact_mut(hidden).enumerate() {
        if reset[row % e_count] {
            chunk.fill(0.0);
        }
    }
}

impl Trainer {
    /// A fresh learner for a validated `config`, with envs from `factory`.
    pub fn new(config: Config, factory: EnvFactory) -> Result<Trainer, Error> {
        Self::build(config, factory, 0)
    }

    fn build(config: Config, factory: EnvFactory, env_steps: u64) -> Result<Trainer, Error> {
        cap_threads(config.threads);
        let recipe = Recipe::by_name(&config.algo)?;
        let components = recipe.components();
        let device = device(&config.device)?;
        let train_device = device.clone().autodiff();
        let probe = factory()?;
        let (spec, metric_names) = (probe.spec().clone(), probe.metric_names());
        let critic_in = components.critic.dim(&spec);
        let c = &config.network;
        let mut init_rng = EnvRng::seed_from_u64(derive_seed(config.seed, INIT_STREAM));
        let latent = recipe.eva.map(|_| config.eva.latent(c));
        let actor_in = match recipe.eva {
            Some(_) => config.eva.actor_dim(&spec),
            None => actor_dims(&components, &spec).2,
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
        let samples = config.rollout_len * config.n_envs * spec.n_agents;
        let eva = match (recipe.eva, &model.critic) {
            (Some(kinds), Critic::Latent(lc)) => Some(EvaGen::new(
                &mut init,
                &spec,
                &config.eva,
                c,
                kinds,
                &lc.encoder,
                samples,
                derive_seed(config.seed, EVA_STREAM),
                &device,
                &train_device,
            )?),
            _ => None,
        };
        // The fused loss has no auxiliary term.
        let fused = (config.fused && config.device == "flex" && recipe.aux == AuxKind::None)
            .then(|| FusedLearner::new(&model.actor, &model.critic.nets(), config.threads));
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
        let state_len = config.n_envs * spec.n_agents * hidden;
        Ok(Trainer {
            value_norm: config.ppo.value_norm.then(|| ValueNorm::new(config.ppo.value_norm_beta)),
            rng: EnvRng::seed_from_u64(derive_seed(config.seed, TRAIN_STREAM)),
            rollout: Rollout::new(dims),
            actor_h: vec![0.0; state_len],
            critic_h: vec![0.0; state_len],
            starts: vec![true; config.n_envs],
            scratch: Scratch {
                features: Vec::new(),
                messages: Vec::new(),
                actions: vec![0; config.n_envs * spec.n_agents],
                log_probs: vec![0.0; spec.n_actions],
            },
            env_steps,
            iteration: 0,
            config,
            components,
            factory,
            spec,
            metric_names,
            device,
            train_device,
            model,
            optim,
            eva,
            fused,
            venv,
        })
    }

    fn make_venv(config: &Config, factory: &EnvFactory, env_steps: u64) -> Result<VecEnv, Error> {
        let envs = (0..config.n_envs).map(|_| factory()).collect::<Result<Vec<_>, _>>()?;
        let seed = derive_seed(derive_seed(config.seed, ENV_STREAM), env_steps);
        Ok(VecEnv::new(envs, seed, 1))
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
        self.eva.as_ref().map(EvaGen::flops_per_decision)
    }

    /// The per-sample weights of the last rollout's PPO loss (EVA-Gen: ρ; otherwise ones).
    pub fn sample_weights(&self) -> &[f32] {
        &self.rollout.weights
    }

    /// Starts fresh episodes in every training env, seeded from the env-step count.
    pub fn reseed_envs(&mut self) -> Result<(), Error> {
        self.venv = Self::make_venv(&self.config, &self.factory, self.env_steps)?;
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
        self.components.bonus.add(&mut self.rollout);
        let p = &self.config.ppo;
        self.rollout.compute_advantages(p.gamma as f32, p.gae_lambda as f32);
        self.components.weighting.weigh(&mut self.rollout);
        let t2 = Instant::now();
        timing.advantage_s = (t2 - t1).as_secs_f64();
        let (sampling, eva) = match (&mut self.eva, &self.model.critic) {
            (Some(learner), Critic::Latent(critic)) => {
                let (w, stats) = learner.learn(&critic.valid(), &mut self.rollout)?;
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
                (Some(w), Some(stats))
            }
            _ => (None, None),
        };
        let t3 = Instant::now();
        timing.eva_learn_s = (t3 - t2).as_secs_f64();
        let losses = self.update(sampling.as_deref())?;
        timing.update_s = t3.elapsed().as_secs_f64();
        self.iteration += 1;
        Ok(IterStats {
            env_steps: self.env_steps,
            iteration: self.iteration,
            train: EpisodeSummary::of(&episodes, self.metric_names),
            losses,
            timing,
            eva,
        })
    }

    /// Copies the model's parameters into the fused path (after they changed).
    fn refresh_fused(&mut self) {
        if let Some(f) = &mut self.fused {
            f.refresh(&self.model.actor, &self.model.critic.nets());
        }
    }

    /// Values (de-normalised) of the critic inputs `[E × N × Fc]` under GRU state `h`.
    fn values(&mut self, net: &Critic, critic_in: &[f32], h: Option<&[f32]>) -> (Vec<f32>, Option<Vec<f32>>) {
        let d = self.rollout.dims;
        let x = transpose(critic_in, d.envs, d.agents, d.critic_in);
        let (v, h) = match &mut self.fused {
            Some(f) => f.value(&x, d.agents, h),
            None => infer(|x, r| net.forward(x, r), &self.device, x, d.agents, d.critic_in, h),
        };
        let v = transpose(&v, d.agents, d.envs, 1);
        let v = match &self.value_norm {
            Some(vn) => v.into_iter().map(|x| vn.denormalize(x)).collect(),
            None => v,
        };
        (v, h)
    }

    /// Collects one rollout; returns the episodes that ended during it.
    fn collect(&mut self, timing: &mut Timing) -> Vec<EpisodeMetrics> {
        let model = self.model.valid();
        let d = self.rollout.dims;
        let (n, e_count, a) = (d.agents, d.envs, d.actions);
        let per_step = e_count * n;
        let recurrent = d.hidden > 0;
        let mut ended = Vec::new();
        let mut critic_final = vec![0.0; per_step * d.critic_in];
        for t in 0..d.steps {
            let s = t * per_step;
            let r = &mut self.rollout;
            let actor_in = &mut r.actor_in[s * d.actor_in..(s + per_step) * d.actor_in];
            match &mut self.eva {
                Some(eva) => {
                    let start = Instant::now();
                    eva.perceive(self.venv.obs(), self.venv.state(), actor_in, Some(s), &mut self.rng);
                    timing.belief_s += start.elapsed().as_secs_f64();
                }
                None => write_actor_inputs(
                    &mut self.components,
                    &self.spec,
                    self.venv.obs(),
                    &mut self.scratch,
                    actor_in,
                ),
            }
            write_critic_inputs(
                &self.components,
                &self.spec,
                self.venv.obs(),
                self.venv.state(),
                &mut r.critic_in[s * d.critic_in..(s + per_step) * d.critic_in],
            );
            r.avail[s * a..(s + per_step) * a].copy_from_slice(self.venv.avail());
            r.starts[t * e_count..(t + 1) * e_count].copy_from_slice(&self.starts);
            if recurrent {
                reset_hidden(&mut self.actor_h, &self.starts, d.hidden);
                reset_hidden(&mut self.critic_h, &self.starts, d.hidden);
                let hs = s * d.hidden..(s + per_step) * d.hidden;
                r.actor_h[hs.clone()].copy_from_slice(&transpose(&self.actor_h, n, e_count, d.hidden));
                r.critic_h[hs].copy_from_slice(&transpose(&self.critic_h, n, e_count, d.hidden));
            }
            let x =
                transpose(&r.actor_in[s * d.actor_in..(s + per_step) * d.actor_in], e_count, n, d.actor_in);
            let h = recurrent.then_some(&self.actor_h[..]);
            let (logits, actor_h) = match &mut self.fused {
                Some(f) => f.act(&x, n, h),
                None => infer(|x, r| model.actor.forward(x, r), &self.device, x, n, d.actor_in, h),
            };
            let critic_in = self.rollout.critic_in[s * d.critic_in..(s + per_step) * d.critic_in].to_vec();
            let critic_h = recurrent.then(|| self.critic_h.clone());
            let (values, critic_h) = self.values(&model.critic, &critic_in, critic_h.as_deref());
            let r = &mut self.rollout;
            for e in 0..e_count {
                for i in 0..n {
                    let k = s + e * n + i;
                    let row = (i * e_count + e) * a;
                    masked_log_softmax(
                        &logits[row..row + a],
                        &r.avail[k * a..(k + 1) * a],
                        &mut self.scratch.log_probs,
                    );
                    let (action, lp) = sample(&self.scratch.log_probs, &mut self.rng);
                    self.scratch.actions[e * n + i] = action;
                    r.actions[k] = action;
                    r.log_probs[k] = lp;
                }
            }
            r.values[s..s + per_step].copy_from_slice(&values);
            let start = Instant::now();
            let finished: Vec<FinishedEpisode> = self.venv.step(&self.scratch.actions).to_vec();
            timing.env_s += start.elapsed().as_secs_f64();
            ended.extend(finished.iter().map(|f| f.metrics));
            let r = &mut self.rollout;
            for e in 0..e_count {
                r.rewards[s + e * n..s + (e + 1) * n].fill(self.venv.reward()[e]);
            }
            r.terminated[t * e_count..(t + 1) * e_count].copy_from_slice(self.venv.terminated());
            r.truncated[t * e_count..(t + 1) * e_count].copy_from_slice(self.venv.truncated());
            if self.venv.truncated().iter().any(|&x| x) {
                write_critic_inputs(
                    &self.components,
                    &self.spec,
                    self.venv.final_obs(),
                    self.venv.final_state(),
                    &mut critic_final,
                );
                let h = critic_h.clone();
                let (boot, _) = self.values(&model.critic, &critic_final, h.as_deref());
                self.rollout.bootstrap[s..s + per_step].copy_from_slice(&boot);
            }
            for e in 0..e_count {
                self.starts[e] = self.venv.terminated()[e] || self.venv.truncated()[e];
            }
            if let (Some(ah), Some(ch)) = (actor_h, critic_h) {
                self.actor_h = ah;
                self.critic_h = ch;
            }
        }
        let mut last_in = vec![0.0; per_step * d.critic_in];
        write_critic_inputs(&self.components, &self.spec, self.venv.obs(), self.venv.state(), &mut last_in);
        if recurrent {
            reset_hidden(&mut self.critic_h, &self.starts, d.hidden);
        }
        let h = recurrent.then(|| self.critic_h.clone());
        let (last, _) = self.values(&model.critic, &last_in, h.as_deref());
        self.rollout.last_values.copy_from_slice(&last);
        self.env_steps += (d.steps * e_count) as u64;
        ended
    }

    /// The coefficients of the PPO objective.
    fn coefs(&self) -> LossCoefs {
        let p = &self.config.ppo;
        LossCoefs {
            clip: p.clip as f32,
            value_clip: p.value_clip.then_some(p.clip as f32),
            value_loss: p.value_loss,
            huber_delta: p.huber_delta as f32,
            value_coef: p.value_coef as f32,
            entropy_coef: p.entropy_coef as f32,
        }
    }

    /// burn's autodiff of one minibatch's loss: the loss means (total, policy, value, entropy,
    /// KL, clip fraction), the gradients clipped to `max_norm`, and the norm before clipping.
    fn autodiff_gradients(&self, mb: &MiniBatch, max_norm: f32) -> ([f32; 6], GradientsParams, f32) {
        let terms = self.loss(mb);
        let scalars: Vec<f32> = Tensor::cat(
            vec![
                terms.total.clone(),
                terms.policy,
                terms.value,
                terms.entropy,
                terms.approx_kl,
                terms.clip_frac,
            ],
            0,
        )
        .into_data()
        .try_into_vec()
        .expect("f32 losses");
        let mut grads = GradientsParams::from_grads(terms.total.backward(), &self.model);
        let grad_norm = clip_global_norm(&mut grads, &self.model, max_norm);
        (scalars.try_into().expect("six loss terms"), grads, grad_norm)
    }

    /// The PPO loss terms of one minibatch under the current model, with the aux term.
    fn loss(&self, mb: &MiniBatch) -> crate::ppo::loss::LossTerms {
        let mut terms = self.model.loss(mb, &self.coefs());
        if let Some(aux) = self.components.aux.loss(mb) {
            terms.total = terms.total + aux;
        }
        terms
    }

    /// PPO epochs over the current rollout: each epoch a shuffle of the rollout's units, or,
    /// with per-sample `sampling` weights (EVA-Gen's D_val), as many units drawn with
    /// replacement ∝ the weight of their first sample (EVA-Gen's w depends on the state only, so
    /// every agent of a step has the same).
    fn update(&mut self, sampling: Option<&[f32]>) -> Result<LossStats, Error> {
        let p = self.config.ppo.clone();
        if let Some(vn) = &mut self.value_norm {
            vn.update(&self.rollout.returns);
        }
        let norm = |x: &f32| self.value_norm.as_ref().map_or(*x, |vn| vn.normalize(*x));
        let old_values: Vec<f32> = self.rollout.values.iter().map(norm).collect();
        let targets: Vec<f32> = self.rollout.returns.iter().map(norm).collect();
        if p.advantage_norm {
            self.rollout.normalize_advantages();
        }
        let d = self.rollout.dims;
        let len = if d.hidden > 0 { self.config.network.chunk_len } else { 1 };
        let mut units: Vec<(usize, usize)> =
            (0..d.steps / len).flat_map(|c| (0..d.envs).map(move |e| (c, e))).collect();
        let per_batch = units.len().div_ceil(p.minibatches);
        let drawn = sampling.map(|w| {
            let unit_w: Vec<f32> = units.iter().map(|&(c, e)| w[self.rollout.index(c * len, e, 0)]).collect();
            WeightedSampler::new(&unit_w)
        });
        let coefs = self.coefs();
        let mut sum = [0.0f64; 6];
        let mut count = 0;
        for _ in 0..p.epochs {
            let order: Vec<(usize, usize)> = match &drawn {
                Some(sampler) => {
                    sampler.sample_n(units.len(), &mut self.rng).into_iter().map(|k| units[k]).collect()
                }
                None => {
                    units.shuffle(&mut self.rng);
                    units.clone()
                }
            };
            for chunk in order.chunks(per_batch) {
                let max_norm = p.max_grad_norm as f32;
                let (scalars, grads, grad_norm) = match &mut self.fused {
                    Some(f) => {
                        let (sums, samples) =
                            f.gradients(&self.rollout, chunk, len, &old_values, &targets, &coefs);
                        let mut grads = GradientsParams::new();
                        let norm = f.clip_and_register(max_norm, &self.device, &mut grads);
                        (sums.means(samples, &coefs), grads, norm)
                    }
                    None => {
                        let mb = MiniBatch::gather(
                            &self.rollout,
                            chunk,
                            len,
                            &old_values,
                            &targets,
                            &self.train_device,
                        );
                        self.autodiff_gradients(&mb, max_norm)
                    }
                };
                for (name, value) in ["total", "policy", "value", "entropy"].iter().zip(&scalars) {
                    if !value.is_finite() {
                        return Err(Error::NonFiniteLoss {
                            loss: name,
                            value: *value,
                            step: self.env_steps,
                            last_checkpoint: None,
                        });
                    }
                }
                if !grad_norm.is_finite() {
                    return Err(Error::NonFiniteLoss {
                        loss: "gradient",
                        value: grad_norm,
                        step: self.env_steps,
                        last_checkpoint: None,
                    });
                }
                self.model = self.optim.step(p.lr, self.model.clone(), grads);
                self.refresh_fused();
                if let (Some(eva), Critic::Latent(critic)) = (&mut self.eva, &self.model.critic) {
                    eva.track(&critic.encoder)?;
                }
                for (acc, v) in sum.iter_mut().zip(scalars[1..].iter().chain([&grad_norm])) {
                    *acc += f64::from(*v);
                }
                count += 1;
            }
        }
        let mean = |k: usize| (sum[k] / f64::from(count)) as f32;
        Ok(LossStats {
            policy: mean(0),
            value: mean(1),
            entropy: mean(2),
            approx_kl: mean(3),
            clip_frac: mean(4),
            grad_norm: mean(5),
        })
    }

    /// Evaluation under the config's `eval_policy` (greedy by default): one episode in each of
    /// `episodes` envs seeded from the run seed (the same episodes, and with `sample` the same
    /// action draws, at every call).
    pub fn evaluate(&mut self, episodes: usize) -> Result<EpisodeSummary, Error> {
        let model = self.model.valid();
        let envs = (0..episodes).map(|_| (self.factory)()).collect::<Result<Vec<_>, _>>()?;
        let mut venv = VecEnv::new(envs, derive_seed(self.config.seed, EVAL_STREAM), 1);
        let (n, a) = (self.spec.n_agents, self.spec.n_actions);
        let width = self.rollout.dims.actor_in;
        let hidden = self.rollout.dims.hidden;
        let mut h = vec![0.0; n * episodes * hidden];
        let mut inputs = vec![0.0; episodes * n * width];
        let mut actions = vec![0; episodes * n];
        let mut log_probs = vec![0.0; a];
        let mut results: Vec<Option<EpisodeMetrics>> = vec![None; episodes];
        let mut noise =
            EnvRng::seed_from_u64(derive_seed(derive_seed(self.config.seed, EVAL_STREAM), EVA_STREAM));
        let mut act_rng = EnvRng::seed_from_u64(derive_seed(
            derive_seed(self.config.seed, EVAL_STREAM),
            EVAL_ACTION_STREAM,
        ));
        let mut done = vec![false; episodes];
        while results.iter().any(Option::is_none) {
            match &mut self.eva {
                Some(eva) => eva.perceive(venv.obs(), venv.state(), &mut inputs, None, &mut noise),
                None => write_actor_inputs(
                    &mut self.components,
                    &self.spec,
                    venv.obs(),
                    &mut self.scratch,
                    &mut inputs,
                ),
            }
            let x = transpose(&inputs, episodes, n, width);
            let h_in = (hidden > 0).then_some(&h[..]);
            let (logits, h_next) = match &mut self.fused {
                Some(f) => f.act(&x, n, h_in),
                None => infer(|x, r| model.actor.forward(x, r), &self.device, x, n, width, h_in),
            };
            for e in 0..episodes {
                for i in 0..n {
                    let row = (i * episodes + e) * a;
                    let k = (e * n + i) * a;
                    masked_log_softmax(&logits[row..row + a], &venv.avail()[k..k + a], &mut log_probs);
                    actions[e * n + i] = match self.config.eval_policy {
                        EvalPolicy::Greedy => greedy(&log_probs),
                        EvalPolicy::Sample => sample(&log_probs, &mut act_rng).0,
                    };
                }
            }
            done.fill(false);
            for f in venv.step(&actions) {
                results[f.env].get_or_insert(f.metrics);
                done[f.env] = true;
            }
            if let Some(next) = h_next {
                h = next;
                reset_hidden(&mut h, &done, hidden);
            }
        }
        let results: Vec<EpisodeMetrics> = results.into_iter().flatten().collect();
        Ok(EpisodeSummary::of(&results, self.metric_names).expect("at least one episode"))
    }

    /// Writes a checkpoint of the learner (model, optimizer, value normaliser, RNG, counters,
    /// and EVA-Gen's learner).
    pub fn save(&self, path: &std::path::Path) -> Result<(), Error> {
        let fail = |what: &str, e: &dyn std::fmt::Display| Error::Checkpoint {
            path: path.to_path_buf(),
            reason: format!("cannot encode the {what}: {e}"),
        };
        let model = self.model.clone().into_record().into_bytes().map_err(|e| fail("model", &e))?;
        let optimizer = self.optim.into_bytes().map_err(|e| fail("optimizer", &e))?;
        let header = Header {
            crate_version: env!("CARGO_PKG_VERSION").to_string(),
            config: self.config.clone(),
            env_steps: self.env_steps,
            iteration: self.iteration,
            rng: self.rng.clone(),
            value_norm: self.value_norm.clone(),
        };
        checkpoint::write(
            path,
            &checkpoint::Parts {
                header: serde_json::to_vec(&header).map_err(|e| fail("header", &e))?,
                model: model.to_vec(),
                optimizer: optimizer.to_vec(),
                eva: self
                    .eva
                    .as_ref()
                    .map(EvaGen::to_bytes)
                    .transpose()
                    .map_err(|e| fail("EVA-Gen learner", &e))?,
            },
        )
    }

    /// Restores a learner from a checkpoint. The checkpoint's config must equal `config` in
    /// everything but `steps` (the budget may be extended) and `eval_policy`; the envs restart from the seeds of
    /// the checkpoint's env-step count.
    pub fn load(path: &std::path::Path, config: &Config, factory: EnvFactory) -> Result<Trainer, Error> {
        let bad = |reason: String| Error::Checkpoint { path: path.to_path_buf(), reason };
        let parts = checkpoint::read(path)?;
        let header: Header =
            serde_json::from_slice(&parts.header).map_err(|e| bad(format!("unreadable header: {e}")))?;
        let mut saved = header.config.clone();
        saved.steps = config.steps;
        saved.eval_policy = config.eval_policy;
        if &saved != config {
            return Err(bad(format!(
                "it was written by a run with a different config:\n--- checkpoint\n{}--- run\n{}",
                saved.to_toml(),
                config.to_toml()
            )));
        }
        let mut t = Self::build(config.clone(), factory, header.env_steps)?;
        let record = ModuleRecord::from_bytes(Bytes::from_bytes_vec(parts.model))
            .map_err(|e| bad(format!("unreadable model: {e}")))?;
        t.model = t
            .model
            .clone()
            .try_load_record(record)
            .map_err(|e| bad(format!("model does not match the config: {e}")))?;
        t.optim = t
            .optim
            .clone()
            .from_bytes(Bytes::from_bytes_vec(parts.optimizer))
            .map_err(|e| bad(format!("unreadable optimizer state: {e}")))?;
        if let Some(eva) = &mut t.eva {
            let bytes = parts.eva.ok_or_else(|| bad("it holds no EVA-Gen learner state".into()))?;
            eva.restore(&bytes).map_err(|e| bad(format!("unreadable EVA-Gen learner state: {e}")))?;
        }
        t.refresh_fused();
        t.rng = header.rng;
        t.value_norm = header.value_norm;
        t.iteration = header.iteration;
        Ok(t)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn transpose_round_trips() {
        let src: Vec<f32> = (0..12).map(|v| v as f32).collect();
        let t = transpose(&src, 3, 2, 2);
        assert_eq!(&t[..4], &[0.0, 1.0, 4.0, 5.0]);
        assert_eq!(transpose(&t, 2, 3, 2), src);
    }
}
