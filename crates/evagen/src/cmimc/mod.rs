//! CMiMC as a MARL baseline (the `cmimc` recipe): Su et al., "What Makes Good Collaborative
//! Views? Contrastive Mutual Information Maximization for Multi-Agent Perception" (AAAI 2024;
//! code `77SWF/CMiMC`, `utils/MMI_DIM.py`, `utils/CoDetModule_DIM.py`), on MAPPO.
//!
//! The original is a collaborative 3D detector; the adaptation keeps its idea — a
//! collaborative view that preserves each individual view's information, by maximising a
//! contrastive MI estimate between post- and pre-collaboration features while minimising the
//! downstream loss:
//! - each agent's local view e_i = f(o_i), a message of it over EVA-Gen's [`Channel`] (same
//!   message width, bits per dimension under the same budget B, the same drops and corruption),
//!   and the collaborative view h_i fused from what i heard ([`views`]);
//! - the actor acts on [h_i, e_i, o_i, one-hot id] (`actor_obs`, as every other recipe's actor
//!   sees o_i; `false` drops it); the critic is MAPPO's;
//! - the loss (1 − α)·L_PPO + α·λ_MI·L_MI with α = 0.2, λ_MI = 100 and only the global JSD term,
//!   as the released configuration (`tools/det/Makefile`): L_MI is Deep InfoMax's JSD objective
//!   ([`crate::mi::jsd_loss`]) of a critic T(h_i, e_j) over the pairs (i, j ≠ i) of agents
//!   that heard each other, negatives e_j from the batch rolled by one;
//! - two Adam optimisers step together, the views' at PPO's learning rate (the detector's) and
//!   the MI critic's at `mi_lr` (`lr_MMI`).
//!
//! How L_PPO reaches the views: the actor inputs are computed while acting, so after each PPO
//! minibatch the trainer hands the loss's gradient with respect to them
//! ([`Extension::input_gradients`]); the views are recomputed for `batch` of the minibatch's
//! teams and trained on ⟨∂L_PPO/∂[h, e], [h, e]⟩ (scaled to the whole minibatch: an unbiased
//! estimate of the chain rule) plus the MI term on the same teams, then every actor input of
//! the rollout is recomputed with the updated views, so the next minibatch's policy loss sees
//! the features end-to-end training would (its behaviour log-probabilities stay those the
//! agents acted with).
//!
//! On the corridor (tests/learning.rs, its settings) the actor on [h_i, e_i, id] alone did not
//! learn on seed 2 (greedy SR 44% at 96k env steps, with or without the refresh, at λ_MI =
//! 100, 1 and 0.01; at α = 0 it solved in 11k): the MI term, however small, drowned the goal
//! flag for that seed. With o_i in the actor input every seed solves. Left out: the local
//! (per-pixel) MI term, whose weight is 0 in the released run; the PPO step of the actor's own
//! weights is not scaled by 1 − α (Adam's update is invariant to a constant scale).

mod views;

use burn::module::Module;
use burn::optim::{AdamConfig, GradientsParams, ModuleOptimizer};
use burn::tensor::{Device, Int, Tensor, TensorData};
use rand::SeedableRng;
use rand::seq::index::sample;
use serde::{Deserialize, Serialize};

pub use views::{Heard, Views};

use crate::checkpoint::{load_module, load_optimizer, module_bytes, optimizer_bytes, pack, unpack};
use crate::components::write_one_hot;
use crate::envs::{EnvRng, EnvSpec};
use crate::error::Error;
use crate::eva::channel::{Channel, Reception};
use crate::extension::Extension;
use crate::mi::{PairCritic, dv_bound, jsd_loss};
use crate::nn::{Init, NetConfig, host};
use crate::ppo::Rollout;

/// CMiMC's settings (defaults: the released run, `tools/det/Makefile`). The messages use the
/// `[eva]` table's channel keys (`msg_dim`, `msg_bits`, `bandwidth_bits`, `drop_prob`,
/// `noise_std`), so both methods communicate under one protocol.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct CmimcConfig {
    /// Width of the local and collaborative views.
    pub embed_dim: usize,
    /// α of (1 − α)·L_PPO + α·λ_MI·L_MI (`alpha`).
    pub alpha: f64,
    /// λ_MI (`weight_miloss`).
    pub mi_weight: f64,
    /// Adam learning rate of the MI critic (`lr_MMI`).
    pub mi_lr: f64,
    /// Teams (env steps) per PPO minibatch on which the views and the critic train.
    pub batch: usize,
    /// The actor also sees its raw observation, [h_i, e_i, o_i, id], as every other recipe's
    /// actor does (EVA-Gen's `belief+obs`); `false`: [h_i, e_i, id] alone.
    pub actor_obs: bool,
}

