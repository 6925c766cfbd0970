//! `_native.VecEnv`: an [`evagen_envs::VecEnv`] stepped with the GIL released, whose buffers
//! Python reads through numpy views that stay valid for the object's life (`VecEnv::buffers`);
//! and [`rust_rollout`], random play entirely in Rust, the reference the Python tests compare
//! the bindings against.

use std::sync::Mutex;

use evagen_envs::env::random_legal_actions;
use evagen_envs::{EnvRng, EnvSpec, FinishedEpisode, env_rng};
use numpy::ndarray::{ArrayViewD, IxDyn};
use numpy::{Element, PyArrayDyn, PyArrayMethods, PyReadonlyArrayDyn, PyUntypedArrayMethods};
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;
use pyo3::types::PyDict;

use crate::actions::legal_actions;
use crate::{Fail, build_envs, detached, guarded, spec_dict};

/// Most stepping threads a `VecEnv` may ask for.
const MAX_THREADS: usize = 256;

/// The episodes that ended on the last step, one slot per env (valid where `ended`).
struct Episodes {
    ended: Vec<bool>,
    success: Vec<bool>,
    episode_return: Vec<f32>,
    length: Vec<u32>,
    seed: Vec<u64>,
    /// `[E × metrics]`.
    extra: Vec<f32>,
    metrics: usize,
}

impl Episodes {
    fn new(envs: usize, metrics: usize) -> Episodes {
        Episodes {
            ended: vec![false; envs],
            success: vec![false; envs],
            episode_return: vec![0.0; envs],
            length: vec![0; envs],
            seed: vec![0; envs],
            extra: vec![0.0; envs * metrics],
            metrics,
        }
    }

    fn clear(&mut self) {
        self.ended.fill(false);
        self.success.fill(false);
        self.episode_return.fill(0.0);
        self.length.fill(0);
        self.seed.fill(0);
        self.extra.fill(0.0);
    }

    fn record(&mut self, f: &FinishedEpisode) {
        let (k, m) = (f.env, self.metrics);
        self.ended[k] = true;
        self.success[k] = f.metrics.success;
        self.episode_return[k] = f.metrics.episode_return;
        self.length[k] = f.metrics.length;
        self.seed[k] = f.seed;
        self.extra[k * m..(k + 1) * m].copy_from_slice(&f.metrics.extra[..m]);
    }
}

/// What the lock of a [`VecEnv`] guards.
struct Batch {
    envs: evagen_envs::VecEnv,
    actions: Vec<usize>,
    episodes: Episodes,
    /// Seeds of the running episodes, `[E]`.
    seeds: Vec<u64>,
    /// The episodes the last step ended (reused).
    finished: Vec<FinishedEpisode>,
    /// The stream of [`VecEnv::sample_actions`]: (seed, 2⁶⁴ − 1), as `evagen bench env`'s.
    sampler: EnvRng,
    /// Whether anything happened since construction (the first `reset()` without a seed
    /// then keeps the episodes construction started).
    started: bool,
    illegal: u64,
    /// Addresses of the env buffers the views read, checked after every change.
    addresses: [usize; 8],
}

impl Batch {
    fn env_buffers(&self) -> [usize; 8] {
        let e = &self.envs;
        [
            e.obs().as_ptr() as usize,
            e.state().as_ptr() as usize,
            e.avail().as_ptr() as usize,
            e.reward().as_ptr() as usize,
            e.terminated().as_ptr() as usize,
            e.truncated().as_ptr() as usize,
            e.final_obs().as_ptr() as usize,
            e.final_state().as_ptr() as usize,
        ]
    }

    /// Fails if the env moved a buffer that numpy views point into (it never should).
    fn check_buffers(&self) -> Result<(), Fail> {
        match self.env_buffers() == self.addresses {
            true => Ok(()),
            false => Err(Fail::Runtime("internal error: the env moved its buffers".into())),
        }
    }

    fn refresh_seeds(&mut self) {
        for (k, s) in self.seeds.iter_mut().enumerate() {
            *s = self.envs.episode_seed(k);
        }
    }

    fn step(&mut self, actions: &[i64]) -> Result<(), Fail> {
        let dims = (self.envs.spec().n_agents, self.envs.spec().n_actions);
        let replaced =
            legal_actions(actions, self.envs.avail(), dims, &mut self.actions).map_err(Fail::Value)?;
        self.illegal += replaced as u64;
        self.episodes.clear();
        self.finished.clear();
        self.finished.extend_from_slice(self.envs.step(&self.actions));
        for f in &self.finished {
            self.episodes.record(f);
            self.seeds[f.env] = self.envs.episode_seed(f.env);
        }
        self.started = true;
        self.check_buffers()
    }

