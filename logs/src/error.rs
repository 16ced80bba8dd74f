//! The one error type of `logs`.

use thiserror::Error;

/// Everything that can go wrong while recording or reading a log back. Every variant names the file.
#[derive(Clone, Debug, Error)]
pub enum Error {
    /// The file could not be created or written (unwritable path, full disk, ...).
    #[error("cannot write log file `{path}`: {message}")]
    Io {
        /// The file.
        path: String,
        /// The OS or writer message.
        message: String,
    },
    /// The sink already failed or was finished; nothing more is written to it.
    #[error(
        "log file `{path}` is closed after an earlier error or finish; nothing more is written to it"
    )]
    Closed {
        /// The file.
        path: String,
    },
    /// A rerun viewer could not be spawned or its gRPC URL is invalid, or the live Foxglove server has a bad
    /// address or cannot listen on it.
    #[error("cannot reach the viewer `{target}`: {message}")]
    Viewer {
        /// `spawn` or the URL.
        target: String,
        /// What went wrong.
        message: String,
    },
    /// `render_mode="human"` would spawn a viewer, but there is no display to show it on (Linux with none of
    /// `DISPLAY`, `WAYLAND_DISPLAY` or `WAYLAND_SOCKET` set). The message says how to watch instead.
    #[error("{message}")]
    NoDisplay {
        /// Why, and what to do instead.
        message: String,
    },
    /// A log file could not be read back: missing, not a file of this format, or damaged.
    #[error("cannot read log file `{path}`: {message}")]
    Unreadable {
        /// The file.
        path: String,
        /// What is wrong with it.
        message: String,
    },
    /// A recorder setting is out of range or no target is given.
    #[error("invalid recorder setting `{field}`: {message}")]
    InvalidConfig {
        /// The setting (`rate_hz`, `foxglove_ws`, `targets`).
        field: &'static str,
        /// What is wrong and what to write instead.
        message: String,
    },
    /// A target was configured whose sink this build leaves out.
    #[error("cannot record to `{path}`: quadgym-logs was built without its `{feature}` feature")]
    FeatureOff {
        /// The cargo feature.
        feature: &'static str,
        /// The target that needed it.
        path: String,
    },
}

impl Error {
    /// The file, viewer or address the error is about.
    pub fn target(&self) -> &str {
        match self {
            Self::Io { path, .. }
            | Self::Closed { path }
            | Self::Unreadable { path, .. }
            | Self::FeatureOff { path, .. } => path,
            Self::Viewer { target, .. } => target,
            Self::NoDisplay { .. } => "spawn",
            Self::InvalidConfig { field, .. } => field,
        }
    }
}

/// Shorthand for `Result<T, logs::Error>`.
pub type Result<T> = std::result::Result<T, Error>;
