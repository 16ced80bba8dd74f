//! The one error type of `env-core`.

use thiserror::Error;

/// Everything that can go wrong in `env-core`. Every variant names what was wrong.
#[derive(Debug, Error, Clone, PartialEq)]
pub enum Error {
    /// A physical parameter is out of its valid range.
    #[error("invalid parameter `{field}` = {value}: {reason}")]
    InvalidParameter {
        /// Dotted path of the field, e.g. `params.mass_kg`.
        field: String,
        /// The offending value.
        value: f64,
        /// What the valid range is.
        reason: &'static str,
    },
    /// A scenario, wind or reference setting is inconsistent.
    #[error("invalid config `{field}`: {reason}")]
    InvalidConfig {
        /// Dotted path of the field.
        field: String,
        /// What is wrong with it.
        reason: String,
    },
    /// A TOML scenario failed to parse or to match the schema.
    #[error("scenario TOML error at line {line}, column {column} (key `{key}`): {message}")]
    Toml {
        /// 1-based line of the error, 0 if unknown.
        line: usize,
        /// 1-based column of the error, 0 if unknown.
        column: usize,
        /// Dotted key path where the error was found (`.` for the document root).
        key: String,
        /// The parser's message.
        message: String,
    },
    /// A scenario could not be serialised.
    #[error("could not serialise scenario: {message}")]
    Serialise {
        /// The serialiser's message.
        message: String,
    },
    /// A scenario file could not be read.
    #[error("could not read scenario file `{path}`: {message}")]
    Io {
        /// The path that was read.
        path: String,
        /// The OS message.
        message: String,
    },
    /// No preset of that name exists.
    #[error("unknown scenario preset `{name}`; known presets: {known}")]
    UnknownPreset {
        /// The requested name.
        name: String,
        /// Comma-separated list of valid names.
        known: String,
    },
    /// A state, input or force contains NaN or infinity.
    #[error("non-finite {what} at step {step}: component {component} is {value}")]
    NonFinite {
        /// `state`, `input`, `wind force`, ...
        what: &'static str,
        /// Physics step index at which it was seen.
        step: u64,
        /// Index of the component in the documented order.
        component: usize,
        /// The value.
        value: f64,
    },
    /// The command kind does not fit the plant model.
    #[error("command `{command}` is not supported by the {model} model")]
    UnsupportedCommand {
        /// The command kind.
        command: &'static str,
        /// The model kind.
        model: &'static str,
    },
    /// A batch call received the wrong number of items.
    #[error("batch size mismatch for {what}: expected {expected}, got {got}")]
    BatchSize {
        /// What was passed.
        what: &'static str,
        /// Number of environments in the batch.
        expected: usize,
        /// Number of items passed.
        got: usize,
    },
    /// The thread pool could not be built.
    #[error("could not build a thread pool with {threads} threads: {message}")]
    ThreadPool {
        /// Requested thread count.
        threads: usize,
        /// The OS or worker message.
        message: String,
    },
}

/// Shorthand for `Result<T, env_core::Error>`.
pub type Result<T> = std::result::Result<T, Error>;

/// Checks that every value is finite, naming the first one that is not.
pub(crate) fn check_finite(what: &'static str, step: u64, values: &[f64]) -> Result<()> {
    match values.iter().position(|v| !v.is_finite()) {
        None => Ok(()),
        Some(component) => Err(Error::NonFinite {
            what,
            step,
            component,
            value: values[component],
        }),
    }
}