impl Default for CmimcConfig {
    fn default() -> Self {
        CmimcConfig { embed_dim: 32, alpha: 0.2, mi_weight: 100.0, mi_lr: 1e-4, batch: 256, actor_obs: true }
    }
}

impl CmimcConfig {
    /// Checks every range; the error names the key.
    pub fn validate(&self) -> Result<(), Error> {
        let bad = |key: &str, value: String, reason: &str| Error::InvalidValue {
            key: key.into(),
            value,
            reason: reason.into(),
        };
        if self.embed_dim == 0 {
            return Err(bad("cmimc.embed_dim", "0".into(), "must be at least 1"));
        }
        if self.batch < 2 {
            return Err(bad(
                "cmimc.batch",
                self.batch.to_string(),
                "must be at least 2 (negatives are other teams)",
            ));
        }
        if !(0.0..=1.0).contains(&self.alpha) {
            return Err(bad("cmimc.alpha", self.alpha.to_string(), "must be in [0, 1]"));
        }
        if !(self.mi_weight >= 0.0 && self.mi_weight.is_finite()) {
            return Err(bad("cmimc.mi_weight", self.mi_weight.to_string(), "must be a non-negative number"));
        }
        if !(self.mi_lr > 0.0 && self.mi_lr.is_finite()) {
            return Err(bad("cmimc.mi_lr", self.mi_lr.to_string(), "must be a positive number"));
        }
        Ok(())
    }
}

/// Rows per forward pass when the rollout's inputs are refreshed.
const REFRESH_ROWS: usize = 4096;

/// What one rollout's samples heard (sample k is receiver k mod N of team ⌊k/N⌋).
#[derive(Default)]
struct Record {
    obs: Vec<f32>,
    received: Vec<f32>,
    noise: Vec<f32>,
}

/// The iteration's means of the MI term.
#[derive(Default)]
struct Tally {
    jsd: f64,
    dv: f64,
    steps: u32,
}

/// CMiMC's extension of MAPPO (see the module docs).
pub struct Cmimc {
    c: CmimcConfig,
    views: Views,
    critic: PairCritic,
    views_optim: ModuleOptimizer,
    critic_optim: ModuleOptimizer,
    views_lr: f64,
    channel: Channel,
    n: usize,
    obs_dim: usize,
    msg_dim: usize,
    device: Device,
    train_device: Device,
    rng: EnvRng,
    record: Record,
    tally: Tally,
}

impl Cmimc {
    /// CMiMC for the agents of `spec`, messages of `msg_dim` dims × `bits` bits over
    /// `channel`, views of the run's network shape `net`, the views trained at `views_lr`,
    /// rollouts of `samples` samples; `seed` seeds its minibatch draws.
    #[allow(clippy::too_many_arguments)]
    pub fn new(
        init: &mut Init<'_>,
        spec: &EnvSpec,
        c: &CmimcConfig,
        net: &NetConfig,
        channel: Channel,
        msg_dim: usize,
        bits: u32,
        views_lr: f64,
        samples: usize,
        seed: u64,
        device: &Device,
        train_device: &Device,
    ) -> Result<Cmimc, Error> {
        c.validate()?;
        let n = spec.n_agents;
        let views = Views::new(init, n, spec.obs_dim, c.embed_dim, msg_dim, bits, net);
        let critic = PairCritic::new(init, c.embed_dim, c.embed_dim, net);
        Ok(Cmimc {
            c: c.clone(),
            views,
            critic,
            views_optim: AdamConfig::new().init(),
            critic_optim: AdamConfig::new().init(),
            views_lr,
            channel,
            n,
            obs_dim: spec.obs_dim,
            msg_dim,
            device: device.clone(),
            train_device: train_device.clone(),
            rng: EnvRng::seed_from_u64(seed),
            record: Record {
                obs: vec![0.0; samples * spec.obs_dim],
                received: vec![0.0; samples * n],
                noise: vec![0.0; samples * n * msg_dim],
            },
            tally: Tally::default(),
        })
    }

    /// The actor input width of `c` for `spec`'s agents: [h_i, e_i, (o_i,) one-hot id].
    pub fn actor_dim(c: &CmimcConfig, spec: &EnvSpec) -> usize {
        2 * c.embed_dim + if c.actor_obs { spec.obs_dim } else { 0 } + spec.n_agents
    }

