//! # quadgym-logs
//!
//! Episode recording, on `quadgym-env-core` alone (the record types are env-core's state, reference, reward
//! terms and expert internals). **Data flow:** the simulator and the experts (the benchmark in
//! `quadgym-baselines`) or an RL task (the envs) produce one [`StepRecord`] per control step → a [`Recorder`] keeps every k-th one (default 100 Hz) → its sinks:
//! - [`McapSink`]: MCAP with zstd chunks and Foxglove's JSON-schema messages, written as the steps come
//!   (cargo feature `mcap`, on by default);
//! - [`RerunSink`]: one rerun recording per episode, buffered and sent in columns at the episode's end to an
//!   `.rrd` file, a spawned viewer or a gRPC URL (cargo feature `rerun`, on by default).
//!
//! Episodes are delimited by [`Recorder::begin_episode`] / [`Recorder::end_episode`]; every target is
//! flushed at every episode end and finished on [`Recorder::finish`] or drop. A failing sink (unwritable
//! path, full disk, lost viewer) reports one error, closes itself and keeps what it already wrote; the other
//! sinks and the simulation go on. With no target configured the recorder holds no sink and a record call is
//! one branch.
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
#[cfg(feature = "rerun")]
mod rerun_sink;

// Public items
pub use error::{Error, Result};
#[cfg(feature = "mcap")]
pub use mcap_sink::{FRAME_TRANSFORM, McapSink, SCENE_UPDATE, STATE, STATE_FIELDS};
pub use record::{EpisodeMeta, StepRecord, rotation_world_from_body};
#[cfg(feature = "rerun")]
pub use rerun_sink::{APPLICATION_ID, ENTITY_PATHS, RerunSink, RerunTargets};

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
    /// rerun `.rrd` file to write, if any.
    pub rrd: Option<PathBuf>,
    /// Spawn a rerun viewer (the `rerun` executable on `PATH`) and stream to it. Default false.
    pub spawn: bool,
    /// Stream to a running rerun viewer at this gRPC URL (`rerun+http://127.0.0.1:9876/proxy`), if any.
    pub connect_grpc: Option<String>,
    /// Prefix of the rerun recording ids (`<run_id>/episode-<i>`). Default `quadgym`.
    pub run_id: String,
}

impl Default for RecorderConfig {
    fn default() -> Self {
        Self {
            rate_hz: 100.0,
            mcap: None,
            rrd: None,
            spawn: false,
            connect_grpc: None,
            run_id: "quadgym".into(),
        }
    }
}

impl RecorderConfig {
    /// Whether any target (file or viewer) is set; without one, [`Recorder::new`] opens no sink.
    pub fn has_target(&self) -> bool {
        self.mcap.is_some() || self.wants_rerun()
    }

    fn wants_rerun(&self) -> bool {
        self.rrd.is_some() || self.spawn || self.connect_grpc.is_some()
    }
}

/// What the recorder asks of every sink.
trait Sink: std::fmt::Debug + Send {
    fn begin_episode(&mut self, meta: &EpisodeMeta, hover_thrust_n: f64) -> Result<()>;
    fn record(&mut self, r: &StepRecord) -> Result<()>;
    fn end_episode(&mut self) -> Result<()>;
    fn finish(&mut self) -> Result<()>;
}

#[cfg(feature = "mcap")]
impl Sink for McapSink {
    fn begin_episode(&mut self, meta: &EpisodeMeta, hover_thrust_n: f64) -> Result<()> {
        McapSink::begin_episode(self, meta, hover_thrust_n)
    }
    fn record(&mut self, r: &StepRecord) -> Result<()> {
        McapSink::record(self, r)
    }
    fn end_episode(&mut self) -> Result<()> {
        McapSink::end_episode(self)
    }
    fn finish(&mut self) -> Result<()> {
        McapSink::finish(self)
    }
}

#[cfg(feature = "rerun")]
impl Sink for RerunSink {
    fn begin_episode(&mut self, meta: &EpisodeMeta, hover_thrust_n: f64) -> Result<()> {
        RerunSink::begin_episode(self, meta, hover_thrust_n)
    }
    fn record(&mut self, r: &StepRecord) -> Result<()> {
        RerunSink::record(self, r)
    }
    fn end_episode(&mut self) -> Result<()> {
        RerunSink::end_episode(self)
    }
    fn finish(&mut self) -> Result<()> {
        RerunSink::finish(self)
    }
}

/// Fans step records out to the configured sinks.
#[derive(Debug)]
pub struct Recorder {
    sinks: Vec<Box<dyn Sink>>,
    every: u64,
}