    fn reset(&mut self, seed: Option<u64>) -> Result<(), Fail> {
        match seed {
            Some(seed) => {
                self.envs.reseed(seed);
                self.sampler = env_rng(seed, u64::MAX);
            }
            None if self.started => self.envs.reset_all(),
            None => {}
        }
        self.started = true;
        self.episodes.clear();
        self.refresh_seeds();
        self.check_buffers()
    }
}

/// E environments of one name in lockstep with same-step auto-reset (`evagen.VecEnv` wraps it).
#[pyclass(module = "evagen._native", frozen)]
pub struct VecEnv {
    inner: Mutex<Batch>,
    spec: EnvSpec,
    metric_names: &'static [&'static str],
    num_envs: usize,
}

impl VecEnv {
    /// Runs `f` on the batch with the GIL released ([`detached`]).
    fn with_batch<R: Send>(
        &self,
        py: Python<'_>,
        f: impl FnOnce(&mut Batch) -> Result<R, Fail> + Send,
    ) -> PyResult<R> {
        detached(py, &self.inner, f)
    }
}

/// A numpy array over `shape` elements at `ptr`, kept alive by `owner`.
///
/// # Safety
/// `ptr` must point to `shape`'s product of initialised `T`s owned by `owner` that stay at that
/// address while `owner` lives.
unsafe fn view<'py, T: Element>(
    ptr: *const T,
    shape: &[usize],
    owner: &Bound<'py, PyAny>,
) -> Bound<'py, PyAny> {
    // SAFETY: as the caller promises.
    unsafe {
        let array = ArrayViewD::from_shape_ptr(IxDyn(shape), ptr);
        PyArrayDyn::borrow_from_array(&array, owner.clone()).into_any()
    }
}

#[pymethods]
impl VecEnv {
    /// `num_envs` envs `name` (with `options`, a JSON object of env options), env k drawing
    /// its episode seeds from stream (seed, k), stepped on `threads` threads.
    #[new]
    #[pyo3(signature = (name, num_envs, seed=0, threads=1, options=None))]
    fn new(
        py: Python<'_>,
        name: &str,
        num_envs: usize,
        seed: u64,
        threads: usize,
        options: Option<&str>,
    ) -> PyResult<VecEnv> {
        if num_envs == 0 {
            return Err(PyValueError::new_err("num_envs must be at least 1"));
        }
        if !(1..=MAX_THREADS).contains(&threads) {
            return Err(PyValueError::new_err(format!(
                "threads must be in 1..={MAX_THREADS}, got {threads}"
            )));
        }
        let build = || {
            let list = build_envs(name, options, num_envs)?;
            let metric_names = list[0].metric_names();
            let envs = evagen_envs::VecEnv::new(list, seed, threads);
            let spec = envs.spec().clone();
            let mut batch = Batch {
                actions: vec![0; num_envs * spec.n_agents],
                episodes: Episodes::new(num_envs, metric_names.len()),
                seeds: vec![0; num_envs],
                finished: Vec::with_capacity(num_envs),
                sampler: env_rng(seed, u64::MAX),
                started: false,
                illegal: 0,
                addresses: [0; 8],
                envs,
            };
            batch.addresses = batch.env_buffers();
            batch.refresh_seeds();
            Ok((batch, spec, metric_names))
        };
        let (batch, spec, metric_names) = py.detach(|| guarded(build)).map_err(Fail::into_py)?;
        Ok(VecEnv { inner: Mutex::new(batch), spec, metric_names, num_envs })
    }

