//! `_native.Env`: one environment played episode by episode (`evagen.ParallelEnv` wraps it):
//! `reset(seed)` plays the episode of that seed, `reset()` the next one of the stream derived
//! from the last seed given, and [`Env::snapshot`] / [`Env::restore`] carry an env mid-episode
//! through pickling by replaying its episode's actions (an episode is determined by its seed and
//! actions).
//!
//! Unlike `VecEnv`'s, this lock is taken with the GIL held and never held while the GIL is
//! released (a step is far cheaper than releasing the GIL), so it is never contended.

use std::sync::Mutex;

use evagen_envs::env::random_legal_actions;
use evagen_envs::{EnvRng, EnvSpec, EpisodeMetrics, MultiAgentEnv, StepOutcome, Views, env_rng};
use numpy::{PyArray1, PyArrayMethods};
use pyo3::prelude::*;
use pyo3::types::PyDict;
use rand::RngCore;

use crate::actions::legal_actions;
use crate::{Fail, build_envs, guarded, poisoned, spec_dict};

/// Where the env is in its episode.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Phase {
    /// Not reset yet.
    Fresh,
    /// An episode is running.
    Running,
    /// The episode ended; it needs a reset.
    Ended,
}

/// What the lock of an [`Env`] guards.
struct Single {
    env: Box<dyn MultiAgentEnv>,
    obs: Vec<f32>,
    state: Vec<f32>,
    avail: Vec<bool>,
    actions: Vec<usize>,
    /// The last seed given (0 before any) and the draws taken from its stream since.
    base: u64,
    draws: u64,
    stream: EnvRng,
    episode_seed: u64,
    /// The stream of [`Env::sample_actions`]: stream 1 of the episode seed, as the random
    /// policy of `evagen baseline` and `render` plays it (`rollout::play_episode`).
    sampler: EnvRng,
    /// The legal actions this episode has taken, `[steps × N]`.
    history: Vec<u32>,
    phase: Phase,
    illegal: u64,
}

/// What [`Env::snapshot`] returns: base seed, draws, phase (0 fresh, 1 running, 2 ended),
/// episode seed, the episode's actions and the illegal-action count.
type Snapshot = (u64, u64, u8, u64, Vec<u32>, u64);

impl Single {
    fn reset(&mut self, seed: Option<u64>) {
        self.episode_seed = match seed {
            Some(seed) => {
                (self.base, self.draws, self.stream) = (seed, 0, env_rng(seed, 0));
                seed
            }
            None => {
                self.draws += 1;
                self.stream.next_u64()
            }
        };
        let seed = self.episode_seed;
        self.env.reset(seed, Views { obs: &mut self.obs, state: &mut self.state, avail: &mut self.avail });
        self.sampler = env_rng(seed, 1);
        self.history.clear();
        self.phase = Phase::Running;
    }

    fn step(&mut self, actions: &[i64]) -> Result<StepOutcome, Fail> {
        match self.phase {
            Phase::Running => {}
            Phase::Fresh => return Err(Fail::Value("step() before reset(): reset the env first".into())),
            Phase::Ended => return Err(Fail::Value("the episode has ended: reset the env first".into())),
        }
        let dims = (self.env.spec().n_agents, self.env.spec().n_actions);
        if actions.len() != dims.0 {
            return Err(Fail::Value(format!(
                "expected {} actions (one per agent), got {}",
                dims.0,
                actions.len()
            )));
        }
        let replaced = legal_actions(actions, &self.avail, dims, &mut self.actions).map_err(Fail::Value)?;
        self.illegal += replaced as u64;
        self.history.extend(self.actions.iter().map(|&a| a as u32));
        let views = Views { obs: &mut self.obs, state: &mut self.state, avail: &mut self.avail };
        let out = self.env.step(&self.actions, views);
        if out.done() {
            self.phase = Phase::Ended;
        }
        Ok(out)
    }

    fn snapshot(&self) -> Snapshot {
        let phase = self.phase as u8;
        (self.base, self.draws, phase, self.episode_seed, self.history.clone(), self.illegal)
    }

