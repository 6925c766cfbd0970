//! `evagen._native`: the native module of the Python package `evagen` (its pure-Python layer in
//! `python/evagen/` wraps it). A thin front like the CLI: environments come from `evagen-envs`
//! and, with the `policy` feature, trained policies from `evagen`; nothing here steps, acts or
//! validates in a way of its own beyond turning Python values into the library's arguments.
//!
//! Failures are Python exceptions: bad input a `ValueError` (or `TypeError`) with the library's
//! message, and a Rust panic, which no input should cause, a `RuntimeError` rather than
//! pyo3's `PanicException` (see [`guarded`]).

mod actions;
mod batch;
mod options;
#[cfg(feature = "policy")]
mod policy;
mod single;

use std::panic::{AssertUnwindSafe, catch_unwind};
use std::sync::Mutex;

use evagen_envs::{EnvError, EnvSpec, MultiAgentEnv, registry};
use pyo3::exceptions::{PyFileNotFoundError, PyRuntimeError, PyValueError};
use pyo3::prelude::*;
use pyo3::types::PyDict;

/// Why a native call failed, turned into a Python exception by [`Fail::into_py`].
#[derive(Debug, PartialEq)]
enum Fail {
    /// Bad input: `ValueError`.
    Value(String),
    /// Something that is not the caller's fault: `RuntimeError`.
    Runtime(String),
    /// A file or directory that is not there: `FileNotFoundError`.
    #[cfg_attr(not(feature = "policy"), allow(dead_code))]
    Missing(String),
}

impl Fail {
    fn into_py(self) -> PyErr {
        match self {
            Fail::Value(m) => PyValueError::new_err(m),
            Fail::Runtime(m) => PyRuntimeError::new_err(m),
            Fail::Missing(m) => PyFileNotFoundError::new_err(m),
        }
    }
}

impl From<EnvError> for Fail {
    fn from(e: EnvError) -> Fail {
        Fail::Value(e.to_string())
    }
}

/// Runs `f`, turning a panic into [`Fail::Runtime`] (no panic should happen; if one does, the
/// caller's object is left unusable by its poisoned lock rather than in a half-stepped state).
fn guarded<R>(f: impl FnOnce() -> Result<R, Fail>) -> Result<R, Fail> {
    catch_unwind(AssertUnwindSafe(f)).unwrap_or_else(|panic| {
        let what = panic
            .downcast_ref::<&str>()
            .map(|s| s.to_string())
            .or_else(|| panic.downcast_ref::<String>().cloned())
            .unwrap_or_default();
        Err(Fail::Runtime(format!("internal error in evagen (please report it): {what}")))
    })
}

/// Runs `f` on what `lock` guards with the GIL released. Such locks are only ever taken
/// without the GIL, so a thread waiting for one never blocks a thread that waits for the GIL.
fn detached<T: Send, R: Send>(
    py: Python<'_>,
    lock: &Mutex<T>,
    f: impl FnOnce(&mut T) -> Result<R, Fail> + Send,
) -> PyResult<R> {
    py.detach(|| {
        guarded(|| {
            let mut value = lock.lock().map_err(poisoned)?;
            f(&mut value)
        })
    })
    .map_err(Fail::into_py)
}

/// The error of a lock that an earlier internal error poisoned.
fn poisoned<T>(_: T) -> Fail {
    Fail::Runtime("this object is unusable after an earlier internal error; build a new one".into())
}

/// `count` environments `name` built with `options` (a JSON object of env options).
fn build_envs(name: &str, options: Option<&str>, count: usize) -> Result<Vec<Box<dyn MultiAgentEnv>>, Fail> {
    let options = options::parse(options.unwrap_or("{}")).map_err(Fail::Value)?;
    (0..count).map(|_| registry::make_env_with(name, &options).map_err(Fail::from)).collect()
}

/// A spec and metric names as a Python dict.
fn spec_dict<'py>(py: Python<'py>, spec: &EnvSpec, metrics: &[&str]) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    d.set_item("name", &spec.name)?;
    d.set_item("n_agents", spec.n_agents)?;
    d.set_item("obs_dim", spec.obs_dim)?;
    d.set_item("state_dim", spec.state_dim)?;
    d.set_item("n_actions", spec.n_actions)?;
    d.set_item("episode_limit", spec.episode_limit)?;
    d.set_item("metrics", metrics.to_vec())?;
    Ok(d)
}

/// Every registered environment name, suite by suite.
#[pyfunction]
fn names() -> Vec<String> {
    registry::names()
}

/// The spec of environment `name` (built with `options`, a JSON object) as a dict.
#[pyfunction]
#[pyo3(signature = (name, options=None))]
fn spec<'py>(py: Python<'py>, name: &str, options: Option<&str>) -> PyResult<Bound<'py, PyDict>> {
    let env = guarded(|| build_envs(name, options, 1)).map_err(Fail::into_py)?;
    spec_dict(py, env[0].spec(), env[0].metric_names())
}

/// Whether this build has `Policy` (the `policy` cargo feature).
#[pyfunction]
fn has_policy() -> bool {
    cfg!(feature = "policy")
}

/// The native module.
#[pymodule]
fn _native(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_function(wrap_pyfunction!(names, m)?)?;
    m.add_function(wrap_pyfunction!(spec, m)?)?;
    m.add_function(wrap_pyfunction!(has_policy, m)?)?;
    m.add_function(wrap_pyfunction!(batch::rust_rollout, m)?)?;
    m.add_class::<batch::VecEnv>()?;
    m.add_class::<single::Env>()?;
    #[cfg(feature = "policy")]
    m.add_class::<policy::Policy>()?;
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_panic_becomes_a_runtime_failure() {
        let out: Result<(), Fail> = guarded(|| panic!("boom"));
        assert_eq!(out, Err(Fail::Runtime("internal error in evagen (please report it): boom".into())));
        assert_eq!(guarded(|| Ok(3)), Ok(3));
    }

    #[test]
    fn unknown_names_and_options_are_value_failures() {
        let msg = |r: Result<Vec<Box<dyn MultiAgentEnv>>, Fail>| match r {
            Err(Fail::Value(m)) => m,
            _ => panic!("expected a value failure"),
        };
        let m = msg(build_envs("pass/GDU", None, 1));
        assert!(m.contains("did you mean `pass/GUD`"), "{m}");
        let m = msg(build_envs("3m/CBC", Some(r#"{"combat.colisions": "push"}"#), 1));
        assert!(m.contains("colisions") && m.contains("collisions"), "{m}");
        let m = msg(build_envs("3m/CBC", Some(r#"{"combat": {"collisions": "push"}}"#), 1));
        assert!(m.contains("not simulated by this build"), "{m}");
        assert_eq!(
            build_envs("3m/CBC", Some(r#"{"combat": {"enemy_ai": "retarget"}}"#), 2).unwrap().len(),
            2
        );
    }
}
