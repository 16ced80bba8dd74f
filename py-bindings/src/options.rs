//! Environment options (`quadgym_env_core::options`): Python hands its keyword arguments over as JSON and gets
//! back the resolved options and the config; the defaults and the per-option docs come from here too.

use numpy::PyArray1;
use pyo3::prelude::*;
use quadgym_env_core::EnvConfig;
use quadgym_env_core::options::{self, EnvOptions, OPTION_DOCS};
use serde_json::{Map, Value};

use crate::errors::{Kind, guard, json_error, py_error};

/// `(options_json, config_json)` for preset `preset` with the keyword arguments `given_json` (a JSON object)
/// laid over it; a `ConfigError` naming the key otherwise.
#[pyfunction]
pub fn resolve_options(
    py: Python<'_>,
    preset: &str,
    given_json: &str,
) -> PyResult<(String, String)> {
    let given: Map<String, Value> =
        serde_json::from_str(given_json).map_err(|e| json_error(py, "keyword arguments", &e))?;
    let (options, config) = guard(py, || options::resolve(preset, &given))?;
    let to_json = |v: serde_json::Result<String>| {
        v.map_err(|e| {
            py_error(
                py,
                Kind::Internal,
                format!("cannot serialise the options: {e}"),
            )
        })
    };
    Ok((
        to_json(serde_json::to_string(&options))?,
        to_json(serde_json::to_string(&config))?,
    ))
}

/// The options of `preset` before any keyword argument, as JSON.
#[pyfunction]
pub fn option_defaults(py: Python<'_>, preset: &str) -> PyResult<String> {
    let options = guard(py, || EnvOptions::preset(preset))?;
    serde_json::to_string(&options).map_err(|e| {
        py_error(
            py,
            Kind::Internal,
            format!("cannot serialise the options: {e}"),
        )
    })
}

/// `(key, doc)` of every option, in their documented order.
#[pyfunction]
pub fn option_docs() -> Vec<(&'static str, &'static str)> {
    OPTION_DOCS.to_vec()
}

/// `(option value, action size, meaning)` of every action mode (`quadgym_env_core::options::action_mode_docs`).
#[pyfunction]
pub fn action_mode_docs() -> Vec<(String, usize, String)> {
    options::action_mode_docs()
}

/// The observation's segments with symbolic sizes: `(index range, content, unit, bound)` rows
/// (`quadgym_env_core::task::observation_layout_doc`).
#[pyfunction]
pub fn observation_layout_doc() -> Vec<(String, &'static str, &'static str, String)> {
    quadgym_env_core::task::observation_layout_doc()
}

/// One observation segment as Python sees it: `(first index, length, content, unit, low, high)`.
type SegmentRow = (usize, usize, &'static str, &'static str, f32, f32);

/// The observation's segments for a config.
#[pyfunction]
pub fn observation_layout(py: Python<'_>, config_json: &str) -> PyResult<Vec<SegmentRow>> {
    let config: EnvConfig =
        serde_json::from_str(config_json).map_err(|e| json_error(py, "environment config", &e))?;
    Ok(config
        .task
        .observation_layout(config.action_mode.size())
        .into_iter()
        .map(|(start, len, seg)| (start, len, seg.content, seg.unit, seg.low, seg.high))
        .collect())
}

/// Action size and the observation bounds (low, high).
type Spaces<'py> = (usize, Bound<'py, PyArray1<f32>>, Bound<'py, PyArray1<f32>>);

/// `(action_size, low, high)` of the spaces of a config: the action is in [−1, 1]^n, the observation in
/// [low, high].
#[pyfunction]
pub fn env_spaces<'py>(py: Python<'py>, config_json: &str) -> PyResult<Spaces<'py>> {
    let config: EnvConfig =
        serde_json::from_str(config_json).map_err(|e| json_error(py, "environment config", &e))?;
    let n = config.action_mode.size();
    let (lo, hi) = config.task.observation_bounds(n);
    Ok((n, PyArray1::from_vec(py, lo), PyArray1::from_vec(py, hi)))
}

/// The thread count of a batch of `num_envs` envs (None: no cap) for `threads` (None: `$QUADGYM_NUM_THREADS`,
/// else the cores), by env-core's one convention (`quadgym_env_core::resolve_threads`).
#[pyfunction]
#[pyo3(signature = (threads=None, num_envs=None))]
pub fn resolve_threads(
    py: Python<'_>,
    threads: Option<usize>,
    num_envs: Option<usize>,
) -> PyResult<usize> {
    guard(py, || {
        quadgym_env_core::resolve_threads(
            threads,
            num_envs.unwrap_or(usize::MAX),
            quadgym_env_core::MIN_ENVS_PER_THREAD,
        )
    })
}