    /// Brings a fresh env to where `snap` was taken.
    fn restore(&mut self, snap: Snapshot) -> Result<(), Fail> {
        let (base, draws, phase, episode_seed, history, illegal) = snap;
        let n = self.env.spec().n_agents;
        let bad = |why: &str| Fail::Value(format!("cannot restore the env: {why}"));
        if phase > 2 || !history.len().is_multiple_of(n) || (phase == 0 && !history.is_empty()) {
            return Err(bad("malformed state"));
        }
        (self.base, self.draws, self.stream) = (base, draws, env_rng(base, 0));
        for _ in 0..draws {
            self.stream.next_u64();
        }
        self.illegal = illegal;
        if phase == 0 {
            return Ok(());
        }
        self.episode_seed = episode_seed;
        self.env.reset(
            episode_seed,
            Views { obs: &mut self.obs, state: &mut self.state, avail: &mut self.avail },
        );
        self.phase = Phase::Running;
        for step in history.chunks_exact(n) {
            let actions: Vec<i64> = step.iter().map(|&a| i64::from(a)).collect();
            if self.phase == Phase::Ended {
                return Err(bad("its actions go past the end of the episode"));
            }
            self.step(&actions)?;
        }
        self.illegal = illegal;
        match (self.phase as u8) == phase {
            true => Ok(()),
            false => Err(bad("its actions do not end where it was")),
        }
    }
}

/// One environment of a registered name, with its own buffers (`evagen.ParallelEnv` wraps it).
#[pyclass(module = "evagen._native", frozen)]
pub struct Env {
    inner: Mutex<Single>,
    spec: EnvSpec,
    metric_names: &'static [&'static str],
}

impl Env {
    fn with_env<R>(&self, f: impl FnOnce(&mut Single) -> Result<R, Fail>) -> PyResult<R> {
        guarded(|| {
            let mut single = self.inner.lock().map_err(poisoned)?;
            f(&mut single)
        })
        .map_err(Fail::into_py)
    }
}

/// Observations `float32 [N, obs_dim]` and masks `int8 [N, n_actions]` of `s` as new arrays.
fn observation<'py>(py: Python<'py>, s: &Single) -> PyResult<(Bound<'py, PyAny>, Bound<'py, PyAny>)> {
    let spec = s.env.spec();
    let obs = PyArray1::from_slice(py, &s.obs).reshape([spec.n_agents, spec.obs_dim])?;
    let mask: Vec<i8> = s.avail.iter().map(|&ok| i8::from(ok)).collect();
    let mask = PyArray1::from_vec(py, mask).reshape([spec.n_agents, spec.n_actions])?;
    Ok((obs.into_any(), mask.into_any()))
}

/// A Python error while building a result (only allocation can fail there).
fn py_fail(e: PyErr) -> Fail {
    Fail::Runtime(e.to_string())
}

/// An ended episode's metrics as a dict: success, return, length and the suite's own.
fn metrics_dict<'py>(py: Python<'py>, m: &EpisodeMetrics, names: &[&str]) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    d.set_item("success", m.success)?;
    d.set_item("return", m.episode_return)?;
    d.set_item("length", m.length)?;
    for (name, value) in names.iter().zip(&m.extra) {
        d.set_item(*name, *value)?;
    }
    Ok(d)
}

type Observed<'py> = (Bound<'py, PyAny>, Bound<'py, PyAny>);

