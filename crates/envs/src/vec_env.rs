//! [`VecEnv`]: E environments in lockstep over flat buffers, with auto-reset.

use rand::RngCore;

use crate::env::{CountKey, EnvSpec, EpisodeMetrics, MultiAgentEnv, Views};
use crate::seeding::{EnvRng, env_rng};

/// One env of a [`VecEnv`] with its episode-seed stream.
struct Lane {
    env: Box<dyn MultiAgentEnv>,
    seeds: EnvRng,
    episode_seed: u64,
}

impl Lane {
    /// Starts the env's next episode; with `keys`, writes its agents' count keys too.
    fn reset(&mut self, views: Views<'_>, keys: Option<&mut [CountKey]>) {
        self.episode_seed = self.seeds.next_u64();
        self.env.reset(self.episode_seed, views);
        if let Some(keys) = keys {
            self.env.count_keys(keys);
        }
    }
}

/// An episode that ended during the last [`VecEnv::step`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FinishedEpisode {
    /// Index of the env it ran in.
    pub env: usize,
    /// The seed it was reset with: `reset(seed)` replays it exactly.
    pub seed: u64,
    /// Its statistics.
    pub metrics: EpisodeMetrics,
}

/// Flat per-env output buffers of one [`VecEnv`] step.
struct Buffers {
    obs: Vec<f32>,
    state: Vec<f32>,
    avail: Vec<bool>,
    final_obs: Vec<f32>,
    final_state: Vec<f32>,
    reward: Vec<f32>,
    terminated: Vec<bool>,
    truncated: Vec<bool>,
    ended: Vec<Option<(u64, EpisodeMetrics)>>,
    keys: Vec<CountKey>,
    final_keys: Vec<CountKey>,
}

/// E copies of one environment stepped in lockstep.
///
/// Env `k` of a run with seed `s` draws its episode seeds from the stream `(s, k)`
/// ([`env_rng`]). When an episode ends, its last observation and state are kept in
/// [`VecEnv::final_obs`] / [`VecEnv::final_state`] and the env is reset at once, so
/// [`VecEnv::obs`] always holds the observation to act on.
pub struct VecEnv {
    spec: EnvSpec,
    metric_names: &'static [&'static str],
    lanes: Vec<Lane>,
    buf: Buffers,
    finished: Vec<FinishedEpisode>,
    pool: Option<rayon::ThreadPool>,
    has_count_keys: bool,
    /// Whether count keys are computed (see [`VecEnv::counting`]).
    counting: bool,
}

impl VecEnv {
    /// Builds a vector env from `envs` (all with the same spec) and resets every env.
    ///
    /// `threads > 1` steps envs on a dedicated rayon pool of that many threads.
    ///
    /// # Panics
    /// If `envs` is empty or the specs differ.
    pub fn new(envs: Vec<Box<dyn MultiAgentEnv>>, seed: u64, threads: usize) -> Self {
        let spec = envs.first().expect("VecEnv needs at least one env").spec().clone();
        assert!(envs.iter().all(|e| e.spec() == &spec), "VecEnv envs must share one spec");
        let metric_names = envs[0].metric_names();
        let e = envs.len();
        let (agents_obs, agents_act) = (spec.n_agents * spec.obs_dim, spec.n_agents * spec.n_actions);
        let buf = Buffers {
            obs: vec![0.0; e * agents_obs],
            state: vec![0.0; e * spec.state_dim],
            avail: vec![false; e * agents_act],
            final_obs: vec![0.0; e * agents_obs],
            final_state: vec![0.0; e * spec.state_dim],
            reward: vec![0.0; e],
            terminated: vec![false; e],
            truncated: vec![false; e],
            ended: vec![None; e],
            keys: vec![CountKey::default(); e * spec.n_agents],
            final_keys: vec![CountKey::default(); e * spec.n_agents],
        };
        let has_count_keys = envs[0].count_keys(&mut vec![CountKey::default(); spec.n_agents]);
        let lanes = envs
            .into_iter()
            .enumerate()
            .map(|(k, env)| Lane { env, seeds: env_rng(seed, k as u64), episode_seed: 0 })
            .collect();
        let pool = (threads > 1)
            .then(|| rayon::ThreadPoolBuilder::new().num_threads(threads).build().expect("rayon pool"));
        let finished = Vec::with_capacity(e);
        let mut venv =
            VecEnv { spec, metric_names, lanes, buf, finished, pool, has_count_keys, counting: false };
        venv.reset_all();
        venv
    }

