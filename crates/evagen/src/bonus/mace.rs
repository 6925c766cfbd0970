//! [`Mace`]: MACE's intrinsic reward (Jiang, Ding & Lu, AAAI 2024) for any recipe — novelty
//! sharing (Eq. 4–5) plus the hindsight term (Eq. 10), computed after each rollout exactly as
//! the official code (`SigmaBM/MACE`, `runner/base.py::compute`, `utils/buffer.py`,
//! `algo/r_mappo/r_mappo.py::cal_hdd_advantage`) does, in float32 and in its operation order:
//!
//! 1. visit counts N_i (the agent's own cell, summed over all envs, from the start of
//!    training; +1 at every reset and after every step, a done step's final cell included),
//!    with each env's last observation's own visit left out, and u = max(N, 1)^(−p);
//! 2. each agent's novelty discretised into quantile bins ([`NoveltyBins`]);
//! 3. others' discounted future novelty z_j[t] = Σ_k γ^k u_j[t+1+k], cut at episode ends and at
//!    the rollout's end, on u (z) and on the discretised u (z_h, for the tables);
//! 4. one count table p(a | o, z_j) per ordered pair (i, j) over a window of rollouts, updated
//!    with this rollout before it is queried;
//! 5. w = −ln(π(a|o)/p(a|o,z) + 10⁻⁶) and the hindsight bonus Σ_{j≠i} w·z_j;
//! 6. r += self·u_i[t+1]·m + other·(Σ_j u_j − u_i)[t+1]·m + ir·Σ_{j≠i} w·z_j, m = 0 where the
//!    episode ended at t.
//!
//! Keys: an env's exact cells and observed flags ([`CountKey`]) where it has them (GridWorld),
//! else a [`SimHash`] of the observation (combat). Not modelled: MACE's active masks (dead
//! agents count and earn like live ones).

use rand::SeedableRng;
use serde::{Deserialize, Serialize};

use super::counter::Counter;
use super::hindsight::{HindsightTable, NoveltyBins, TableState, obs_key, z_bin};
use super::simhash::SimHash;
use super::{KeySource, MaceConfig};
use crate::envs::{CountKey, EnvRng, EnvSpec, VecEnv};
use crate::error::Error;

/// Per-step means of one rollout's rewards (per agent and step), for `train.csv`.
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize)]
pub struct BonusStats {
    /// The env's reward.
    pub extrinsic: f32,
    /// The novelty-sharing term.
    pub novelty: f32,
    /// The hindsight term.
    pub hindsight: f32,
    /// Distinct keys counted so far, summed over agents.
    pub keys_seen: f32,
}

/// Every intermediate of the last rollout's bonus (for logging and for checks against the
/// official code). Per-agent fields are `[(T+1) × E × N]` (observation-indexed) or
/// `[T × E × N]` (action-indexed); per-pair ones `[pairs × T × E]`, pair (i, j≠i) at
/// [`Mace::pair`].
#[derive(Debug, Clone, Default)]
pub struct Terms {
    /// Visit counts used (each env's last observation without its own visit).
    pub count: Vec<u32>,
    /// Local novelty u.
    pub novelty: Vec<f32>,
    /// Discretised novelty.
    pub discretised: Vec<f32>,
    /// Discounted future novelty z of agent j (indexed by j).
    pub z: Vec<f32>,
    /// The same on the discretised novelty.
    pub z_h: Vec<f32>,
    /// p(a_i | o_i, z_j).
    pub p: Vec<f32>,
    /// −ln(π/p + 10⁻⁶).
    pub weight: Vec<f32>,
    /// Σ_{j≠i} weight·z_j, `[T × E × N]`.
    pub hindsight: Vec<f32>,
    /// The novelty-sharing reward, `[T × E × N]`.
    pub r_novelty: Vec<f32>,
    /// The hindsight reward `ir · hindsight`, `[T × E × N]`.
    pub r_hindsight: Vec<f32>,
}

