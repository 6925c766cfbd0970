//! ExplabOff as a MARL baseline (the `explaboff` recipe): Ren, Hu, Niu & Yao, "ExplabOff:
//! Towards Explorative and Collaborative Task Offloading via Mutual Information-Enhanced MARL"
//! (INFOCOM 2025; code `huzheyuan740/ExplabOff`, `algorithms/mec_maxminMADDPG.py`,
//! `run_mec_offloading_alg.py`), on MAPPO.
//!
//! The idea: the MI I(s; a) between the global state and the joint action, H(a) − H(a|s)
//! (explorative joint actions that are predictable from the state), is strengthened on
//! superior experience and weakened on inferior experience, as an additive reward in
//! centralised training. Kept from the official code:
//! - finished episodes split into a good and a bad buffer by return ([`split`]);
//! - a lower bound trained on the good buffer only: a critic T(s, a) trained with the JSD
//!   objective (`NEW_MINE`), its per-sample JSD estimate the bonus term ([`crate::mi`]);
//! - a CLUB upper bound with a Gaussian q(a|s) trained by likelihood on the bad buffer;
//! - the bonus α·I_lower(s_t, a_t) − β·I_upper(s_t, a_t), α = 3.5 (`max_adv_c`), β = 1
//!   (`min_adv_c`), Adam lr 1e-4 for both estimators, which start training (and the bonus
//!   starts) once the good buffer holds 500 samples; buffers of 1000 samples, a floor over the
//!   last 1000 episode returns.
//!
//! Adapted: the backbone is MAPPO, not MADDPG, so the bonus is added to every agent's reward
//! before GAE instead of inside a TD target (`uavmec.md` §10.2); the joint action is the
//! concatenation of the agents' one-hot actions; the critic is an MLP on [s, a] of the run's
//! network shape with in-batch negatives rolled by one instead of NEW_MINE's 32-wide dot-product
//! embeddings; `updates` estimator steps per iteration instead of one per 100 env steps. No
//! messages: the agents act on their observations and ids as MAPPO's.
//!
//! The lower-bound term of a sample is ExplabOff's per-sample JSD estimate ([`jsd_terms`]:
//! `fenchel_dual_loss`'s E_pos − E_neg, at most 2·log 2), the upper-bound term CLUB's per-sample
//! log-ratio, as in `train_actor_with_mine`'s target. Measured on the corridor
//! (tests/learning.rs's settings): seeds 0–7 reach greedy SR ≥ 0.9 three evaluations in a row
//! within 32k env steps on 7 of 8 at the defaults, 6 of 8 with the bonus from 64 good samples
//! (MAPPO 5 of 8). Read as a per-sample Donsker–Varadhan term (T − log mean e^T, unbounded
//! below) the same bonus solved 2 of 8: it punished every pair unlike the good buffer's.

pub mod split;

use burn::module::Module;
use burn::optim::{AdamConfig, GradientsParams, ModuleOptimizer};
use burn::tensor::{Device, Tensor, TensorData};
use rand::{Rng, SeedableRng};
use serde::{Deserialize, Serialize};

use split::{Sample, Split};

use crate::checkpoint::{load_module, load_optimizer, module_bytes, optimizer_bytes, pack, unpack};
use crate::envs::{EnvRng, EnvSpec};
use crate::error::Error;
use crate::extension::{Extension, Observation};
use crate::mi::{Club, PairCritic, jsd_loss, jsd_terms};
use crate::nn::{Init, NetConfig, host};
use crate::ppo::Rollout;

/// ExplabOff's settings (defaults: the official run's README command and code).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ExplabOffConfig {
    /// Weight α of the lower bound on superior experience (`max_adv_c`).
    pub alpha: f64,
    /// Weight β of the upper bound on inferior experience (`min_adv_c`).
    pub beta: f64,
    /// Good-buffer samples before the estimators (and the bonus) start.
    pub start: usize,
    /// Samples each buffer holds.
    pub capacity: usize,
    /// Episodes of the moving-mean floor.
    pub window: usize,
    /// Estimator gradient steps per iteration (each estimator).
    pub updates: usize,
    /// Rows per estimator step.
    pub batch: usize,
    /// Adam learning rate of both estimators.
    pub lr: f64,
}