    /// Starts a fresh episode in every env (drawing new episode seeds).
    pub fn reset_all(&mut self) {
        let (od, sd, ad) = self.dims();
        let n = self.spec.n_agents;
        let b = &mut self.buf;
        for (k, lane) in self.lanes.iter_mut().enumerate() {
            let views = Views {
                obs: &mut b.obs[k * od..(k + 1) * od],
                state: &mut b.state[k * sd..(k + 1) * sd],
                avail: &mut b.avail[k * ad..(k + 1) * ad],
            };
            lane.reset(views, self.counting.then(|| &mut b.keys[k * n..(k + 1) * n]));
        }
    }

    /// This vector env computing every agent's [`CountKey`] after every step and reset (for a
    /// count-based bonus such as MACE's), from the current observations on; off by default,
    /// as the keys cost a pass over each env per step that nothing else reads. Envs without
    /// count keys ignore it.
    pub fn counting(mut self) -> Self {
        self.counting = self.has_count_keys;
        let n = self.spec.n_agents;
        if self.counting {
            for (k, lane) in self.lanes.iter_mut().enumerate() {
                lane.env.count_keys(&mut self.buf.keys[k * n..(k + 1) * n]);
            }
        }
        self
    }

    /// Restarts every env's episode-seed stream from `seed` and resets every env: afterwards the
    /// envs play exactly the episodes of a fresh `VecEnv::new(.., seed, ..)`, in the same buffers.
    pub fn reseed(&mut self, seed: u64) {
        for (k, lane) in self.lanes.iter_mut().enumerate() {
            lane.seeds = env_rng(seed, k as u64);
        }
        self.finished.clear();
        self.reset_all();
    }

    /// Per-env sizes of the obs, state and mask buffers.
    fn dims(&self) -> (usize, usize, usize) {
        let s = &self.spec;
        (s.n_agents * s.obs_dim, s.state_dim, s.n_agents * s.n_actions)
    }

    /// Steps every env with `actions` (`[E × N]`), auto-resetting finished ones.
    ///
    /// Returns the episodes that ended on this step.
    pub fn step(&mut self, actions: &[usize]) -> &[FinishedEpisode] {
        let n = self.spec.n_agents;
        assert_eq!(actions.len(), self.lanes.len() * n, "actions must be [E × N]");
        let (od, sd, ad) = self.dims();
        let counting = self.counting;
        let b = &mut self.buf;
        match &self.pool {
            None => step_block(
                &mut self.lanes,
                actions,
                BlockBuffers {
                    obs: &mut b.obs,
                    state: &mut b.state,
                    avail: &mut b.avail,
                    final_obs: &mut b.final_obs,
                    final_state: &mut b.final_state,
                    reward: &mut b.reward,
                    terminated: &mut b.terminated,
                    truncated: &mut b.truncated,
                    ended: &mut b.ended,
                    keys: &mut b.keys,
                    final_keys: &mut b.final_keys,
                },
                counting,
            ),
            Some(pool) => {
                use rayon::prelude::*;
                // One block per thread: a block of cheap envs costs less than waking a worker.
                let per = self.lanes.len().div_ceil(pool.current_num_threads()).max(1);
                pool.install(|| {
                    self.lanes
                        .par_chunks_mut(per)
                        .zip(actions.par_chunks(per * n))
                        .zip(b.obs.par_chunks_mut(per * od))
                        .zip(b.state.par_chunks_mut(per * sd))
                        .zip(b.avail.par_chunks_mut(per * ad))
                        .zip(b.final_obs.par_chunks_mut(per * od))
                        .zip(b.final_state.par_chunks_mut(per * sd))
                        .zip(b.reward.par_chunks_mut(per))
                        .zip(b.terminated.par_chunks_mut(per))
                        .zip(b.truncated.par_chunks_mut(per))
                        .zip(b.ended.par_chunks_mut(per))
                        .zip(b.keys.par_chunks_mut(per * n))
                        .zip(b.final_keys.par_chunks_mut(per * n))
                        .for_each(
                            |(
                                (
                                    ((((((((((lanes, acts), obs), state), avail), fo), fs), r), te), tr), en),
                                    k,
                                ),
                                fk,
                            )| {
                                let out = BlockBuffers {
                                    obs,
                                    state,
                                    avail,
                                    final_obs: fo,
                                    final_state: fs,
                                    reward: r,
                                    terminated: te,
                                    truncated: tr,
                                    ended: en,
                                    keys: k,
                                    final_keys: fk,
                                };
                                step_block(lanes, acts, out, counting);
                            },
                        );
                });
            }
        }
        self.finished.clear();
        for k in 0..self.lanes.len() {
            if let Some((seed, metrics)) = b.ended[k] {
                self.finished.push(FinishedEpisode { env: k, seed, metrics });
            }
        }
        &self.finished
    }