/// What a checkpoint holds of [`Mace`].
#[derive(Debug, Serialize, Deserialize)]
struct State {
    visits: Vec<Vec<(u64, u32)>>,
    bins: Vec<NoveltyBins>,
    tables: Vec<TableState>,
}

/// MACE's bonus over a run's rollouts (see the module docs).
#[derive(Debug)]
pub struct Mace {
    config: MaceConfig,
    gamma: f32,
    agents: usize,
    envs: usize,
    steps: usize,
    /// `None`: the env's own cells.
    hash: Option<SimHash>,
    obs_dim: usize,
    /// Per agent: visits by cell.
    visits: Vec<Counter>,
    bins: Vec<NoveltyBins>,
    tables: Vec<HindsightTable>,
    /// The keys of every observation of the rollout, `[(T+1) × E × N]`.
    keys: Vec<CountKey>,
    /// The envs were (re)built since the last rollout: their first observations are visits.
    count_resets: bool,
    terms: Terms,
    scratch: StepScratch,
}

/// Reused per-step buffers of [`Mace::after_step`].
#[derive(Debug, Default)]
struct StepScratch {
    keys: Vec<CountKey>,
    finals: Vec<CountKey>,
    done: Vec<bool>,
}

impl Mace {
    /// The bonus for rollouts of `steps` steps in `envs` envs of `spec`, discounting z by
    /// `gamma` (PPO's γ, as MACE). `env_has_cells`: whether the env reports [`CountKey`]s;
    /// `seed` draws the SimHash planes.
    pub fn new(
        config: &MaceConfig,
        spec: &EnvSpec,
        envs: usize,
        steps: usize,
        gamma: f32,
        env_has_cells: bool,
        seed: u64,
    ) -> Result<Mace, Error> {
        config.validate()?;
        if spec.n_actions > 256 {
            return Err(Error::InvalidInput {
                what: "MACE bonus",
                reason: format!(
                    "its table keys hold up to 256 actions; {} has {}",
                    spec.name, spec.n_actions
                ),
            });
        }
        let hash = match (config.keys, env_has_cells) {
            (KeySource::Cells, false) => {
                return Err(Error::InvalidValue {
                    key: "mace.keys".into(),
                    value: "cells".into(),
                    reason: format!("{} has no discrete cells; use \"simhash\" or \"auto\"", spec.name),
                });
            }
            (KeySource::Cells, true) | (KeySource::Auto, true) => None,
            (KeySource::Auto, false) | (KeySource::Simhash, _) => {
                Some(SimHash::new(config.simhash_bits, spec.obs_dim, &mut EnvRng::seed_from_u64(seed)))
            }
        };
        let n = spec.n_agents;
        Ok(Mace {
            gamma,
            agents: n,
            envs,
            steps,
            hash,
            obs_dim: spec.obs_dim,
            visits: vec![Counter::default(); n],
            bins: vec![NoveltyBins::new(config.novelty_bins, config.bin_momentum); n],
            tables: (0..n * (n - 1)).map(|_| HindsightTable::new(config.window)).collect(),
            keys: vec![CountKey::default(); (steps + 1) * envs * n],
            count_resets: true,
            terms: Terms::default(),
            scratch: StepScratch::default(),
            config: config.clone(),
        })
    }

    /// Index of the ordered pair (i, j), j ≠ i, in the per-pair fields.
    pub fn pair(&self, i: usize, j: usize) -> usize {
        i * (self.agents - 1) + j - usize::from(j > i)
    }

    /// The last rollout's intermediates.
    pub fn terms(&self) -> &Terms {
        &self.terms
    }

    /// Agent `i`'s visit count of `cell` so far.
    pub fn visits(&self, i: usize, cell: u32) -> u32 {
        self.visits[i].get(u64::from(cell))
    }

