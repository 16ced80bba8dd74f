//! Environment options (`quadgym_env_core::options`) as Python sees them: [`PyEnvSpec`] (`_core.EnvSpec`) takes
//! a preset and the keyword arguments as Python objects, resolves and validates them once in Rust, and then
//! answers everything Python needs to build the spaces; the envs take the spec itself. Text crosses the
//! boundary only to pickle a spec (`__reduce__`) and for [`PyEnvSpec::config_json`] (Minari's and the
//! recorder's metadata).

use numpy::PyArray1;
use pyo3::IntoPyObjectExt;
use pyo3::prelude::*;
use pyo3::types::{PyBool, PyDict, PyFloat, PyInt, PyList, PyString, PyTuple};
use quadgym_env_core::options::{self, EnvOptions, OPTIONS, OptionUnit, REGISTERED_IDS};
use quadgym_env_core::{EnvConfig, ValidConfig};
use serde::{Deserialize, Serialize};
use serde_json::{Map, Number, Value};

use crate::errors::{Kind, guard, json_error, py_error};

/// A resolved environment: the preset, the options as given over it, and the validated `EnvConfig`. Opaque to
/// Python but for its getters; `QuadEnv(spec)` and `QuadVecEnv(spec, ...)` take it.
#[pyclass(name = "EnvSpec", module = "quadgym._core", frozen)]
#[derive(Clone)]
pub struct PyEnvSpec {
    preset: String,
    options: EnvOptions,
    /// The resolved config, validated once (the envs built from it do not check it again).
    pub config: ValidConfig,
    /// `(old, new)` of each deprecated key that was given.
    deprecated: Vec<(String, String)>,
}

/// The pickled form of an [`PyEnvSpec`] (its deprecation notes were told when it was made).
#[derive(Serialize, Deserialize)]
struct Pickled {
    preset: String,
    options: EnvOptions,
    config: EnvConfig,
}

/// One row of [`option_table`]: `(key, default, doc, unit)`.
type OptionRow<'py> = (&'static str, Bound<'py, PyAny>, &'static str, String);

/// A keyword argument as JSON data: numbers, strings, bools, None, lists, tuples, dicts, numpy scalars and
/// arrays. `key` names the value in errors (`mass_range_kg[1]`, `params.mass_kg`).
fn to_value(py: Python<'_>, key: &str, obj: &Bound<'_, PyAny>) -> PyResult<Value> {
    let bad = |what: &str| {
        let shown = obj
            .repr()
            .map_or_else(|_| "<unprintable>".into(), |r| r.to_string());
        py_error(py, Kind::Config, format!("invalid {key}={shown}; {what}"))
    };
    if obj.is_none() {
        return Ok(Value::Null);
    }
    if let Ok(b) = obj.cast::<PyBool>() {
        return Ok(Value::Bool(b.is_true()));
    }
    if obj.is_instance_of::<PyInt>() {
        if let Ok(i) = obj.extract::<i64>() {
            return Ok(Value::from(i));
        }
        if let Ok(u) = obj.extract::<u64>() {
            return Ok(Value::from(u));
        }
        return Err(bad("expected an integer within 64 bits"));
    }
    if let Ok(f) = obj.cast::<PyFloat>() {
        return Number::from_f64(f.value())
            .map(Value::Number)
            .ok_or_else(|| bad("expected a finite number"));
    }
    if let Ok(s) = obj.cast::<PyString>() {
        return Ok(Value::String(s.to_str()?.to_owned()));
    }
    if let Ok(d) = obj.cast::<PyDict>() {
        let mut map = Map::new();
        for (k, v) in d.iter() {
            let name = k.str()?.to_string();
            let value = to_value(py, &format!("{key}.{name}"), &v)?;
            map.insert(name, value);
        }
        return Ok(Value::Object(map));
    }
    if obj.is_instance_of::<PyList>() || obj.is_instance_of::<PyTuple>() {
        let mut items = Vec::new();
        for (i, v) in obj.try_iter()?.enumerate() {
            items.push(to_value(py, &format!("{key}[{i}]"), &v?)?);
        }
        return Ok(Value::Array(items));
    }
    // numpy arrays and scalars (np.int64 is no int, np.bool_ no bool): their plain Python form.
    if let Ok(tolist) = obj.getattr("tolist")
        && let Ok(plain) = tolist.call0()
        && !plain.is(obj)
    {
        return to_value(py, key, &plain);
    }
    Err(bad(
        "expected a number, string, bool, None, list, tuple, dict or numpy array",
    ))
}

