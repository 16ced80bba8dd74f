//! `quadgym._core.QuadEnv`: the Rust environment of `quadgym_env_core::env` with the experts of
//! `quadgym_baselines`, with numpy at the edge.

use std::sync::{Arc, Mutex};

use numpy::{PyArray1, PyArrayMethods};
use pyo3::prelude::*;
use pyo3::types::PyDict;
use quadgym_baselines::PaperExperts;
use quadgym_env_core::{EnvSnapshot, QuadEnv};

use crate::errors::{guard, json_error};
use crate::options::PyEnvSpec;
use crate::record::{Feed, warn};

/// One environment, built from a resolved `EnvSpec` (see `quadgym/envs.py`). The second field is the
/// recorder attached by `attach_recorder` (`quadgym.wrappers.RecordEpisode`).
#[pyclass(name = "QuadEnv", module = "quadgym._core")]
pub struct PyQuadEnv(pub QuadEnv, Mutex<Option<Feed>>);

impl PyQuadEnv {
    fn feed(&self) -> std::sync::MutexGuard<'_, Option<Feed>> {
        // A poisoned lock only means a panic elsewhere was caught; the feed itself is still consistent.
        self.1
            .lock()
            .unwrap_or_else(std::sync::PoisonError::into_inner)
    }
}

#[pymethods]
impl PyQuadEnv {
    #[new]
    fn new(py: Python<'_>, spec: PyRef<'_, PyEnvSpec>) -> PyResult<Self> {
        let config = spec.config.clone();
        guard(py, || QuadEnv::from_valid(config, Arc::new(PaperExperts)))
            .map(|e| Self(e, Mutex::new(None)))
    }

    /// Rebuilds an env from `snapshot_json()` output.
    #[staticmethod]
    fn from_snapshot_json(py: Python<'_>, snapshot_json: &str) -> PyResult<Self> {
        let snapshot: EnvSnapshot =
            serde_json::from_str(snapshot_json).map_err(|e| json_error(py, "snapshot", &e))?;
        guard(py, || {
            QuadEnv::from_snapshot(&snapshot, Arc::new(PaperExperts))
        })
        .map(|e| Self(e, Mutex::new(None)))
    }

    /// The env's identity (config, generator position, episode seed and actions) as JSON.
    fn snapshot_json(&self, py: Python<'_>) -> PyResult<String> {
        serde_json::to_string(&self.0.snapshot()).map_err(|e| json_error(py, "snapshot", &e))
    }

    /// The config as JSON.
    fn config_json(&self, py: Python<'_>) -> PyResult<String> {
        serde_json::to_string(self.0.config()).map_err(|e| json_error(py, "environment config", &e))
    }

    #[getter]
    fn action_size(&self) -> usize {
        self.0.action_size()
    }

    #[getter]
    fn observation_size(&self) -> usize {
        self.0.observation_size()
    }