    /// Rewrites the views in every actor input of `rollout` with the current networks (what
    /// end-to-end training would feed the actor at the next minibatch).
    fn refresh_inputs(&self, rollout: &mut Rollout) {
        let (n, od, md, d) = (self.n, self.obs_dim, self.msg_dim, self.c.embed_dim);
        let width = rollout.dims.actor_in;
        let views = self.views.valid();
        let rec = &self.record;
        let samples = rollout.dims.samples();
        let per_pass = (REFRESH_ROWS / n).max(1) * n;
        for start in (0..samples).step_by(per_pass) {
            let end = (start + per_pass).min(samples);
            let heard = Heard {
                obs: &rec.obs[start * od..end * od],
                received: &rec.received[start * n..end * n],
                noise: &rec.noise[start * n * md..end * n * md],
            };
            let (e, h) = views.forward(&heard, &self.device);
            let (e, h) = (host(e), host(h));
            for (r, k) in (start..end).enumerate() {
                let row = &mut rollout.actor_in[k * width..(k + 1) * width];
                row[..d].copy_from_slice(&h[r * d..(r + 1) * d]);
                row[d..2 * d].copy_from_slice(&e[r * d..(r + 1) * d]);
            }
        }
    }

    /// The teams' positive and negative pairs for the MI term: (receiver row, sender row) for
    /// every j ≠ i that i heard, the negative's sender from the next team (rolled by one).
    fn pairs(&self, received: &[f32], teams: usize) -> (Vec<i64>, Vec<i64>, Vec<i64>) {
        let n = self.n;
        let (mut h, mut pos, mut neg) = (Vec::new(), Vec::new(), Vec::new());
        for r in 0..teams * n {
            let t = r / n;
            for j in (0..n).filter(|&j| j != r % n && received[r * n + j] > 0.0) {
                h.push(r as i64);
                pos.push((t * n + j) as i64);
                neg.push(((t + 1) % teams * n + j) as i64);
            }
        }
        (h, pos, neg)
    }
}

impl Extension for Cmimc {
    fn actor_dim(&self) -> usize {
        2 * self.c.embed_dim + if self.c.actor_obs { self.obs_dim } else { 0 } + self.n
    }

    fn perceive(
        &mut self,
        obs: &[f32],
        _state: &[f32],
        out: &mut [f32],
        record: Option<usize>,
        rng: &mut EnvRng,
    ) {
        let (n, md, od) = (self.n, self.msg_dim, self.obs_dim);
        let rows = obs.len() / od;
        let mut received = vec![0.0; rows * n];
        let mut noise = vec![0.0; rows * n * md];
        let mut r = Reception::new(n, md);
        for t in 0..rows / n {
            self.channel.transmit(rng, &mut r);
            for (dst, &m) in received[t * n * n..(t + 1) * n * n].iter_mut().zip(&r.mix) {
                *dst = if m > 0.0 { 1.0 } else { 0.0 };
            }
            noise[t * n * n * md..(t + 1) * n * n * md].copy_from_slice(&r.pair_noise);
        }
        let heard = Heard { obs, received: &received, noise: &noise };
        let (e, h) = self.views.valid().forward(&heard, &self.device);
        let (e, h) = (host(e), host(h));
        let d = self.c.embed_dim;
        for (k, row) in out.chunks_exact_mut(Extension::actor_dim(self)).enumerate() {
            row[..d].copy_from_slice(&h[k * d..(k + 1) * d]);
            row[d..2 * d].copy_from_slice(&e[k * d..(k + 1) * d]);
            let rest = &mut row[2 * d..];
            if self.c.actor_obs {
                rest[..od].copy_from_slice(&obs[k * od..(k + 1) * od]);
            }
            let id = rest.len() - n;
            write_one_hot(k % n, &mut rest[id..]);
        }
        if let Some(s0) = record {
            let rec = &mut self.record;
            rec.obs[s0 * od..(s0 + rows) * od].copy_from_slice(obs);
            rec.received[s0 * n..(s0 + rows) * n].copy_from_slice(&received);
            rec.noise[s0 * n * md..(s0 + rows) * n * md].copy_from_slice(&noise);
        }
    }

    fn wants_input_gradients(&self) -> bool {
        true
    }

