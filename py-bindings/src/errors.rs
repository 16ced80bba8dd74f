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
