//! The one error adapter: every Rust error and every caught panic becomes an exception of the Python hierarchy
//! in `quadgym.errors` (`QuadgymError` and its subclasses), never a `PanicException`.

use std::panic::{AssertUnwindSafe, catch_unwind};

use pyo3::exceptions::PyRuntimeError;
use pyo3::prelude::*;
use quadgym_baselines::Error as BaselinesError;
use quadgym_env_core::Error as EnvError;

/// The Python exception classes, by name in `quadgym.errors`.
#[derive(Clone, Copy, Debug)]
pub enum Kind {
    /// `ConfigError(QuadgymError, ValueError)`.
    Config,
    /// `ActionError(QuadgymError, ValueError)`.
    Action,
    /// `ResetNeededError(QuadgymError, RuntimeError)`.
    ResetNeededError,
    /// `SimulationError(QuadgymError, RuntimeError)`.
    Simulation,
    /// `InternalError(QuadgymError)`: a caught Rust panic.
    Internal,
    /// `RecordingError(QuadgymError, OSError)`: a log file, viewer, results file or plot cannot be written.
    Recording,
    /// `LogFileError(QuadgymError, ValueError)`: a log file cannot be read back (damaged, not of its format).
    LogFile,
}

impl Kind {
    fn class_name(self) -> &'static str {
        match self {
            Self::Config => "ConfigError",
            Self::Action => "ActionError",
            Self::ResetNeededError => "ResetNeededError",
            Self::Simulation => "SimulationError",
            Self::Internal => "InternalError",
            Self::Recording => "RecordingError",
            Self::LogFile => "LogFileError",
        }
    }
}

/// Builds the Python exception of `kind` with `message`.
pub fn py_error(py: Python<'_>, kind: Kind, message: String) -> PyErr {
    let class = py
        .import("quadgym.errors")
        .and_then(|m| m.getattr(kind.class_name()));
    match class {
        Ok(class) => match class.call1((message.clone(),)) {
            Ok(instance) => PyErr::from_value(instance),
            Err(e) => e,
        },
        Err(_) => PyRuntimeError::new_err(message),
    }
}

fn env_kind(e: &EnvError) -> Kind {
    match e.root() {
        EnvError::ActionShape { .. }
        | EnvError::NonFiniteAction { .. }
        | EnvError::BatchShape { .. } => Kind::Action,
        EnvError::NotReset | EnvError::EpisodeOver => Kind::ResetNeededError,
        EnvError::NonFinite { .. } | EnvError::ThreadPool { .. } => Kind::Simulation,
        EnvError::Expert { bad_input, .. } => {
            if *bad_input {
                Kind::Config
            } else {
                Kind::Simulation
            }
        }
        // A file that cannot be read is bad input, like a bad config value.
        EnvError::InvalidParameter { .. }
        | EnvError::InvalidConfig { .. }
        | EnvError::Toml { .. }
        | EnvError::Serialise { .. }
        | EnvError::Io { .. }
        | EnvError::UnknownPreset { .. }
        | EnvError::UnsupportedCommand { .. }
        | EnvError::BatchSize { .. }
        | EnvError::InvalidMode { .. }
        | EnvError::InvalidOption { .. }
        | EnvError::UnknownExpert { .. }
        | EnvError::Codegen { .. }
        | EnvError::Batch { .. } => Kind::Config,
    }
}

/// The exception class of an error. A batch error takes the class of the failing env's own error, so the same
/// failure raises the same class from the scalar and the vector env.
pub fn kind_of(e: &BaselinesError) -> Kind {
    match e {
        BaselinesError::NonFiniteCommand { .. } => Kind::Simulation,
        // An output that cannot be written is an OS-level failure: `RecordingError` is the `OSError` class.
        BaselinesError::Io { .. } | BaselinesError::Plot { .. } | BaselinesError::Csv { .. } => {
            Kind::Recording
        }
        BaselinesError::Env(inner) => env_kind(inner),
        // A NaN state or reference handed to an expert is bad input, like a bad config value.
        BaselinesError::NonFiniteInput { .. }
        | BaselinesError::InvalidConfig { .. }
        | BaselinesError::InvalidPpo { .. }
        | BaselinesError::InvalidFuzzy { .. }
        | BaselinesError::UnknownController { .. }
        | BaselinesError::InvalidArgument { .. }
        | BaselinesError::Toml { .. } => Kind::Config,
    }
}

/// Runs `f`, turning its error (of env-core or baselines) and any panic into the documented Python exceptions.
pub fn guard<T, E: Into<BaselinesError>>(
    py: Python<'_>,
    f: impl FnOnce() -> Result<T, E>,
) -> PyResult<T> {
    convert(
        py,
        catch_unwind(AssertUnwindSafe(|| f().map_err(Into::into))),
    )
}