    fn input_gradients(
        &mut self,
        samples: &[usize],
        d_input: &[f32],
        rollout: &mut Rollout,
    ) -> Result<(), Error> {
        let (n, od, md, d) = (self.n, self.obs_dim, self.msg_dim, self.c.embed_dim);
        let width = d_input.len() / samples.len().max(1);
        let mut teams: Vec<usize> = samples.iter().map(|k| k / n).collect();
        teams.sort_unstable();
        teams.dedup();
        if teams.len() < 2 {
            return Ok(());
        }
        let chosen: Vec<usize> = if teams.len() > self.c.batch {
            let mut picks: Vec<usize> = sample(&mut self.rng, teams.len(), self.c.batch).into_vec();
            picks.sort_unstable();
            picks.into_iter().map(|p| teams[p]).collect()
        } else {
            teams.clone()
        };
        let scale = teams.len() as f32 / chosen.len() as f32;
        let rows = chosen.len() * n;
        let (mut obs, mut received, mut noise) =
            (Vec::with_capacity(rows * od), Vec::with_capacity(rows * n), Vec::with_capacity(rows * n * md));
        let rec = &self.record;
        for &t in &chosen {
            let k = t * n;
            obs.extend_from_slice(&rec.obs[k * od..(k + n) * od]);
            received.extend_from_slice(&rec.received[k * n..(k + n) * n]);
            noise.extend_from_slice(&rec.noise[k * n * md..(k + n) * n * md]);
        }
        let mut grad = vec![0.0f32; rows * 2 * d];
        for (r, &k) in samples.iter().enumerate() {
            if let Ok(slot) = chosen.binary_search(&(k / n)) {
                let row = slot * n + k % n;
                let src = &d_input[r * width..r * width + 2 * d];
                grad[row * 2 * d..(row + 1) * 2 * d].iter_mut().zip(src).for_each(|(g, s)| *g += s * scale);
            }
        }
        let device = &self.train_device;
        let heard = Heard { obs: &obs, received: &received, noise: &noise };
        let (e, h) = self.views.forward(&heard, device);
        let features = Tensor::cat(vec![h.clone(), e.clone()], 1);
        let grad = Tensor::<2>::from_data(TensorData::new(grad, [rows, 2 * d]), device);
        let alpha = self.c.alpha as f32;
        let mut loss = (features * grad).sum() * (1.0 - alpha);
        let (hi, pos, neg) = self.pairs(&received, chosen.len());
        if !hi.is_empty() {
            let index = |v: Vec<i64>| {
                let len = v.len();
                Tensor::<1, Int>::from_data(TensorData::new(v, [len]), device)
            };
            let h_pairs = h.select(0, index(hi));
            let t_pos = self.critic.score(h_pairs.clone(), e.clone().select(0, index(pos)));
            let t_neg = self.critic.score(h_pairs, e.select(0, index(neg)));
            let (p, q) = (host(t_pos.clone().detach()), host(t_neg.clone().detach()));
            let jsd = jsd_loss(t_pos, t_neg);
            self.tally.jsd += f64::from(host(jsd.clone().detach())[0]);
            self.tally.dv += f64::from(dv_bound(&p, &q));
            self.tally.steps += 1;
            loss = loss + jsd * (alpha * self.c.mi_weight as f32);
        }
        let mut grads = loss.backward();
        let views = GradientsParams::from_module(&mut grads, &self.views);
        self.views = self.views_optim.step(self.views_lr, self.views.clone(), views);
        let critic = GradientsParams::from_module(&mut grads, &self.critic);
        self.critic = self.critic_optim.step(self.c.mi_lr, self.critic.clone(), critic);
        self.refresh_inputs(rollout);
        Ok(())
    }

    fn columns(&self) -> &'static [&'static str] {
        &["mi/jsd_loss", "mi/dv_estimate"]
    }

    fn column_values(&mut self) -> Vec<Option<f32>> {
        let t = std::mem::take(&mut self.tally);
        let mean = |x: f64| (t.steps > 0).then(|| (x / f64::from(t.steps)) as f32);
        vec![mean(t.jsd), mean(t.dv)]
    }

    fn state(&self) -> Result<Option<Vec<u8>>, String> {
        let sections = [
            serde_json::to_vec(&self.rng).map_err(|e| e.to_string())?,
            module_bytes(&self.views)?,
            optimizer_bytes(&self.views_optim)?,
            module_bytes(&self.critic)?,
            optimizer_bytes(&self.critic_optim)?,
        ];
        Ok(Some(pack(&sections.each_ref().map(|s| &s[..]))))
    }

    fn restore(&mut self, bytes: Option<&[u8]>) -> Result<(), String> {
        let bytes = bytes.ok_or("it holds no CMiMC state")?;
        let [rng, views, views_optim, critic, critic_optim] = unpack(bytes)?[..] else {
            return Err("expected 5 sections (a checkpoint of this build's CMiMC)".into());
        };
        self.rng = serde_json::from_slice(rng).map_err(|e| format!("random stream: {e}"))?;
        self.views = load_module(&self.views, views, "views")?;
        self.views_optim = load_optimizer(&self.views_optim, views_optim, "views optimizer")?;
        self.critic = load_module(&self.critic, critic, "MI critic")?;
        self.critic_optim = load_optimizer(&self.critic_optim, critic_optim, "MI critic optimizer")?;
        Ok(())
    }
}
