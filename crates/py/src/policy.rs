//! `_native.Policy`: a trained run acting from Python through [`evagen::policy::Policy`] (the
//! evaluation's own acting code), with the GIL released while it acts.

use std::path::PathBuf;
use std::sync::Mutex;

use evagen::Error;
use evagen::EvalPolicy;
use evagen::envs::EnvSpec;
use numpy::{PyArray1, PyArrayMethods, PyReadonlyArray1, PyReadonlyArray3, PyUntypedArrayMethods};
use pyo3::prelude::*;
use pyo3::types::PyDict;

use crate::{Fail, detached, guarded, spec_dict};

impl From<Error> for Fail {
    fn from(e: Error) -> Fail {
        match e {
            Error::NotARun(_) | Error::Io { .. } => Fail::Missing(e.to_string()),
            Error::NonFiniteLoss { .. } | Error::RunLocked(_) | Error::RunExists(_) => {
                Fail::Runtime(e.to_string())
            }
            _ => Fail::Value(e.to_string()),
        }
    }
}

/// The actor of a trained run (`evagen.Policy` wraps it).
#[pyclass(module = "evagen._native", frozen)]
pub struct Policy {
    inner: Mutex<evagen::policy::Policy>,
    spec: EnvSpec,
    metric_names: Vec<&'static str>,
    /// env, env options (JSON), algorithm label, run seed, env steps, eval seed.
    about: (String, String, String, u64, u64, u64),
}

impl Policy {
    /// Runs `f` on the policy with the GIL released ([`detached`]).
    fn with_policy<R: Send>(
        &self,
        py: Python<'_>,
        f: impl FnOnce(&mut evagen::policy::Policy) -> Result<R, Fail> + Send,
    ) -> PyResult<R> {
        detached(py, &self.inner, f)
    }
}

#[pymethods]
impl Policy {
    /// The run in `run_dir` at its checkpoint of `checkpoint` env steps (default: the newest).
    #[new]
    #[pyo3(signature = (run_dir, checkpoint=None))]
    fn load(py: Python<'_>, run_dir: PathBuf, checkpoint: Option<u64>) -> PyResult<Policy> {
        let load = || {
            let policy = evagen::policy::Policy::load(&run_dir, checkpoint)?;
            let c = policy.config();
            let options = serde_json::to_string(&c.env_options())
                .map_err(|e| Fail::Runtime(format!("cannot encode the env options: {e}")))?;
            let env = evagen::envs::make_env_with(&c.env, &c.env_options())?;
            let about = (c.env.clone(), options, c.label(), c.seed, policy.env_steps(), policy.eval_seed());
            Ok((policy, env.metric_names().to_vec(), about))
        };
        let (policy, metric_names, about) = py.detach(|| guarded(load)).map_err(Fail::into_py)?;
        let spec = policy.spec().clone();
        Ok(Policy { inner: Mutex::new(policy), spec, metric_names, about })
    }

    /// Actions `int64 [E, N]` for observations `float32 [E, N, obs_dim]` under masks
    /// `bool [E, N, n_actions]`: greedy if `deterministic`, else sampled; `episode_start`
    /// (`bool [E]`) marks envs whose observation begins an episode.
    #[pyo3(signature = (obs, action_mask, deterministic=true, episode_start=None))]
    fn act<'py>(
        &self,
        py: Python<'py>,
        obs: PyReadonlyArray3<'py, f32>,
        action_mask: PyReadonlyArray3<'py, bool>,
        deterministic: bool,
        episode_start: Option<PyReadonlyArray1<'py, bool>>,
    ) -> PyResult<Bound<'py, PyAny>> {
        let s = &self.spec;
        let envs = obs.shape()[0];
        let shape_error = |what: &str, got: &[usize], want: [usize; 3]| {
            Fail::Value(format!("{what} must have shape {want:?}, got {got:?}")).into_py()
        };
        if obs.shape()[1..] != [s.n_agents, s.obs_dim] {
            return Err(shape_error("obs", obs.shape(), [envs, s.n_agents, s.obs_dim]));
        }
        if action_mask.shape() != [envs, s.n_agents, s.n_actions] {
            return Err(shape_error("action_mask", action_mask.shape(), [envs, s.n_agents, s.n_actions]));
        }
        let obs: Vec<f32> = obs.as_array().iter().copied().collect();
        let mask: Vec<bool> = action_mask.as_array().iter().copied().collect();
        let starts: Option<Vec<bool>> = episode_start.map(|a| a.as_array().iter().copied().collect());
        let policy = if deterministic { EvalPolicy::Greedy } else { EvalPolicy::Sample };
        let actions = self.with_policy(py, move |p| {
            let actions = p.act(&obs, &mask, starts.as_deref(), policy)?;
            Ok(actions.iter().map(|&a| a as i64).collect::<Vec<i64>>())
        })?;
        Ok(PyArray1::from_vec(py, actions).reshape([envs, s.n_agents])?.into_any())
    }

    /// Forgets the acting state (recurrent state, noise and action streams): the next `act`
    /// starts as `evagen eval` does.
    fn reset(&self, py: Python<'_>) -> PyResult<()> {
        self.with_policy(py, |p| {
            p.reset();
            Ok(())
        })
    }

    /// What the run is: env, env_options (JSON), algo, seed, env_steps, eval_seed and the spec.
    fn about<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let (env, options, algo, seed, env_steps, eval_seed) = &self.about;
        let d = PyDict::new(py);
        d.set_item("env", env)?;
        d.set_item("env_options", options)?;
        d.set_item("algo", algo)?;
        d.set_item("seed", seed)?;
        d.set_item("env_steps", env_steps)?;
        d.set_item("eval_seed", eval_seed)?;
        d.set_item("spec", spec_dict(py, &self.spec, &self.metric_names)?)?;
        Ok(d)
    }
}
