//! `quadgym._core.QuadVecEnv`: the batched environment of `quadgym_baselines::vector`, one Rust call per step
//! with the GIL released.

use numpy::{
    PyArray1, PyArray2, PyArrayMethods, PyReadonlyArray1, PyReadonlyArray2, PyUntypedArrayMethods,
};
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyList};
use quadgym_baselines::env::EnvConfig;
use quadgym_baselines::vector::{AutoresetMode, VecOutput, VecQuadEnv};

use crate::errors::{Kind, guard, guard_detached, json_error, py_error};

/// `num_envs` environments of one config.
#[pyclass(name = "QuadVecEnv", module = "quadgym._core")]
pub struct PyQuadVecEnv(VecQuadEnv);

type StepTuple<'py> = (
    Bound<'py, PyArray2<f32>>,
    Bound<'py, PyArray1<f64>>,
    Bound<'py, PyArray1<bool>>,
    Bound<'py, PyArray1<bool>>,
    Bound<'py, PyDict>,
    Bound<'py, PyList>,
    Bound<'py, PyList>,
);

fn to_python(py: Python<'_>, out: VecOutput, n: usize, obs_size: usize) -> PyResult<StepTuple<'_>> {
    let obs = PyArray1::from_vec(py, out.observations).reshape([n, obs_size])?;
    let terms = PyDict::new(py);
    for (k, name) in ["tracking", "effort", "smoothness", "alive", "crash"]
        .iter()
        .enumerate()
    {
        terms.set_item(*name, PyArray1::from_slice(py, &out.terms[k]))?;
    }
    // Only the terminated envs: (index, reason).
    let reasons = PyList::empty(py);
    for (i, r) in out.reasons.iter().enumerate() {
        if let Some(r) = r {
            reasons.append((i, r.name()))?;
        }
    }
    let finals = PyList::empty(py);
    for (i, o) in out.final_observations {
        finals.append((i, PyArray1::from_vec(py, o)))?;
    }
    Ok((
        obs,
        PyArray1::from_vec(py, out.rewards),
        PyArray1::from_vec(py, out.terminated),
        PyArray1::from_vec(py, out.truncated),
        terms,
        reasons,
        finals,
    ))
}

#[pymethods]
impl PyQuadVecEnv {
    /// From an `EnvConfig` JSON; `same_step` selects stable-baselines3's autoreset (else gymnasium's NEXT_STEP).
    #[new]
    #[pyo3(signature = (config_json, num_envs, threads, same_step=false))]
    fn new(
        py: Python<'_>,
        config_json: &str,
        num_envs: usize,
        threads: usize,
        same_step: bool,
    ) -> PyResult<Self> {
        let config: EnvConfig = serde_json::from_str(config_json)
            .map_err(|e| json_error(py, "environment config", &e))?;
        let mode = if same_step {
            AutoresetMode::SameStep
        } else {
            AutoresetMode::NextStep
        };
        guard(py, || VecQuadEnv::new(&config, num_envs, threads, mode)).map(Self)
    }

    #[getter]
    fn num_envs(&self) -> usize {
        self.0.num_envs()
    }

    #[getter]
    fn threads(&self) -> usize {
        self.0.threads()
    }

    /// Resets the envs in `mask` (all if None); env i gets `seed + i`.
    /// Returns `(obs, rewards, terminated, truncated, reward_terms, reasons, final_observations)`.
    #[pyo3(signature = (seed=None, mask=None))]
    fn reset<'py>(
        &mut self,
        py: Python<'py>,
        seed: Option<u64>,
        mask: Option<PyReadonlyArray1<'py, bool>>,
    ) -> PyResult<StepTuple<'py>> {
        let mask: Option<Vec<bool>> = match mask {
            Some(m) => Some(m.as_slice()?.to_vec()),
            None => None,
        };
        let (n, o) = (self.0.num_envs(), self.0.observation_size());
        let env = &mut self.0;
        let out = guard_detached(py, || env.reset(seed, mask.as_deref()))?;
        to_python(py, out, n, o)
    }

    /// Steps every env with its row of `actions` (num_envs, action_size), float64, GIL released.
    fn step<'py>(
        &mut self,
        py: Python<'py>,
        actions: PyReadonlyArray2<'py, f64>,
    ) -> PyResult<StepTuple<'py>> {
        let (n, a, o) = (
            self.0.num_envs(),
            self.0.action_size(),
            self.0.observation_size(),
        );
        if actions.shape() != [n, a] {
            return Err(py_error(
                py,
                Kind::Action,
                format!(
                    "actions must have shape ({n}, {a}), got {:?}",
                    actions.shape()
                ),
            ));
        }
        let flat: Vec<f64> = match actions.as_slice() {
            Ok(s) => s.to_vec(),
            Err(_) => actions.as_array().iter().copied().collect(),
        };
        let env = &mut self.0;
        let out = guard_detached(py, || env.step(&flat))?;
        to_python(py, out, n, o)
    }

    /// Expert `name`'s action for every env, (num_envs, action_size) float32.
    fn expert_actions<'py>(
        &mut self,
        py: Python<'py>,
        name: &str,
    ) -> PyResult<Bound<'py, PyArray2<f32>>> {
        let (n, a) = (self.0.num_envs(), self.0.action_size());
        let flat = guard(py, || self.0.expert_actions(name))?;
        #[allow(clippy::cast_possible_truncation)]
        let v: Vec<f32> = flat.iter().map(|x| *x as f32).collect();
        PyArray1::from_vec(py, v).reshape([n, a])
    }

    /// States of every env, (num_envs, 12).
    fn states<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray2<f64>>> {
        let n = self.0.num_envs();
        let mut flat = Vec::with_capacity(n * 12);
        for i in 0..n {
            let s = self
                .0
                .with_env(i, quadgym_baselines::env::QuadEnv::state)
                .flatten()
                .unwrap_or_default();
            flat.extend_from_slice(&s.to_array());
        }
        PyArray1::from_vec(py, flat).reshape([n, 12])
    }
}