impl Default for ExplabOffConfig {
    fn default() -> Self {
        ExplabOffConfig {
            alpha: 3.5,
            beta: 1.0,
            start: 500,
            capacity: 1000,
            window: 1000,
            updates: 8,
            batch: 256,
            lr: 1e-4,
        }
    }
}

impl ExplabOffConfig {
    /// Checks every range; the error names the key.
    pub fn validate(&self) -> Result<(), Error> {
        let bad = |key: &str, value: String, reason: &str| Error::InvalidValue {
            key: format!("explaboff.{key}"),
            value,
            reason: reason.into(),
        };
        for (key, v) in [("alpha", self.alpha), ("beta", self.beta)] {
            if !(v >= 0.0 && v.is_finite()) {
                return Err(bad(key, v.to_string(), "must be a non-negative number"));
            }
        }
        if !(self.lr > 0.0 && self.lr.is_finite()) {
            return Err(bad("lr", self.lr.to_string(), "must be a positive number"));
        }
        for (key, v, lo) in [
            ("capacity", self.capacity, 2),
            ("window", self.window, 1),
            ("updates", self.updates, 1),
            ("batch", self.batch, 2),
        ] {
            if v < lo {
                return Err(bad(key, v.to_string(), &format!("must be at least {lo}")));
            }
        }
        if self.start > self.capacity {
            return Err(bad(
                "start",
                self.start.to_string(),
                &format!("must be at most capacity = {}", self.capacity),
            ));
        }
        Ok(())
    }
}

/// An episode still running in one training env.
#[derive(Debug, Clone, Default, Serialize, Deserialize)]
struct Running {
    ret: f32,
    steps: Vec<(Vec<f32>, Vec<u32>)>,
}

/// The iteration's means (`train.csv`'s `mi/` columns).
#[derive(Debug, Clone, Copy, Default)]
struct Means {
    lower: f32,
    upper: f32,
    bonus: f32,
}

/// ExplabOff's estimators, buffers and bonus (see the module docs).
pub struct ExplabOff {
    c: ExplabOffConfig,
    observation: Observation,
    lower: PairCritic,
    upper: Club,
    lower_optim: ModuleOptimizer,
    upper_optim: ModuleOptimizer,
    n: usize,
    n_actions: usize,
    state_dim: usize,
    /// The rollout's global states `[T × E × state_dim]`.
    states: Vec<f32>,
    running: Vec<Running>,
    split: Split,
    rng: EnvRng,
    device: Device,
    train_device: Device,
    means: Option<Means>,
}

impl ExplabOff {
    /// ExplabOff for `envs` envs of `spec` and rollouts of `steps` steps, estimators of the
    /// run's network shape `net`; `seed` seeds its buffer draws.
    #[allow(clippy::too_many_arguments)]
    pub fn new(
        init: &mut Init<'_>,
        spec: &EnvSpec,
        c: &ExplabOffConfig,
        net: &NetConfig,
        envs: usize,
        steps: usize,
        seed: u64,
        device: &Device,
        train_device: &Device,
    ) -> Result<ExplabOff, Error> {
        c.validate()?;
        let joint = spec.n_agents * spec.n_actions;
        Ok(ExplabOff {
            c: c.clone(),
            observation: Observation::new(spec),
            lower: PairCritic::new(init, spec.state_dim, joint, net),
            upper: Club::new(init, spec.state_dim, joint, net),
            lower_optim: AdamConfig::new().init(),
            upper_optim: AdamConfig::new().init(),
            n: spec.n_agents,
            n_actions: spec.n_actions,
            state_dim: spec.state_dim,
            states: vec![0.0; steps * envs * spec.state_dim],
            running: vec![Running::default(); envs],
            split: Split::new(c.capacity, c.window),
            rng: EnvRng::seed_from_u64(seed),
            device: device.clone(),
            train_device: train_device.clone(),
            means: None,
        })
    }