    /// (low, high) of the observation space, float32.
    fn observation_bounds<'py>(
        &self,
        py: Python<'py>,
    ) -> (Bound<'py, PyArray1<f32>>, Bound<'py, PyArray1<f32>>) {
        let (lo, hi) = self
            .0
            .config()
            .task
            .observation_bounds(self.0.action_size());
        (PyArray1::from_vec(py, lo), PyArray1::from_vec(py, hi))
    }

    /// Starts an episode; returns a fresh float32 observation.
    #[pyo3(signature = (seed=None))]
    fn reset<'py>(
        &mut self,
        py: Python<'py>,
        seed: Option<&Bound<'py, PyAny>>,
    ) -> PyResult<Bound<'py, PyArray1<f32>>> {
        let seed = crate::errors::args::seed(py, seed, "")?;
        let obs = guard(py, || self.0.reset(seed))?;
        if let Some(feed) = self.feed().as_mut() {
            feed.begin(0, self.0.config(), self.0.probe().as_ref(), None);
            warn(py, feed)?;
        }
        Ok(PyArray1::from_vec(py, obs))
    }

    /// One control step: `(obs, reward, terminated, truncated, reward_terms, termination_reason)`.
    /// `action` is a 1-D float32 or float64 array; its length and finiteness are checked here.
    #[allow(clippy::type_complexity)]
    fn step<'py>(
        &mut self,
        py: Python<'py>,
        action: &Bound<'py, PyAny>,
    ) -> PyResult<(
        Bound<'py, PyArray1<f32>>,
        f64,
        bool,
        bool,
        Bound<'py, PyDict>,
        Option<&'static str>,
    )> {
        let mut widened = Vec::new();
        let r = if let Ok(a) = action.cast::<PyArray1<f64>>() {
            let view = a.readonly();
            // A strided view (a[::2]) has no slice: it is copied.
            if let Ok(slice) = view.as_slice() {
                guard(py, || self.0.step(slice))?
            } else {
                widened.extend(view.as_array().iter().copied());
                guard(py, || self.0.step(&widened))?
            }
        } else if let Ok(a) = action.cast::<PyArray1<f32>>() {
            let view = a.readonly();
            widened.extend(view.as_array().iter().map(|v| f64::from(*v)));
            guard(py, || self.0.step(&widened))?
        } else {
            return Err(crate::errors::py_error(
                py,
                crate::errors::Kind::Action,
                format!(
                    "action must be a 1-D float32 or float64 array of shape ({},)",
                    self.0.action_size()
                ),
            ));
        };
        if let Some(feed) = self.feed().as_mut() {
            feed.step(
                0,
                self.0.probe().as_ref(),
                r.terms,
                r.terminated || r.truncated,
            );
            warn(py, feed)?;
        }
        let terms = PyDict::new(py);
        for (name, value) in r.terms.named() {
            terms.set_item(name, value)?;
        }
        Ok((
            PyArray1::from_vec(py, r.observation),
            r.reward,
            r.terminated,
            r.truncated,
            terms,
            r.reason
                .map(quadgym_env_core::task::TerminationReason::name),
        ))
    }

    /// Records every episode from the next reset on (`quadgym.wrappers.RecordEpisode`); replaces (and
    /// finishes) a recorder attached before. `record` is a dict of `record::RECORD_KEYS` (no `envs`), checked
    /// here.
    #[pyo3(signature = (record, *, run_id="quadgym"))]
    fn attach_recorder(
        &self,
        py: Python<'_>,
        record: &Bound<'_, PyAny>,
        run_id: &str,
    ) -> PyResult<()> {
        let request = crate::record::request(py, record, run_id, false)?;
        let dt = self.0.config().scenario.control_dt_secs();
        let feed = crate::record::open(py, request.targets, dt, &request.label, true)?;
        let old = self.feed().replace(feed);
        finish(py, old)
    }

    /// Writes the open episode, completes the files and detaches the recorder. Raises
    /// `quadgym.errors.RecordingError` if the files could not be completed; a no-op without a recorder.
    fn detach_recorder(&self, py: Python<'_>) -> PyResult<()> {
        let old = self.feed().take();
        finish(py, old)
    }

    /// A fresh copy of the state (x, y, z, θ, φ, ψ, ẋ, ẏ, ż, θ̇, φ̇, ψ̇), or `None` before the first reset.
    #[getter]
    fn state<'py>(&self, py: Python<'py>) -> Option<Bound<'py, PyArray1<f64>>> {
        self.0
            .state()
            .map(|s| PyArray1::from_vec(py, s.to_array().to_vec()))
    }

    /// The rotor speeds Ω1..Ω4 (full model), or `None` before the first reset.
    #[getter]
    fn rotor_speeds<'py>(&self, py: Python<'py>) -> Option<Bound<'py, PyArray1<f64>>> {
        self.0
            .state()
            .map(|s| PyArray1::from_vec(py, s.rotor_speeds_radps.to_vec()))
    }

    /// The plant input (u3, u4, u5, u6) the last step applied.
    #[getter]
    fn last_input<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        PyArray1::from_vec(py, self.0.last_input().to_array().to_vec())
    }

    /// The reference now: position (3), velocity (3), acceleration (3), yaw, yaw rate, yaw acceleration.
    #[getter]
    fn reference<'py>(&self, py: Python<'py>) -> Option<Bound<'py, PyArray1<f64>>> {
        self.0
            .reference_now()
            .map(|r| PyArray1::from_vec(py, crate::experts::reference_to_vec(&r)))
    }

    #[getter]
    fn time_secs(&self) -> f64 {
        self.0.time_secs()
    }

    #[getter]
    fn episode_seed(&self) -> Option<u64> {
        self.0.episode_seed()
    }

    #[getter]
    fn plant_mass_kg(&self) -> Option<f64> {
        self.0.plant_mass_kg()
    }

    /// This episode's (action, observation) delays in control steps; `None` without delays or before a reset.
    #[getter]
    fn delays(&self) -> Option<(usize, usize)> {
        if !self.0.config().delays.any() {
            return None;
        }
        self.0
            .probe()
            .map(|p| (p.action_delay_steps, p.observation_delay_steps))
    }

    #[getter]
    fn wind_force<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        PyArray1::from_vec(py, self.0.wind_force_in_world_n().to_vec())
    }

    /// The command of expert `name` in this env's action mode, float32 in [−1, 1].
    fn expert_action<'py>(
        &mut self,
        py: Python<'py>,
        name: &str,
    ) -> PyResult<Bound<'py, PyArray1<f32>>> {
        let a = guard(py, || self.0.expert_action(name))?;
        #[allow(clippy::cast_possible_truncation)]
        let a32: Vec<f32> = a.iter().map(|v| *v as f32).collect();
        Ok(PyArray1::from_vec(py, a32))
    }
}

/// Finishes a detached feed, reporting its error.
pub fn finish(py: Python<'_>, feed: Option<Feed>) -> PyResult<()> {
    match feed {
        Some(mut feed) => feed.finish().map_err(|e| {
            crate::errors::py_error(py, crate::errors::Kind::Recording, e.to_string())
        }),
        None => Ok(()),
    }
}