    /// The novelty bins of agent `j`.
    pub fn bins(&self, j: usize) -> &NoveltyBins {
        &self.bins[j]
    }

    /// The count table of pair (i, j).
    pub fn table(&self, i: usize, j: usize) -> &HindsightTable {
        &self.tables[self.pair(i, j)]
    }

    /// The envs continue where they were (a checkpoint's env replay): their current
    /// observations were counted already.
    pub fn envs_continue(&mut self) {
        self.count_resets = false;
    }

    /// The training envs were rebuilt and reset: the next rollout's first observations are
    /// visits to count.
    pub fn envs_reset(&mut self) {
        self.count_resets = true;
    }

    /// Before a rollout's first step, from the envs' current observations.
    pub fn begin_rollout(&mut self, venv: &VecEnv) {
        let keys = self.keys_of(venv);
        self.begin(&keys);
    }

    /// After step `t` of the rollout. Reuses its scratch buffers: no allocation per step.
    pub fn after_step(&mut self, t: usize, venv: &VecEnv) {
        let mut scratch = std::mem::take(&mut self.scratch);
        scratch.done.clear();
        scratch.done.extend(venv.terminated().iter().zip(venv.truncated()).map(|(a, b)| a | b));
        match (&self.hash, venv.count_keys(), venv.final_count_keys()) {
            (None, Some(keys), Some(finals)) => self.step(t, keys, finals, &scratch.done),
            _ => {
                self.hash_into(venv.obs(), &mut scratch.keys);
                self.hash_into(venv.final_obs(), &mut scratch.finals);
                self.step(t, &scratch.keys, &scratch.finals, &scratch.done);
            }
        }
        self.scratch = scratch;
    }

    /// The env's keys for the observations to act on, or their SimHash codes.
    fn keys_of(&self, venv: &VecEnv) -> Vec<CountKey> {
        match (&self.hash, venv.count_keys()) {
            (None, Some(keys)) => keys.to_vec(),
            _ => {
                let mut keys = Vec::new();
                self.hash_into(venv.obs(), &mut keys);
                keys
            }
        }
    }

    /// The SimHash codes of the observations `[E × N × obs_dim]` into `out`.
    fn hash_into(&self, obs: &[f32], out: &mut Vec<CountKey>) {
        let hash = self.hash.as_ref().expect("Mace::new chose SimHash for an env without cells");
        out.clear();
        out.extend(obs.chunks_exact(self.obs_dim).map(|o| CountKey { cell: hash.code(o), flags: 0 }));
    }

    fn visit(&mut self, keys: &[CountKey]) {
        for (k, key) in keys.iter().enumerate() {
            self.visits[k % self.agents].add(u64::from(key.cell), 1);
        }
    }

    /// A rollout starts at observations with `keys` (`[E × N]`); they are counted if the envs
    /// were just reset.
    pub fn begin(&mut self, keys: &[CountKey]) {
        if std::mem::take(&mut self.count_resets) {
            self.visit(keys);
        }
        self.keys[..keys.len()].copy_from_slice(keys);
    }