/// JSON data as Python objects (dicts, lists, ints, floats, strings, bools, None).
fn to_py<'py>(py: Python<'py>, value: &Value) -> PyResult<Bound<'py, PyAny>> {
    Ok(match value {
        Value::Null => py.None().into_bound(py),
        Value::Bool(b) => b.into_bound_py_any(py)?,
        Value::Number(n) => {
            if let Some(i) = n.as_i64() {
                i.into_bound_py_any(py)?
            } else if let Some(u) = n.as_u64() {
                u.into_bound_py_any(py)?
            } else {
                n.as_f64().unwrap_or(f64::NAN).into_bound_py_any(py)?
            }
        }
        Value::String(s) => s.into_bound_py_any(py)?,
        Value::Array(items) => {
            let list = PyList::empty(py);
            for v in items {
                list.append(to_py(py, v)?)?;
            }
            list.into_any()
        }
        Value::Object(map) => {
            let dict = PyDict::new(py);
            for (k, v) in map {
                dict.set_item(k, to_py(py, v)?)?;
            }
            dict.into_any()
        }
    })
}

fn serialise_error(py: Python<'_>, e: &serde_json::Error) -> PyErr {
    py_error(
        py,
        Kind::Internal,
        format!("cannot serialise the options: {e}"),
    )
}

/// One observation segment as Python sees it: `(first index, length, content, unit, low, high)`.
type SegmentRow = (usize, usize, &'static str, &'static str, f32, f32);

#[pymethods]
impl PyEnvSpec {
    /// Resolves `kwargs` over preset `preset` (`custom`, `hover`, `track`, `paper-arc`, `robust`); a
    /// `ConfigError` names the key that is unknown, of the wrong type, out of range or without effect.
    #[new]
    #[pyo3(signature = (preset, kwargs=None))]
    fn new(py: Python<'_>, preset: &str, kwargs: Option<&Bound<'_, PyDict>>) -> PyResult<Self> {
        let mut given = Map::new();
        if let Some(kwargs) = kwargs {
            for (k, v) in kwargs.iter() {
                let key = k.str()?.to_string();
                let value = to_value(py, &key, &v)?;
                given.insert(key, value);
            }
        }
        let r = guard(py, || options::resolve_noting(preset, &given))?;
        Ok(Self {
            preset: preset.into(),
            options: r.options,
            config: r.config,
            deprecated: r
                .deprecated
                .into_iter()
                .map(|(o, n)| (o.into(), n.into()))
                .collect(),
        })
    }

    /// The preset under the keyword arguments.
    #[getter]
    fn preset(&self) -> &str {
        &self.preset
    }

    /// `(old, new)` for each deprecated keyword argument given (taken as the new one); Python warns once.
    #[getter]
    fn deprecated(&self) -> Vec<(String, String)> {
        self.deprecated.clone()
    }