    /// States `[B × state_dim]` and one-hot joint actions `[B × N·A]` of `samples` on `device`.
    fn tensors<'a>(
        &self,
        samples: impl Iterator<Item = (&'a [f32], &'a [u32])>,
        device: &Device,
    ) -> (Tensor<2>, Tensor<2>) {
        let (mut s, mut a) = (Vec::new(), Vec::new());
        let joint = self.n * self.n_actions;
        for (state, actions) in samples {
            s.extend_from_slice(state);
            let start = a.len();
            a.resize(start + joint, 0.0);
            for (i, &act) in actions.iter().enumerate() {
                a[start + i * self.n_actions + act as usize] = 1.0;
            }
        }
        let rows = s.len() / self.state_dim;
        (
            Tensor::from_data(TensorData::new(s, [rows, self.state_dim]), device),
            Tensor::from_data(TensorData::new(a, [rows, joint]), device),
        )
    }

    /// `batch` samples drawn with replacement from `from`.
    fn draw<'a>(&mut self, from: &'a [Sample]) -> Vec<&'a Sample> {
        (0..self.c.batch).map(|_| &from[self.rng.random_range(0..from.len())]).collect()
    }

    /// One JSD step of the lower bound on the good buffer and one likelihood step of CLUB on
    /// the bad buffer (when it holds two samples).
    fn train_estimators(&mut self) {
        let good = std::mem::take(&mut self.split.good);
        let batch = self.draw(&good);
        let (s, a) = self.tensors(batch.iter().map(|x| (&x.state[..], &x.actions[..])), &self.train_device);
        let (pos, neg) = self.lower.scores(s, a);
        let grads = GradientsParams::from_grads(jsd_loss(pos, neg).backward(), &self.lower);
        self.lower = self.lower_optim.step(self.c.lr, self.lower.clone(), grads);
        self.split.good = good;
        if self.split.bad.len() >= 2 {
            let mut bad = std::mem::take(&mut self.split.bad);
            let batch = self.draw(bad.make_contiguous());
            let (s, a) =
                self.tensors(batch.iter().map(|x| (&x.state[..], &x.actions[..])), &self.train_device);
            let grads = GradientsParams::from_grads(self.upper.nll(s, a).backward(), &self.upper);
            self.upper = self.upper_optim.step(self.c.lr, self.upper.clone(), grads);
            self.split.bad = bad;
        }
    }

    /// Files the rollout's finished episodes: steps `[T × E]` with their team rewards.
    fn collect(&mut self, rollout: &Rollout) {
        let d = rollout.dims;
        let sd = self.state_dim;
        for t in 0..d.steps {
            for e in 0..d.envs {
                let k = t * d.envs + e;
                let run = &mut self.running[e];
                if rollout.starts[k] {
                    // A fresh episode: anything still running was cut off (envs rebuilt).
                    *run = Running::default();
                }
                let actions = (0..d.agents).map(|i| rollout.actions[k * d.agents + i] as u32).collect();
                run.steps.push((self.states[k * sd..(k + 1) * sd].to_vec(), actions));
                run.ret += rollout.rewards[k * d.agents];
                if rollout.terminated[k] || rollout.truncated[k] {
                    let done = std::mem::take(run);
                    self.split.file(done.ret, done.steps);
                }
            }
        }
    }
}

impl Extension for ExplabOff {
    fn actor_dim(&self) -> usize {
        self.observation.actor_dim()
    }

    fn perceive(
        &mut self,
        obs: &[f32],
        state: &[f32],
        out: &mut [f32],
        record: Option<usize>,
        rng: &mut EnvRng,
    ) {
        self.observation.perceive(obs, state, out, record, rng);
        if let Some(s0) = record {
            let sd = self.state_dim;
            let envs = state.len() / sd;
            let t = s0 / (envs * self.n);
            self.states[t * envs * sd..(t + 1) * envs * sd].copy_from_slice(state);
        }
    }

