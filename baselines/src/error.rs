//! The one error type of `baselines`.

use thiserror::Error;

/// Everything that can go wrong in `baselines`.
#[derive(Debug, Error, Clone)]
pub enum Error {
    /// The controller was given a non-finite state or reference.
    #[error("non-finite {what} given to {controller}: component {component} is {value}")]
    NonFiniteInput {
        /// `state` or `reference`.
        what: &'static str,
        /// Controller name.
        controller: &'static str,
        /// Index in the documented order.
        component: usize,
        /// The value.
        value: f64,
    },
    /// A controller produced a non-finite command (a bug or an extreme configuration).
    #[error("{controller} produced a non-finite command: u{index} is {value}")]
    NonFiniteCommand {
        /// Controller name.
        controller: &'static str,
        /// 3..6, the paper's input number.
        index: usize,
        /// The value.
        value: f64,
    },
    /// A configuration value is out of range.
    #[error("invalid controller config `{field}` = {value}: {reason}")]
    InvalidConfig {
        /// Dotted path of the field.
        field: String,
        /// The value.
        value: f64,
        /// The valid range.
        reason: &'static str,
    },
    /// A fuzzy system is malformed.
    #[error("invalid fuzzy system: {reason}")]
    InvalidFuzzy {
        /// What is wrong.
        reason: String,
    },
    /// No controller of that name.
    #[error("unknown controller `{name}`; known: {known}")]
    UnknownController {
        /// Requested name.
        name: String,
        /// Valid names.
        known: String,
    },
    /// A TOML config failed to parse.
    #[error("controller TOML error: {message}")]
    Toml {
        /// The parser's message (with line and column).
        message: String,
    },
    /// An action has the wrong number of components.
    #[error("action has {got} components, expected shape ({expected},)")]
    ActionShape {
        /// Expected length.
        expected: usize,
        /// Given length.
        got: usize,
    },
    /// An action component is NaN or infinite.
    #[error("action component {index} is {value}; actions must be finite")]
    NonFiniteAction {
        /// Index of the component.
        index: usize,
        /// The value.
        value: f64,
    },
    /// A batch of actions has the wrong size.
    #[error("action batch has {got} values, expected shape ({}, {})", expected[0], expected[1])]
    BatchShape {
        /// (num_envs, action_size).
        expected: [usize; 2],
        /// Number of values given.
        got: usize,
    },
    /// An env of a batch failed; `source` is its own error, so the batch reports the same kind of failure as
    /// a scalar env would.
    #[error("env {env}: {source}")]
    Batch {
        /// Index of the first env that failed.
        env: usize,
        /// Its error.
        source: Box<Error>,
    },
    /// `step` before the first `reset`.
    #[error("step called before reset; call reset() first")]
    NotReset,
    /// `step` after the episode terminated or was truncated.
    #[error("the episode is over (terminated or truncated); call reset() first")]
    EpisodeOver,
    /// A value is not one of the allowed choices.
    #[error("invalid `{field}` = {value:?}; allowed: {allowed}")]
    InvalidMode {
        /// The key.
        field: String,
        /// The given value.
        value: String,
        /// The allowed values.
        allowed: String,
    },
    /// An environment option (a Python keyword argument) is unknown, of the wrong type, out of range, or has no
    /// effect in the chosen configuration.
    #[error("{message}")]
    InvalidOption {
        /// The option as the user wrote it (`max_tilt`, `params.mass_kg`).
        key: String,
        /// What is wrong, naming the key and, where there are any, the allowed values.
        message: String,
    },
    /// An error from the simulator.
    #[error(transparent)]
    Env(#[from] quadgym_env_core::Error),
    /// Writing an output failed.
    #[error("could not write `{path}`: {message}")]
    Io {
        /// The path.
        path: String,
        /// The OS message.
        message: String,
    },
    /// Drawing a plot failed.
    #[error("could not draw plot `{path}`: {message}")]
    Plot {
        /// The PNG path.
        path: String,
        /// The drawing backend's message.
        message: String,
    },
}

impl Error {
    /// The error itself, or for [`Error::Batch`] the failing env's own error (recursively).
    pub fn root(&self) -> &Self {
        match self {
            Self::Batch { source, .. } => source.root(),
            other => other,
        }
    }
}

/// Shorthand for `Result<T, baselines::Error>`.
pub type Result<T> = std::result::Result<T, Error>;