    /// The options with the keyword arguments over the preset, as a dict of plain Python values.
    fn options<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        let value = serde_json::to_value(&self.options).map_err(|e| serialise_error(py, &e))?;
        to_py(py, &value)
    }

    /// The action size `n` (the action space is [−1, 1]^n).
    #[getter]
    fn action_size(&self) -> usize {
        self.config.action_size()
    }

    /// The observation size.
    #[getter]
    fn observation_size(&self) -> usize {
        self.config.observation_size()
    }

    /// The control step, s.
    #[getter]
    fn control_dt_secs(&self) -> f64 {
        self.config.scenario.control_dt_secs()
    }

    /// The episode length, s.
    #[getter]
    fn episode_secs(&self) -> f64 {
        self.config.scenario.duration_secs
    }

    /// The episode length in control steps (where the env truncates).
    #[getter]
    fn episode_steps(&self) -> u64 {
        self.config.scenario.control_steps()
    }

    /// `(low, high)` of the observation space, float32.
    fn observation_bounds<'py>(
        &self,
        py: Python<'py>,
    ) -> (Bound<'py, PyArray1<f32>>, Bound<'py, PyArray1<f32>>) {
        let (lo, hi) = self
            .config
            .task
            .observation_bounds(self.config.action_size());
        (PyArray1::from_vec(py, lo), PyArray1::from_vec(py, hi))
    }

    /// The observation's segments: `(first index, length, content, unit, low, high)`.
    fn observation_layout(&self) -> Vec<SegmentRow> {
        self.config
            .task
            .observation_layout(self.config.action_size())
            .into_iter()
            .map(|(start, len, seg)| (start, len, seg.content, seg.unit, seg.low, seg.high))
            .collect()
    }

    /// The resolved `EnvConfig` as JSON (for metadata such as Minari's and the recorder's; not for rebuilding:
    /// pickle the spec instead).
    fn config_json(&self, py: Python<'_>) -> PyResult<String> {
        serde_json::to_string(self.config.config()).map_err(|e| serialise_error(py, &e))
    }

    /// Rebuilds a spec from its pickled form (the output of `__reduce__`).
    #[staticmethod]
    fn _from_pickle(py: Python<'_>, text: &str) -> PyResult<Self> {
        let p: Pickled =
            serde_json::from_str(text).map_err(|e| json_error(py, "pickled EnvSpec", &e))?;
        let config = guard(py, || p.config.validated())?;
        Ok(Self {
            preset: p.preset,
            options: p.options,
            config,
            deprecated: Vec::new(),
        })
    }

    fn __reduce__<'py>(&self, py: Python<'py>) -> PyResult<(Bound<'py, PyAny>, (String,))> {
        let pickled = Pickled {
            preset: self.preset.clone(),
            options: self.options.clone(),
            config: self.config.config().clone(),
        };
        let text = serde_json::to_string(&pickled).map_err(|e| serialise_error(py, &e))?;
        let rebuild = py.get_type::<Self>().getattr("_from_pickle")?;
        Ok((rebuild, (text,)))
    }

    fn __eq__(&self, other: &Bound<'_, PyAny>) -> bool {
        other
            .cast::<Self>()
            .is_ok_and(|o| o.get().config == self.config && o.get().options == self.options)
    }

    fn __repr__(&self) -> String {
        format!(
            "EnvSpec(preset={:?}, observation_size={}, action_size={}, episode_steps={})",
            self.preset,
            self.config.observation_size(),
            self.config.action_size(),
            self.config.scenario.control_steps()
        )
    }
}

/// `(key, default, doc, unit)` of every option in declaration order, the defaults those of preset `preset`;
/// `unit` is the unit (`s`, `m`, ...) or, in parentheses, why the option has none.
#[pyfunction]
#[pyo3(signature = (preset="custom"))]
pub fn option_table<'py>(py: Python<'py>, preset: &str) -> PyResult<Vec<OptionRow<'py>>> {
    let defaults = guard(py, || EnvOptions::preset(preset))?;
    let defaults = serde_json::to_value(&defaults).map_err(|e| serialise_error(py, &e))?;
    OPTIONS
        .iter()
        .map(|o| {
            let unit = match o.unit {
                OptionUnit::Si { unit, .. } => unit.to_string(),
                OptionUnit::None(why) => format!("({why})"),
            };
            Ok((o.key, to_py(py, &defaults[o.key])?, o.doc, unit))
        })
        .collect()
}

/// `(old, new)` of every deprecated option name.
#[pyfunction]
pub fn deprecated_options() -> Vec<(&'static str, &'static str)> {
    OPTIONS
        .iter()
        .filter_map(|o| o.deprecated_key.map(|old| (old, o.key)))
        .collect()
}

/// `(gymnasium id, preset)` of every registered env.
#[pyfunction]
pub fn registered_ids() -> Vec<(&'static str, &'static str)> {
    REGISTERED_IDS.to_vec()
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

/// The thread count of a batch of `num_envs` envs (None: no cap) for `threads` (None: `$QUADGYM_NUM_THREADS`,
/// else the cores), by env-core's one convention (`quadgym_env_core::resolve_threads`).
#[pyfunction]
#[pyo3(signature = (threads=None, num_envs=None))]
pub fn resolve_threads(
    py: Python<'_>,
    threads: Option<&Bound<'_, PyAny>>,
    num_envs: Option<&Bound<'_, PyAny>>,
) -> PyResult<usize> {
    let threads = crate::errors::args::threads(py, threads)?;
    let num_envs = num_envs
        .filter(|n| !n.is_none())
        .map(|n| crate::errors::args::count(py, "num_envs", n))
        .transpose()?;
    guard(py, || {
        quadgym_env_core::resolve_threads(
            threads,
            num_envs.unwrap_or(usize::MAX),
            quadgym_env_core::MIN_ENVS_PER_THREAD,
        )
    })
}
