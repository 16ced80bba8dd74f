//! Recording environments from Python: the targets as Python gives them, opened as a
//! `quadgym_logs::EnvRecorder` (which does the buffering and streaming), and its write errors handed to
//! Python as `quadgym.errors.RecordingWarning`s.

use std::path::PathBuf;

use pyo3::prelude::*;
use quadgym_logs::{EnvRecorder, RecorderConfig};

use crate::errors::{Kind, py_error};

/// The env recorder the bindings hold.
pub type Feed = EnvRecorder;

/// Where to record, as given from Python.
pub struct Targets {
    /// MCAP file.
    pub mcap: Option<String>,
    /// rerun file.
    pub rrd: Option<String>,
    /// Spawn a rerun viewer.
    pub spawn: bool,
    /// rerun viewer gRPC URL.
    pub connect: Option<String>,
    /// Live Foxglove server address.
    pub foxglove_ws: Option<String>,
    /// Logging rate, Hz.
    pub rate_hz: f64,
    /// rerun recording-id prefix.
    pub run_id: String,
}

/// Opens the targets for an env with control period `control_dt_secs`.
///
/// # Errors
/// `quadgym.errors.ConfigError` for a bad rate, address or no target; `RecordingError` naming the file or
/// viewer that cannot be opened.
pub fn open(
    py: Python<'_>,
    targets: Targets,
    control_dt_secs: f64,
    label: &str,
    streaming: bool,
) -> PyResult<Feed> {
    let config = RecorderConfig {
        rate_hz: targets.rate_hz,
        mcap: targets.mcap.map(PathBuf::from),
        foxglove_ws: targets.foxglove_ws,
        foxglove_wait_secs: 0.0,
        rrd: targets.rrd.map(PathBuf::from),
        spawn: targets.spawn,
        connect_grpc: targets.connect,
        run_id: targets.run_id,
        ..RecorderConfig::default()
    };
    EnvRecorder::open(&config, control_dt_secs, label, streaming).map_err(|e| {
        let kind = if matches!(e, quadgym_logs::Error::InvalidConfig { .. }) {
            Kind::Config
        } else {
            Kind::Recording
        };
        py_error(py, kind, e.to_string())
    })
}

/// Hands a write error to Python as a `quadgym.errors.RecordingWarning`.
pub fn warn(py: Python<'_>, feed: &mut Feed) -> PyResult<()> {
    if let Some(error) = feed.take_error() {
        let category = py.import("quadgym.errors")?.getattr("RecordingWarning")?;
        let text =
            std::ffi::CString::new(format!("recording stopped: {error}")).unwrap_or_default();
        PyErr::warn(py, &category, &text, 1)?;
    }
    Ok(())
}