/// Like [`guard`], with the GIL released while `f` runs (`py.detach`).
pub fn guard_detached<T: Send, E: Into<BaselinesError>>(
    py: Python<'_>,
    f: impl FnOnce() -> Result<T, E> + Send,
) -> PyResult<T> {
    let result = py.detach(|| catch_unwind(AssertUnwindSafe(|| f().map_err(Into::into))));
    convert(py, result)
}

fn convert<T>(
    py: Python<'_>,
    result: std::thread::Result<Result<T, BaselinesError>>,
) -> PyResult<T> {
    match result {
        Ok(Ok(v)) => Ok(v),
        Ok(Err(e)) => Err(py_error(py, kind_of(&e), e.to_string())),
        Err(panic) => {
            let detail = panic
                .downcast_ref::<&str>()
                .map(ToString::to_string)
                .or_else(|| panic.downcast_ref::<String>().cloned())
                .unwrap_or_else(|| "unknown panic".into());
            Err(py_error(
                py,
                Kind::Internal,
                format!("internal error (a Rust panic was caught): {detail}"),
            ))
        }
    }
}

/// A config error from a JSON (de)serialisation failure.
pub fn json_error(py: Python<'_>, what: &str, e: &serde_json::Error) -> PyErr {
    py_error(py, Kind::Config, format!("invalid {what}: {e}"))
}

/// The call-level arguments of the envs, checked once, here: Python hands them over as it got them.
pub mod args {
    use numpy::{PyArray1, PyArrayMethods, PyUntypedArrayMethods};
    use pyo3::prelude::*;
    use pyo3::types::PyBool;

    use super::{Kind, py_error};

    fn shown(obj: &Bound<'_, PyAny>) -> String {
        obj.repr()
            .map_or_else(|_| "<unprintable>".into(), |r| r.to_string())
    }

    /// A non-negative integer (Python or numpy), not a bool.
    fn natural(obj: &Bound<'_, PyAny>) -> Option<u64> {
        if obj.is_instance_of::<PyBool>() {
            return None;
        }
        obj.extract::<u64>().ok()
    }

    /// A seed in [0, 2**64), or None; `note` ends the error (what the seed does).
    ///
    /// # Errors
    /// `ConfigError` naming the value.
    pub fn seed(
        py: Python<'_>,
        obj: Option<&Bound<'_, PyAny>>,
        note: &str,
    ) -> PyResult<Option<u64>> {
        match obj {
            None => Ok(None),
            Some(o) if o.is_none() => Ok(None),
            Some(o) => natural(o).map(Some).ok_or_else(|| {
                py_error(
                    py,
                    Kind::Config,
                    format!(
                        "invalid seed={}; expected an integer in [0, 2**64){note}",
                        shown(o)
                    ),
                )
            }),
        }
    }

    /// A positive count (`num_envs`).
    ///
    /// # Errors
    /// `ConfigError` naming `name` and the value.
    pub fn count(py: Python<'_>, name: &str, obj: &Bound<'_, PyAny>) -> PyResult<usize> {
        natural(obj)
            .filter(|n| *n >= 1)
            .and_then(|n| usize::try_from(n).ok())
            .ok_or_else(|| {
                py_error(
                    py,
                    Kind::Config,
                    format!("invalid {name}={}; expected a positive integer", shown(obj)),
                )
            })
    }

    /// A thread count, or None (env-core's convention then picks it; env-core refuses 0 with its own message).
    ///
    /// # Errors
    /// `ConfigError` naming the value.
    pub fn threads(py: Python<'_>, obj: Option<&Bound<'_, PyAny>>) -> PyResult<Option<usize>> {
        match obj {
            None => Ok(None),
            Some(o) if o.is_none() => Ok(None),
            Some(o) => natural(o)
                .and_then(|n| usize::try_from(n).ok())
                .map(Some)
                .ok_or_else(|| {
                    py_error(
                        py,
                        Kind::Config,
                        format!("invalid threads={}; expected a positive integer", shown(o)),
                    )
                }),
        }
    }

    /// A `reset_mask`: a bool array of shape `(n,)`, or None.
    ///
    /// # Errors
    /// `ConfigError` with the shape and dtype expected and given.
    pub fn mask(
        py: Python<'_>,
        obj: Option<&Bound<'_, PyAny>>,
        n: usize,
    ) -> PyResult<Option<Vec<bool>>> {
        let Some(o) = obj.filter(|o| !o.is_none()) else {
            return Ok(None);
        };
        let bad = |got: String| {
            py_error(
                py,
                Kind::Config,
                format!("reset_mask must be a bool array of shape ({n},), got {got}"),
            )
        };
        let array = o.cast::<PyArray1<bool>>().map_err(|_| {
            let dtype = o
                .getattr("dtype")
                .map_or_else(|_| shown(o), |d| d.to_string());
            let shape = o
                .getattr("shape")
                .map_or_else(|_| String::new(), |s| format!(" {s}"));
            bad(format!("{dtype}{shape}"))
        })?;
        if array.len() != n {
            return Err(bad(format!("bool ({},)", array.len())));
        }
        Ok(Some(array.readonly().as_array().to_vec()))
    }
}