    /// Every buffer as a numpy view (writeable in numpy's flags; the Python layer marks them
    /// read-only): obs, state, action_mask, reward, terminated, truncated, final_obs,
    /// final_state, final (the `_final` mask), episode_seeds and the ended episodes' success,
    /// return, length, seed and metrics (`[E × metrics]`).
    fn buffers<'py>(slf: &Bound<'py, Self>) -> PyResult<Bound<'py, PyDict>> {
        let py = slf.py();
        let this = slf.get();
        let (e, s) = (this.num_envs, &this.spec);
        let (n, od, sd, a) = (s.n_agents, s.obs_dim, s.state_dim, s.n_actions);
        let owner = slf.as_any();
        // Addresses, taken under the lock (without the GIL, as every lock is).
        let at = this.with_batch(py, |b| {
            let ep = &b.episodes;
            let mut at = b.env_buffers().to_vec();
            at.extend([ep.ended.as_ptr() as usize, b.seeds.as_ptr() as usize, ep.success.as_ptr() as usize]);
            at.extend([ep.episode_return.as_ptr() as usize, ep.length.as_ptr() as usize]);
            at.extend([ep.seed.as_ptr() as usize, ep.extra.as_ptr() as usize]);
            Ok(at)
        })?;
        let m = this.metric_names.len();
        let d = PyDict::new(py);
        // SAFETY: every address is of a buffer of the batch, owned by `slf` (kept alive as each
        // array's base) and never reallocated: the env's fixed-size buffers (checked by
        // `check_buffers` after every step and reset) and this module's own fixed-size `Vec`s,
        // each of the element type and length given here.
        unsafe {
            d.set_item("obs", view(at[0] as *const f32, &[e, n, od], owner))?;
            d.set_item("state", view(at[1] as *const f32, &[e, sd], owner))?;
            d.set_item("action_mask", view(at[2] as *const bool, &[e, n, a], owner))?;
            d.set_item("reward", view(at[3] as *const f32, &[e], owner))?;
            d.set_item("terminated", view(at[4] as *const bool, &[e], owner))?;
            d.set_item("truncated", view(at[5] as *const bool, &[e], owner))?;
            d.set_item("final_obs", view(at[6] as *const f32, &[e, n, od], owner))?;
            d.set_item("final_state", view(at[7] as *const f32, &[e, sd], owner))?;
            d.set_item("final", view(at[8] as *const bool, &[e], owner))?;
            d.set_item("episode_seeds", view(at[9] as *const u64, &[e], owner))?;
            d.set_item("success", view(at[10] as *const bool, &[e], owner))?;
            d.set_item("return", view(at[11] as *const f32, &[e], owner))?;
            d.set_item("length", view(at[12] as *const u32, &[e], owner))?;
            d.set_item("seed", view(at[13] as *const u64, &[e], owner))?;
            d.set_item("metrics", view(at[14] as *const f32, &[e, m], owner))?;
        }
        Ok(d)
    }

    /// Steps every env with `actions` (int64 `[E, N]`); ended episodes restart at once.
    fn step(&self, py: Python<'_>, actions: PyReadonlyArrayDyn<'_, i64>) -> PyResult<()> {
        let expected = [self.num_envs, self.spec.n_agents];
        if actions.shape() != expected {
            return Err(PyValueError::new_err(format!(
                "actions must have shape ({}, {}) (envs, agents), got {:?}",
                expected[0],
                expected[1],
                actions.shape()
            )));
        }
        let actions: Vec<i64> = match actions.as_slice() {
            Ok(slice) => slice.to_vec(),
            Err(_) => actions.as_array().iter().copied().collect(),
        };
        self.with_batch(py, move |b| b.step(&actions))
    }

    /// New episodes in every env: with `seed`, those of a fresh `VecEnv` of that seed; without,
    /// the next ones of every env's stream (the first call after construction keeps the
    /// episodes construction started).
    #[pyo3(signature = (seed=None))]
    fn reset(&self, py: Python<'_>, seed: Option<u64>) -> PyResult<()> {
        self.with_batch(py, move |b| b.reset(seed))
    }

    /// Uniformly random legal actions for the current masks, `int64 [E, N]`, drawn by
    /// `random_legal_actions` (the sampler of `evagen bench env`) from stream (seed, 2⁶⁴ − 1).
    fn sample_actions<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        let a = self.spec.n_actions;
        let actions = self.with_batch(py, |b| {
            random_legal_actions(b.envs.avail(), a, &mut b.sampler, &mut b.actions);
            Ok(b.actions.iter().map(|&x| x as i64).collect::<Vec<i64>>())
        })?;
        Ok(numpy::PyArray1::from_vec(py, actions).reshape([self.num_envs, self.spec.n_agents])?.into_any())
    }

    /// The spec and metric names as a dict.
    fn spec<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        spec_dict(py, &self.spec, self.metric_names)
    }

    /// Illegal actions replaced so far (see the `actions` module).
    #[getter]
    fn illegal_actions(&self, py: Python<'_>) -> PyResult<u64> {
        self.with_batch(py, |b| Ok(b.illegal))
    }
}