#[pymethods]
impl Env {
    /// The env `name` with `options` (a JSON object of env options); reset it before stepping.
    #[new]
    #[pyo3(signature = (name, options=None))]
    fn new(name: &str, options: Option<&str>) -> PyResult<Env> {
        let build = || {
            let env = build_envs(name, options, 1)?.remove(0);
            let (spec, metric_names) = (env.spec().clone(), env.metric_names());
            let single = Single {
                obs: vec![0.0; spec.n_agents * spec.obs_dim],
                state: vec![0.0; spec.state_dim],
                avail: vec![false; spec.n_agents * spec.n_actions],
                actions: vec![0; spec.n_agents],
                base: 0,
                draws: 0,
                stream: env_rng(0, 0),
                sampler: env_rng(0, 1),
                episode_seed: 0,
                history: Vec::new(),
                phase: Phase::Fresh,
                illegal: 0,
                env,
            };
            Ok(Env { inner: Mutex::new(single), spec, metric_names })
        };
        guarded(build).map_err(Fail::into_py)
    }

    /// Starts the episode of `seed`, or without one the next of the current stream; returns the
    /// observations, masks and the episode's seed.
    #[pyo3(signature = (seed=None))]
    fn reset<'py>(
        &self,
        py: Python<'py>,
        seed: Option<u64>,
    ) -> PyResult<(Bound<'py, PyAny>, Bound<'py, PyAny>, u64)> {
        self.with_env(|s| {
            s.reset(seed);
            let (obs, mask) = observation(py, s).map_err(py_fail)?;
            Ok((obs, mask, s.episode_seed))
        })
    }

    /// Applies one action per agent (illegal ones replaced, see the `actions` module); returns
    /// the observations, masks, team reward, terminated, truncated and, on the step that ends
    /// the episode, its metrics.
    #[allow(clippy::type_complexity)]
    fn step<'py>(
        &self,
        py: Python<'py>,
        actions: Vec<i64>,
    ) -> PyResult<(Bound<'py, PyAny>, Bound<'py, PyAny>, f32, bool, bool, Option<Bound<'py, PyDict>>)> {
        self.with_env(|s| {
            let out = s.step(&actions)?;
            let (obs, mask) = observation(py, s).map_err(py_fail)?;
            let metrics =
                out.metrics.map(|m| metrics_dict(py, &m, self.metric_names)).transpose().map_err(py_fail)?;
            Ok((obs, mask, out.reward, out.terminated, out.truncated, metrics))
        })
    }

    /// Uniformly random legal actions for the current masks, one per agent, drawn by
    /// `random_legal_actions` from stream 1 of the episode seed (so that after `reset(seed)`
    /// they play `evagen baseline`'s random episode of that seed).
    fn sample_actions(&self) -> PyResult<Vec<i64>> {
        self.with_env(|s| {
            let n_actions = s.env.spec().n_actions;
            random_legal_actions(&s.avail, n_actions, &mut s.sampler, &mut s.actions);
            Ok(s.actions.iter().map(|&a| a as i64).collect())
        })
    }

    /// The current observations and masks (new arrays).
    fn observe<'py>(&self, py: Python<'py>) -> PyResult<Observed<'py>> {
        self.with_env(|s| observation(py, s).map_err(py_fail))
    }

    /// The current global state (a new `float32 [state_dim]` array).
    fn state<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        self.with_env(|s| Ok(PyArray1::from_slice(py, &s.state).into_any()))
    }

    /// The current frame, `uint8 [H, W, 3]`.
    fn render<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        let frame = self.with_env(|s| Ok(s.env.render()))?;
        let (w, h) = (frame.width() as usize, frame.height() as usize);
        Ok(PyArray1::from_vec(py, frame.into_raw()).reshape([h, w, 3])?.into_any())
    }

    /// The state to rebuild this env with [`Env::restore`] (for pickling).
    fn snapshot(&self) -> PyResult<Snapshot> {
        self.with_env(|s| Ok(s.snapshot()))
    }

    /// Brings this env, fresh, to where `snapshot` was taken.
    fn restore(&self, snapshot: Snapshot) -> PyResult<()> {
        self.with_env(|s| s.restore(snapshot))
    }

    /// The spec and metric names as a dict.
    fn spec<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        spec_dict(py, &self.spec, self.metric_names)
    }

    /// Illegal actions replaced so far.
    #[getter]
    fn illegal_actions(&self) -> PyResult<u64> {
        self.with_env(|s| Ok(s.illegal))
    }
}
