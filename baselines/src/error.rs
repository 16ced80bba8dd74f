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
    /// A PPO setting of [`crate::ppo::PpoSettings`] is out of range.
    #[error("invalid PPO setting `{field}` = {value}: {reason}")]
    InvalidPpo {
        /// The setting's name.
        field: &'static str,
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
    /// An error from env-core (the plant, the env, its options).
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
    /// A command-line argument is out of range or lacks the argument it works with.
    #[error("invalid {flag}: {message}")]
    InvalidArgument {
        /// The flag, as written on the command line.
        flag: &'static str,
        /// What is wrong and what to write instead.
        message: String,
    },
    /// Writing the CSV table failed.
    #[error("could not write the CSV table: {message}")]
    Csv {
        /// The writer's message.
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

/// Shorthand for `Result<T, baselines::Error>`.
pub type Result<T> = std::result::Result<T, Error>;