/// Random legal play entirely in Rust: `steps` steps of an [`evagen_envs::VecEnv`] of
/// `num_envs` envs `name` (seed, threads, options as for `VecEnv`), its actions drawn by
/// `random_legal_actions` from stream (action_seed, 2⁶⁴ − 1) as `evagen bench env` does. Returns
/// every step's actions, views and ended episodes as numpy arrays: the reference trajectories
/// the Python tests compare `VecEnv` and `ParallelEnv` against.
#[pyfunction]
#[pyo3(signature = (name, num_envs, steps, seed=0, threads=1, options=None, action_seed=0))]
#[allow(clippy::too_many_arguments)]
pub fn rust_rollout<'py>(
    py: Python<'py>,
    name: &str,
    num_envs: usize,
    steps: usize,
    seed: u64,
    threads: usize,
    options: Option<&str>,
    action_seed: u64,
) -> PyResult<Bound<'py, PyDict>> {
    let roll = || {
        if num_envs == 0 || !(1..=MAX_THREADS).contains(&threads) {
            return Err(Fail::Value(format!("num_envs must be ≥ 1 and threads in 1..={MAX_THREADS}")));
        }
        let list = build_envs(name, options, num_envs)?;
        let metrics = list[0].metric_names().len();
        let mut envs = evagen_envs::VecEnv::new(list, seed, threads);
        let spec = envs.spec().clone();
        let mut rng = env_rng(action_seed, u64::MAX);
        let mut actions = vec![0; num_envs * spec.n_agents];
        let mut t = Trajectory::default();
        for step in 0..steps {
            t.observe(&envs);
            random_legal_actions(envs.avail(), spec.n_actions, &mut rng, &mut actions);
            t.actions.extend(actions.iter().map(|&a| a as i64));
            let mut final_obs = vec![0.0; envs.final_obs().len()];
            let mut final_state = vec![0.0; envs.final_state().len()];
            let od = spec.n_agents * spec.obs_dim;
            for f in envs.step(&actions).to_vec() {
                let (k, sd) = (f.env, spec.state_dim);
                t.ended.push([step as u64, k as u64, f.seed, f.metrics.length.into()]);
                t.success.push(f.metrics.success);
                t.returns.push(f.metrics.episode_return);
                t.extra.extend_from_slice(&f.metrics.extra[..metrics]);
                final_obs[k * od..(k + 1) * od].copy_from_slice(&envs.final_obs()[k * od..(k + 1) * od]);
                final_state[k * sd..(k + 1) * sd].copy_from_slice(&envs.final_state()[k * sd..(k + 1) * sd]);
            }
            t.final_obs.extend(final_obs);
            t.final_state.extend(final_state);
            t.reward.extend_from_slice(envs.reward());
            t.terminated.extend_from_slice(envs.terminated());
            t.truncated.extend_from_slice(envs.truncated());
        }
        t.observe(&envs);
        Ok((t, spec, metrics))
    };
    let (t, s, metrics) = py.detach(|| guarded(roll)).map_err(Fail::into_py)?;
    let (e, n) = (num_envs, s.n_agents);
    let d = PyDict::new(py);
    let put = |key: &str, array: Bound<'py, PyAny>| d.set_item(key, array);
    put("actions", owned(py, t.actions, &[steps, e, n])?)?;
    put("obs", owned(py, t.obs, &[steps + 1, e, n, s.obs_dim])?)?;
    put("state", owned(py, t.state, &[steps + 1, e, s.state_dim])?)?;
    put("action_mask", owned(py, t.avail, &[steps + 1, e, n, s.n_actions])?)?;
    put("episode_seeds", owned(py, t.seeds, &[steps + 1, e])?)?;
    put("reward", owned(py, t.reward, &[steps, e])?)?;
    put("terminated", owned(py, t.terminated, &[steps, e])?)?;
    put("truncated", owned(py, t.truncated, &[steps, e])?)?;
    put("final_obs", owned(py, t.final_obs, &[steps, e, n, s.obs_dim])?)?;
    put("final_state", owned(py, t.final_state, &[steps, e, s.state_dim])?)?;
    let k = t.success.len();
    put("ended", owned(py, t.ended.concat(), &[k, 4])?)?;
    put("success", owned(py, t.success, &[k])?)?;
    put("return", owned(py, t.returns, &[k])?)?;
    put("metrics", owned(py, t.extra, &[k, metrics])?)?;
    Ok(d)
}

/// A numpy array of `shape` that owns `data`.
fn owned<'py, T: Element>(py: Python<'py>, data: Vec<T>, shape: &[usize]) -> PyResult<Bound<'py, PyAny>> {
    Ok(numpy::PyArray1::from_vec(py, data).reshape(shape)?.into_any())
}

/// The record of [`rust_rollout`]: per step and env, flat.
#[derive(Default)]
struct Trajectory {
    actions: Vec<i64>,
    obs: Vec<f32>,
    state: Vec<f32>,
    avail: Vec<bool>,
    seeds: Vec<u64>,
    reward: Vec<f32>,
    terminated: Vec<bool>,
    truncated: Vec<bool>,
    final_obs: Vec<f32>,
    final_state: Vec<f32>,
    /// Per ended episode: step, env, seed, length.
    ended: Vec<[u64; 4]>,
    success: Vec<bool>,
    returns: Vec<f32>,
    extra: Vec<f32>,
}

impl Trajectory {
    fn observe(&mut self, envs: &evagen_envs::VecEnv) {
        self.obs.extend_from_slice(envs.obs());
        self.state.extend_from_slice(envs.state());
        self.avail.extend_from_slice(envs.avail());
        self.seeds.extend((0..envs.len()).map(|k| envs.episode_seed(k)));
    }
}