    /// Step `t` ended with observations `keys` (`[E × N]`, after any auto-reset); where `done`,
    /// the episode's final observations had `final_keys`. Both are visits.
    pub fn step(&mut self, t: usize, keys: &[CountKey], final_keys: &[CountKey], done: &[bool]) {
        let n = self.agents;
        for (e, _) in done.iter().enumerate().filter(|(_, d)| **d) {
            self.visit(&final_keys[e * n..(e + 1) * n]);
        }
        self.visit(keys);
        let row = (t + 1) * keys.len();
        self.keys[row..row + keys.len()].copy_from_slice(keys);
    }
    /// After the rollout: adds the bonus to `rewards` (`[T × E × N]`), given the actions, the
    /// behaviour log-probabilities (both `[T × E × N]`) and the per-env done flags `[T × E]`.
    pub fn add_rewards(
        &mut self,
        actions: &[usize],
        log_probs: &[f32],
        done: &[bool],
        rewards: &mut [f32],
    ) -> BonusStats {
        let extrinsic = mean(rewards);
        let (count, novelty) = self.novelty();
        let discretised = self.discretise(&novelty);
        let z = self.discounted(&novelty, self.gamma, done);
        let z_h = self.discounted(&discretised, self.config.hindsight_gamma as f32, done);
        let (p, weight, hindsight) = self.hindsight(&z, &z_h, actions, log_probs);
        let (r_novelty, r_hindsight) = self.shape(&novelty, &hindsight, done, rewards);
        let keys_seen = self.visits.iter().map(|v| v.len()).sum::<usize>() as f32;
        let stats =
            BonusStats { extrinsic, novelty: mean(&r_novelty), hindsight: mean(&r_hindsight), keys_seen };
        self.terms =
            Terms { count, novelty, discretised, z, z_h, p, weight, hindsight, r_novelty, r_hindsight };
        stats
    }

    /// Step 1: the visit counts of every observation from a table without the visits of each
    /// env's last observation (it is counted again as the next rollout's first), and
    /// u = max(N, 1)^(−p).
    fn novelty(&self) -> (Vec<u32>, Vec<f32>) {
        let n = self.agents;
        let last = self.steps * self.envs * n;
        let mut own = vec![Counter::default(); n];
        for (k, key) in self.keys[last..].iter().enumerate() {
            own[k % n].add(u64::from(key.cell), 1);
        }
        let count: Vec<u32> = self
            .keys
            .iter()
            .enumerate()
            .map(|(k, key)| {
                let (agent, cell) = (k % n, u64::from(key.cell));
                self.visits[agent].get(cell) - own[agent].get(cell)
            })
            .collect();
        let pow = self.config.count_pow;
        let novelty = count.iter().map(|&c| f64::from(c.max(1)).powf(-pow) as f32).collect();
        (count, novelty)
    }

    /// Step 2: each agent's bins move to this rollout's quantiles; u → its bin's centre.
    fn discretise(&mut self, novelty: &[f32]) -> Vec<f32> {
        let n = self.agents;
        let mut discretised = vec![0.0f32; novelty.len()];
        for (j, bins) in self.bins.iter_mut().enumerate() {
            let u_j: Vec<f32> = novelty.iter().skip(j).step_by(n).copied().collect();
            bins.update(&u_j);
            for k in (j..novelty.len()).step_by(n) {
                discretised[k] = bins.discretise(novelty[k]);
            }
        }
        discretised
    }

    /// Step 3: z[t] = u[t+1]·m + γ·z[t+1]·m with z[T] = 0, per agent, m = 0 where the episode
    /// ended at t.
    fn discounted(&self, u: &[f32], gamma: f32, done: &[bool]) -> Vec<f32> {
        let (n, e_count) = (self.agents, self.envs);
        let mut z = vec![0.0f32; u.len()];
        for t in (0..self.steps).rev() {
            for e in 0..e_count {
                let m = if done[t * e_count + e] { 0.0 } else { 1.0 };
                for j in 0..n {
                    let (k, next) = ((t * e_count + e) * n + j, ((t + 1) * e_count + e) * n + j);
                    z[k] = u[next] * m + gamma * z[next] * m;
                }
            }
        }
        z
    }