    /// The environments' shared spec.
    pub fn spec(&self) -> &EnvSpec {
        &self.spec
    }
    /// Names of [`EpisodeMetrics::extra`].
    pub fn metric_names(&self) -> &'static [&'static str] {
        self.metric_names
    }
    /// Number of envs E.
    pub fn len(&self) -> usize {
        self.lanes.len()
    }
    /// Whether there are no envs (never true for a constructed `VecEnv`).
    pub fn is_empty(&self) -> bool {
        self.lanes.is_empty()
    }
    /// Observations to act on, `[E × N × obs_dim]`.
    pub fn obs(&self) -> &[f32] {
        &self.buf.obs
    }
    /// Global states, `[E × state_dim]`.
    pub fn state(&self) -> &[f32] {
        &self.buf.state
    }
    /// Available-action masks, `[E × N × n_actions]`.
    pub fn avail(&self) -> &[bool] {
        &self.buf.avail
    }
    /// Team rewards of the last step, `[E]`.
    pub fn reward(&self) -> &[f32] {
        &self.buf.reward
    }
    /// Termination flags of the last step, `[E]`.
    pub fn terminated(&self) -> &[bool] {
        &self.buf.terminated
    }
    /// Truncation flags of the last step, `[E]`.
    pub fn truncated(&self) -> &[bool] {
        &self.buf.truncated
    }
    /// Last observations of episodes that ended on the last step (valid where done), `[E × N × obs_dim]`.
    pub fn final_obs(&self) -> &[f32] {
        &self.buf.final_obs
    }
    /// Last states of episodes that ended on the last step (valid where done), `[E × state_dim]`.
    pub fn final_state(&self) -> &[f32] {
        &self.buf.final_state
    }
    /// Each agent's [`CountKey`] for the observations to act on, `[E × N]`, if the env has them
    /// and they are computed ([`VecEnv::counting`]).
    pub fn count_keys(&self) -> Option<&[CountKey]> {
        self.counting.then_some(&self.buf.keys[..])
    }
    /// The [`CountKey`]s of the final observations of episodes that ended on the last step
    /// (valid where done), `[E × N]`, if the env has them and they are computed.
    pub fn final_count_keys(&self) -> Option<&[CountKey]> {
        self.counting.then_some(&self.buf.final_keys[..])
    }
    /// Seed of the episode now running in env `k`.
    pub fn episode_seed(&self, k: usize) -> u64 {
        self.lanes[k].episode_seed
    }
}

/// Mutable views of the flat buffers that belong to one block of consecutive envs.
struct BlockBuffers<'a> {
    obs: &'a mut [f32],
    state: &'a mut [f32],
    avail: &'a mut [bool],
    final_obs: &'a mut [f32],
    final_state: &'a mut [f32],
    reward: &'a mut [f32],
    terminated: &'a mut [bool],
    truncated: &'a mut [bool],
    ended: &'a mut [Option<(u64, EpisodeMetrics)>],
    keys: &'a mut [CountKey],
    final_keys: &'a mut [CountKey],
}

/// Steps a block of envs serially; a finished env keeps its final views and is reset.
fn step_block(lanes: &mut [Lane], actions: &[usize], out: BlockBuffers<'_>, counting: bool) {
    let n = actions.len() / lanes.len();
    let od = out.obs.len() / lanes.len();
    let sd = out.state.len() / lanes.len();
    let ad = out.avail.len() / lanes.len();
    for (k, lane) in lanes.iter_mut().enumerate() {
        let (obs, state) = (&mut out.obs[k * od..(k + 1) * od], &mut out.state[k * sd..(k + 1) * sd]);
        let avail = &mut out.avail[k * ad..(k + 1) * ad];
        let r = lane.env.step(&actions[k * n..(k + 1) * n], Views { obs, state, avail });
        let keys = &mut out.keys[k * n..(k + 1) * n];
        if counting {
            lane.env.count_keys(keys);
        }
        out.reward[k] = r.reward;
        out.terminated[k] = r.terminated;
        out.truncated[k] = r.truncated;
        out.ended[k] = None;
        if r.done() {
            out.final_obs[k * od..(k + 1) * od].copy_from_slice(obs);
            out.final_state[k * sd..(k + 1) * sd].copy_from_slice(state);
            let metrics = r.metrics.expect("an env must report metrics on the step that ends an episode");
            out.ended[k] = Some((lane.episode_seed, metrics));
            if counting {
                out.final_keys[k * n..(k + 1) * n].copy_from_slice(keys);
            }
            lane.reset(Views { obs, state, avail }, counting.then_some(keys));
        }
    }
}
