//! # quadgym-logs
//!
//! Episode recording. **Data flow:** the simulator and the experts (or an RL task) produce one [`StepRecord`]
//! per control step → a [`Recorder`] keeps every k-th one (default 100 Hz) → its sinks: [`McapSink`] (MCAP with
//! zstd chunks and Foxglove's JSON-schema messages; cargo feature `mcap`, on by default). Episodes are
//! delimited by [`Recorder::begin_episode`] / [`Recorder::end_episode`]; the file is flushed at every episode end
//! and finished on [`Recorder::finish`] or drop. A failing sink (unwritable path, full disk) reports one error,
//! closes itself and keeps what it already wrote; the simulation goes on.
//!
//! The rerun sink of the logs issue is not implemented yet.
//!
//! ```
//! use quadgym_logs::{EpisodeMeta, Recorder, RecorderConfig, StepRecord};
//! let dir = std::env::temp_dir().join("quadgym-doc");
//! let config = RecorderConfig { mcap: Some(dir.join("run.mcap")), ..RecorderConfig::default() };
//! let mut rec = Recorder::new(&config, 0.001).unwrap();
//! rec.begin_episode(&EpisodeMeta::default(), 14.715).unwrap();
//! for step in 0..100 {
//!     rec.record(&StepRecord { step, sim_time_secs: step as f64 * 0.001, ..StepRecord::default() }).unwrap();
//! }
//! rec.end_episode().unwrap();
//! rec.finish().unwrap();
//! ```

// Private modules
mod error;
#[cfg(feature = "mcap")]
mod mcap_sink;
mod record;

// Public items
pub use error::{Error, Result};
#[cfg(feature = "mcap")]
pub use mcap_sink::{FRAME_TRANSFORM, McapSink, SCENE_UPDATE, STATE, STATE_FIELDS};
pub use quadgym_baselines as baselines;
pub use record::{EpisodeMeta, StepRecord, rotation_world_from_body};

use std::path::PathBuf;

/// Where and how often to record.
#[derive(Clone, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct RecorderConfig {
    /// Logging rate, Hz; every `round(1 / (rate · control dt))`-th control step is kept (at least every step).
    /// Default 100.
    pub rate_hz: f64,
    /// MCAP file to write, if any.
    pub mcap: Option<PathBuf>,
}

impl Default for RecorderConfig {
    fn default() -> Self {
        Self {
            rate_hz: 100.0,
            mcap: None,
        }
    }
}

/// Fans step records out to the configured sinks.
#[derive(Debug)]
pub struct Recorder {
    #[cfg(feature = "mcap")]
    mcap: Option<McapSink>,
    every: u64,
}

impl Recorder {
    /// Opens the configured files.
    ///
    /// # Errors
    /// [`Error::Io`] naming the path when a file cannot be created.
    pub fn new(config: &RecorderConfig, control_dt_secs: f64) -> Result<Self> {
        let ratio = 1.0 / (config.rate_hz.max(1e-9) * control_dt_secs.max(1e-12));
        // A finite, positive ratio rounded to a step count; huge values saturate.
        #[allow(clippy::cast_possible_truncation, clippy::cast_sign_loss)]
        let every = if ratio.is_finite() {
            ratio.round().max(1.0) as u64
        } else {
            1
        };
        Ok(Self {
            #[cfg(feature = "mcap")]
            mcap: config.mcap.as_deref().map(McapSink::create).transpose()?,
            every,
        })
    }

    /// Every how many control steps a record is kept.
    pub fn every(&self) -> u64 {
        self.every
    }

    /// Calls `f` on each live sink; a sink that fails is dropped (its file keeps what was flushed) and the
    /// first error is returned.
    fn each(&mut self, f: impl Fn(&mut McapSink) -> Result<()>) -> Result<()> {
        #[cfg(feature = "mcap")]
        if let Some(sink) = self.mcap.as_mut()
            && let Err(e) = f(sink)
        {
            self.mcap = None;
            return Err(e);
        }
        Ok(())
    }

    /// Starts an episode (metadata and scenario attachment).
    ///
    /// # Errors
    /// The first sink error; that sink is then closed.
    pub fn begin_episode(&mut self, meta: &EpisodeMeta, hover_thrust_n: f64) -> Result<()> {
        self.each(|s| s.begin_episode(meta, hover_thrust_n))
    }

    /// Records `r` if its step falls on the logging rate.
    ///
    /// # Errors
    /// The first sink error; that sink is then closed.
    pub fn record(&mut self, r: &StepRecord) -> Result<()> {
        if !r.step.is_multiple_of(self.every) {
            return Ok(());
        }
        self.each(|s| s.record(r))
    }

    /// Ends the episode and flushes every file.
    ///
    /// # Errors
    /// The first sink error; that sink is then closed.
    pub fn end_episode(&mut self) -> Result<()> {
        self.each(McapSink::end_episode)
    }

    /// Completes every file (also done on drop).
    ///
    /// # Errors
    /// The first sink error.
    pub fn finish(&mut self) -> Result<()> {
        self.each(McapSink::finish)
    }

    /// Records a whole benchmark trace as one episode.
    ///
    /// # Errors
    /// The first sink error.
    pub fn record_trace(
        &mut self,
        trace: &quadgym_baselines::run::Trace,
        meta: &EpisodeMeta,
    ) -> Result<()> {
        self.begin_episode(meta, trace.plant_hover_thrust_n)?;
        for k in 0..trace.len() {
            self.record(&StepRecord {
                step: k as u64,
                sim_time_secs: trace.time_secs[k],
                state: trace.state[k],
                reference: trace.reference[k],
                input: trace.input[k],
                internals: Some(trace.internals[k]),
                wind_force_in_world_n: trace.wind_force_n[k],
                reward_terms: None,
            })?;
        }
        self.end_episode()
    }
}