    /// Steps 4–5: every pair's table takes this rollout (key: agent i's cell and flags, and
    /// z_h of j's bin), then p(a | o, z), the weight −ln(π/p + 10⁻⁶) and Σ_{j≠i} weight·z_j.
    fn hindsight(
        &mut self,
        z: &[f32],
        z_h: &[f32],
        actions: &[usize],
        log_probs: &[f32],
    ) -> (Vec<f32>, Vec<f32>, Vec<f32>) {
        let (n, samples) = (self.agents, self.steps * self.envs);
        let (zbins, zmax) = (self.config.z_bins, self.config.z_max);
        let mut p = vec![0.0f32; self.tables.len() * samples];
        let mut weight = vec![0.0f32; p.len()];
        let mut hindsight = vec![0.0f32; samples * n];
        for i in 0..n {
            for j in (0..n).filter(|&j| j != i) {
                let pair = self.pair(i, j);
                let obs: Vec<u64> = (0..samples)
                    .map(|s| {
                        let key = self.keys[s * n + i];
                        obs_key(key.cell, key.flags, z_bin(z_h[s * n + j], zbins, zmax))
                    })
                    .collect();
                let table = &mut self.tables[pair];
                table.insert(obs.iter().enumerate().map(|(s, &o)| (o, actions[s * n + i])));
                for (s, &o) in obs.iter().enumerate() {
                    let (k, q) = (s * n + i, pair * samples + s);
                    p[q] = table.p(o, actions[k]);
                    weight[q] = -(log_probs[k].exp() / p[q] + 1e-6).ln();
                    hindsight[k] += weight[q] * z[s * n + j];
                }
            }
        }
        (p, weight, hindsight)
    }

    /// Step 6: `r += self·u_i·m + other·(Σ_j u_j − u_i)·m + ir·hindsight` with u of the next
    /// observation, in MACE's float32 order; returns the two terms.
    fn shape(
        &self,
        novelty: &[f32],
        hindsight: &[f32],
        done: &[bool],
        rewards: &mut [f32],
    ) -> (Vec<f32>, Vec<f32>) {
        let (n, e_count) = (self.agents, self.envs);
        let (self_c, other_c, ir) =
            (self.config.self_coef as f32, self.config.other_coef as f32, self.config.ir_coef as f32);
        let mut r_novelty = vec![0.0f32; rewards.len()];
        let mut r_hindsight = vec![0.0f32; rewards.len()];
        for (s, &ended) in done.iter().enumerate() {
            let m = if ended { 0.0 } else { 1.0 };
            let next = &novelty[(s + e_count) * n..(s + e_count + 1) * n];
            let total: f32 = next.iter().sum();
            for (i, &u_i) in next.iter().enumerate() {
                let k = s * n + i;
                let ext = rewards[k];
                let mut proxy = ext;
                proxy += self_c * u_i * m;
                proxy += other_c * (total - u_i) * m;
                r_novelty[k] = proxy - ext;
                r_hindsight[k] = ir * hindsight[k];
                rewards[k] = proxy + r_hindsight[k];
            }
        }
        (r_novelty, r_hindsight)
    }

    /// The checkpointed state: visit counts, bins and tables.
    pub fn to_bytes(&self) -> Vec<u8> {
        let state = State {
            visits: self.visits.iter().map(Counter::sorted).collect(),
            bins: self.bins.clone(),
            tables: self.tables.iter().map(HindsightTable::state).collect(),
        };
        serde_json::to_vec(&state).expect("the bonus state serialises")
    }

    /// Restores [`Self::to_bytes`]; the error says what does not fit.
    pub fn restore(&mut self, bytes: &[u8]) -> Result<(), String> {
        let state: State =
            serde_json::from_slice(bytes).map_err(|e| format!("unreadable MACE bonus state: {e}"))?;
        let n = self.agents;
        if state.visits.len() != n || state.bins.len() != n || state.tables.len() != n * (n - 1) {
            return Err(format!("a MACE bonus state for another number of agents than {n}"));
        }
        self.visits = state.visits.iter().map(|v| Counter::from_pairs(v)).collect();
        self.bins = state.bins;
        self.tables = state
            .tables
            .into_iter()
            .map(|t| HindsightTable::restore(t, self.config.window))
            .collect::<Result<_, _>>()?;
        Ok(())
    }
}

fn mean(x: &[f32]) -> f32 {
    (x.iter().map(|&v| f64::from(v)).sum::<f64>() / x.len().max(1) as f64) as f32
}