impl Recorder {
    /// Opens the configured targets.
    ///
    /// # Errors
    /// [`Error::Io`] naming the path when a file cannot be created, [`Error::Viewer`] naming the viewer when one
    /// cannot be spawned or its gRPC URL is invalid, and [`Error::FeatureOff`] when a target needs a sink that was
    /// compiled out.
    pub fn new(config: &RecorderConfig, control_dt_secs: f64) -> Result<Self> {
        let ratio = 1.0 / (config.rate_hz.max(1e-9) * control_dt_secs.max(1e-12));
        // A finite, positive ratio rounded to a step count; huge values saturate.
        #[allow(clippy::cast_possible_truncation, clippy::cast_sign_loss)]
        let every = if ratio.is_finite() {
            ratio.round().max(1.0) as u64
        } else {
            1
        };
        // Without either sink feature nothing is ever pushed.
        #[cfg_attr(not(any(feature = "mcap", feature = "rerun")), allow(unused_mut))]
        let mut sinks: Vec<Box<dyn Sink>> = Vec::new();
        if let Some(path) = &config.mcap {
            #[cfg(feature = "mcap")]
            sinks.push(Box::new(McapSink::create(path)?));
            #[cfg(not(feature = "mcap"))]
            return Err(Error::FeatureOff {
                feature: "mcap",
                path: path.display().to_string(),
            });
        }
        if config.wants_rerun() {
            #[cfg(feature = "rerun")]
            sinks.push(Box::new(RerunSink::create(
                &RerunTargets {
                    rrd: config.rrd.clone(),
                    spawn: config.spawn,
                    connect_grpc: config.connect_grpc.clone(),
                },
                &config.run_id,
            )?));
            #[cfg(not(feature = "rerun"))]
            return Err(Error::FeatureOff {
                feature: "rerun",
                path: config
                    .rrd
                    .as_ref()
                    .map_or_else(|| "rerun viewer".into(), |p| p.display().to_string()),
            });
        }
        Ok(Self { sinks, every })
    }

    /// Every how many control steps a record is kept.
    pub fn every(&self) -> u64 {
        self.every
    }

    /// Whether any sink is still open.
    pub fn is_active(&self) -> bool {
        !self.sinks.is_empty()
    }

    /// Calls `f` on each live sink; a sink that fails is dropped (its file keeps what was flushed), the others
    /// go on, and the first error is returned.
    fn each(&mut self, mut f: impl FnMut(&mut dyn Sink) -> Result<()>) -> Result<()> {
        let mut first = Ok(());
        self.sinks.retain_mut(|sink| match f(sink.as_mut()) {
            Ok(()) => true,
            Err(e) => {
                if first.is_ok() {
                    first = Err(e);
                }
                false
            }
        });
        first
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
        if self.sinks.is_empty() || !r.step.is_multiple_of(self.every) {
            return Ok(());
        }
        self.each(|s| s.record(r))
    }

    /// Ends the episode and flushes every target.
    ///
    /// # Errors
    /// The first sink error; that sink is then closed.
    pub fn end_episode(&mut self) -> Result<()> {
        self.each(|s| s.end_episode())
    }

    /// Completes every target (also done on drop).
    ///
    /// # Errors
    /// The first sink error.
    pub fn finish(&mut self) -> Result<()> {
        let result = self.each(|s| s.finish());
        self.sinks.clear();
        result
    }
    /// Writes one whole episode from buffered records (those off the logging rate are skipped). Each sink
    /// writes on its own thread, so two sinks cost about as much wall time as the slower one. Used where the
    /// episode is known whole (benchmark traces) or where several environments share one file (their
    /// episodes are written one after another).
    ///
    /// # Errors
    /// The first sink error; that sink is then closed.
    pub fn record_episode(
        &mut self,
        meta: &EpisodeMeta,
        hover_thrust_n: f64,
        records: &[StepRecord],
    ) -> Result<()> {
        let every = self.every;
        let write = |sink: &mut dyn Sink| -> Result<()> {
            sink.begin_episode(meta, hover_thrust_n)?;
            for r in records.iter().filter(|r| r.step.is_multiple_of(every)) {
                sink.record(r)?;
            }
            sink.end_episode()
        };
        let results: Vec<Result<()>> = if self.sinks.len() < 2 {
            self.sinks.iter_mut().map(|s| write(s.as_mut())).collect()
        } else {
            std::thread::scope(|scope| {
                let handles: Vec<_> = self
                    .sinks
                    .iter_mut()
                    .map(|s| scope.spawn(|| write(s.as_mut())))
                    .collect();
                handles
                    .into_iter()
                    .map(|h| {
                        h.join().unwrap_or_else(|_| {
                            Err(Error::Io {
                                path: "recorder".into(),
                                message: "a sink's writer thread panicked".into(),
                            })
                        })
                    })
                    .collect()
            })
        };
        let mut first = Ok(());
        let mut k = 0;
        self.sinks.retain(|_| {
            let r = &results[k];
            k += 1;
            if let Err(e) = r {
                if first.is_ok() {
                    first = Err(e.clone());
                }
                return false;
            }
            true
        });
        first
    }
}