    fn before_advantages(&mut self, rollout: &mut Rollout) -> Result<(), Error> {
        self.collect(rollout);
        self.means = None;
        if self.split.good.len() < self.c.start {
            return Ok(());
        }
        for _ in 0..self.c.updates {
            self.train_estimators();
        }
        let d = rollout.dims;
        let sd = self.state_dim;
        let actions: Vec<u32> = rollout.actions.iter().map(|&a| a as u32).collect();
        let samples = (0..d.steps * d.envs)
            .map(|k| (&self.states[k * sd..(k + 1) * sd], &actions[k * d.agents..(k + 1) * d.agents]));
        let (s, a) = self.tensors(samples, &self.device);
        let (pos, neg) = self.lower.valid().scores(s.clone(), a.clone());
        let lower = jsd_terms(&host(pos), &host(neg));
        let upper = host(self.upper.valid().terms(s, a));
        let (alpha, beta) = (self.c.alpha as f32, self.c.beta as f32);
        let mut sum = Means::default();
        for (k, (lo, up)) in lower.iter().zip(&upper).enumerate() {
            let bonus = alpha * lo - beta * up;
            if !bonus.is_finite() {
                return Err(Error::InvalidInput {
                    what: "ExplabOff's MI bonus",
                    reason: format!("{bonus} at sample {k} (lower {lo}, upper {up})"),
                });
            }
            rollout.rewards[k * d.agents..(k + 1) * d.agents].iter_mut().for_each(|r| *r += bonus);
            sum.lower += lo;
            sum.upper += up;
            sum.bonus += bonus;
        }
        let count = lower.len() as f32;
        self.means =
            Some(Means { lower: sum.lower / count, upper: sum.upper / count, bonus: sum.bonus / count });
        Ok(())
    }

    fn columns(&self) -> &'static [&'static str] {
        &["mi/lower", "mi/upper", "mi/bonus", "mi/good_samples"]
    }

    fn column_values(&mut self) -> Vec<Option<f32>> {
        let m = self.means;
        vec![m.map(|m| m.lower), m.map(|m| m.upper), m.map(|m| m.bonus), Some(self.split.good.len() as f32)]
    }

    fn state(&self) -> Result<Option<Vec<u8>>, String> {
        let sections = [
            serde_json::to_vec(&self.rng).map_err(|e| e.to_string())?,
            module_bytes(&self.lower)?,
            optimizer_bytes(&self.lower_optim)?,
            module_bytes(&self.upper)?,
            optimizer_bytes(&self.upper_optim)?,
            serde_json::to_vec(&self.split).map_err(|e| e.to_string())?,
            serde_json::to_vec(&self.running).map_err(|e| e.to_string())?,
        ];
        Ok(Some(pack(&sections.each_ref().map(|s| &s[..]))))
    }

    fn restore(&mut self, bytes: Option<&[u8]>) -> Result<(), String> {
        let bytes = bytes.ok_or("it holds no ExplabOff state")?;
        let [rng, lower, lower_optim, upper, upper_optim, split, running] = unpack(bytes)?[..] else {
            return Err("expected 7 sections (a checkpoint of this build's ExplabOff)".into());
        };
        self.rng = serde_json::from_slice(rng).map_err(|e| format!("random stream: {e}"))?;
        self.lower = load_module(&self.lower, lower, "lower bound")?;
        self.lower_optim = load_optimizer(&self.lower_optim, lower_optim, "lower-bound optimizer")?;
        self.upper = load_module(&self.upper, upper, "CLUB")?;
        self.upper_optim = load_optimizer(&self.upper_optim, upper_optim, "CLUB optimizer")?;
        self.split = serde_json::from_slice(split).map_err(|e| format!("good/bad buffers: {e}"))?;
        let running: Vec<Running> =
            serde_json::from_slice(running).map_err(|e| format!("running episodes: {e}"))?;
        if running.len() != self.running.len() {
            return Err(format!(
                "{} running episodes, this config has {} envs",
                running.len(),
                self.running.len()
            ));
        }
        self.running = running;
        Ok(())
    }
}
