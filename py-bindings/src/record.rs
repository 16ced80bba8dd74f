//! Recording environments from Python: a [`Feed`] owns a `quadgym_logs::Recorder`. With one recorded env (the
//! scalar env, or one env of a batch) it streams the steps to the recorder as they come, so a live viewer sees
//! them at once and the sinks encode them on their threads while the env steps. With several envs sharing one
//! file it buffers each env's current episode (at the logging rate) and writes it whole when the episode ends,
//! so that the file holds the episodes one after another.
//!
//! A write error (full disk, lost viewer) never stops the simulation: the failing sink closes itself, keeps what
//! it wrote, and the error is handed back once, as a `quadgym.errors.RecordingWarning`.

use std::collections::BTreeMap;
use std::path::PathBuf;

use pyo3::prelude::*;
use quadgym_env_core::task::RewardTerms;
use quadgym_env_core::{EnvConfig, EnvProbe};
use quadgym_logs::{EpisodeMeta, Recorder, RecorderConfig, StepRecord};

use crate::errors::{Kind, py_error};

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

struct OpenEpisode {
    meta: EpisodeMeta,
    hover_thrust_n: f64,
    records: Vec<StepRecord>,
    /// Steps taken; an episode reset and closed without a step is not written.
    steps: u64,
    /// Streaming: the recorder has begun this episode (at its first step).
    begun: bool,
}

/// The recorder of one env or of chosen envs of a batch.
pub struct Feed {
    recorder: Recorder,
    label: String,
    open: BTreeMap<usize, OpenEpisode>,
    error: Option<String>,
    /// One env is recorded: its steps go to the recorder as they come.
    streaming: bool,
}

impl std::fmt::Debug for Feed {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Feed")
            .field("label", &self.label)
            .finish_non_exhaustive()
    }
}

/// The step record of an env now.
fn record_of(env: &EnvProbe, step: u64, terms: Option<RewardTerms>) -> StepRecord {
    StepRecord {
        step,
        sim_time_secs: env.time_secs,
        state: env.state,
        reference: env.reference,
        input: env.last_input.to_array(),
        internals: env.internals,
        wind_force_in_world_n: env.wind_force_in_world_n,
        reward_terms: terms,
    }
}

impl Feed {
    /// Opens the targets for an env with control period `control_dt_secs`.
    ///
    /// # Errors
    /// `quadgym.errors.RecordingError` naming the file or viewer that cannot be opened, or `ConfigError` for
    /// a bad rate or no target.
    pub fn open(
        py: Python<'_>,
        targets: Targets,
        control_dt_secs: f64,
        label: &str,
        streaming: bool,
    ) -> PyResult<Self> {
        if !(targets.rate_hz.is_finite() && targets.rate_hz > 0.0) {
            return Err(py_error(
                py,
                Kind::Config,
                format!(
                    "record rate_hz must be a positive number, got {}",
                    targets.rate_hz
                ),
            ));
        }
        if let Some(address) = &targets.foxglove_ws {
            quadgym_logs::parse_ws_address(address)
                .map_err(|e| py_error(py, Kind::Config, e.to_string()))?;
        }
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
        if !config.has_target() {
            return Err(py_error(
                py,
                Kind::Config,
                "recording needs at least one target: mcap=, foxglove_ws=, rrd=, spawn=True or connect=".into(),
            ));
        }
        let recorder = Recorder::new(&config, control_dt_secs)
            .map_err(|e| py_error(py, Kind::Recording, e.to_string()))?;
        Ok(Self {
            recorder,
            label: label.to_string(),
            open: BTreeMap::new(),
            error: None,
            streaming,
        })
    }

    fn keep_error(&mut self, result: quadgym_logs::Result<()>) {
        if let Err(e) = result
            && self.error.is_none()
        {
            self.error = Some(e.to_string());
        }
    }

    /// Starts env `index`'s episode (ending the one it had open) and records its first state; `env` is `None`
    /// before the env's first reset.
    pub fn begin(
        &mut self,
        index: usize,
        config: &EnvConfig,
        env: Option<&EnvProbe>,
        env_label: Option<usize>,
    ) {
        self.end(index);
        let scenario = match env_label {
            Some(i) => format!("{} (env {i})", config.scenario.name),
            None => config.scenario.name.clone(),
        };
        let meta = EpisodeMeta {
            scenario_toml: config.scenario.to_toml_string().unwrap_or_default(),
            scenario,
            seed: env.map(|e| e.episode_seed).unwrap_or_default(),
            controller: self.label.clone(),
        };
        // The episode's own plant (its drawn mass and gravity); before any reset, the configured one.
        let hover_thrust_n = env.map_or_else(
            || config.scenario.params.hover_thrust_n(),
            |e| e.plant_hover_thrust_n,
        );
        let records = env.map(|e| record_of(e, 0, None)).into_iter().collect();
        self.open.insert(
            index,
            OpenEpisode {
                meta,
                hover_thrust_n,
                records,
                steps: 0,
                begun: false,
            },
        );
    }

    /// Records env `index`'s last step; `done` ends its episode.
    pub fn step(&mut self, index: usize, env: Option<&EnvProbe>, terms: RewardTerms, done: bool) {
        let every = self.recorder.every();
        let mut result = Ok(());
        if let Some(open) = self.open.get_mut(&index) {
            open.steps += 1;
            if let Some(e) = env
                && e.control_steps.is_multiple_of(every)
            {
                open.records
                    .push(record_of(e, e.control_steps, Some(terms)));
            }
            if self.streaming {
                if !open.begun {
                    open.begun = true;
                    result = self.recorder.begin_episode(&open.meta, open.hover_thrust_n);
                }
                // Every step goes to the sinks still open, whatever one of them reported.
                for r in open.records.drain(..) {
                    let recorded = self.recorder.record(&r);
                    result = result.and(recorded);
                }
            }
        }
        self.keep_error(result);
        if done {
            self.end(index);
        }
    }

    /// Writes env `index`'s open episode, if any.
    pub fn end(&mut self, index: usize) {
        if let Some(open) = self.open.remove(&index).filter(|o| o.steps > 0) {
            let result = if open.begun {
                self.recorder.end_episode()
            } else {
                self.recorder
                    .record_episode(&open.meta, open.hover_thrust_n, &open.records)
            };
            self.keep_error(result);
        }
    }

    /// The first write error since the last call, if any.
    pub fn take_error(&mut self) -> Option<String> {
        self.error.take()
    }

    /// Writes every open episode and completes the files.
    ///
    /// # Errors
    /// The first error not yet reported, as a message.
    pub fn finish(&mut self) -> Result<(), String> {
        let open: Vec<usize> = self.open.keys().copied().collect();
        for i in open {
            self.end(i);
        }
        let finished = self.recorder.finish();
        self.keep_error(finished);
        self.take_error().map_or(Ok(()), Err)
    }
}

impl Drop for Feed {
    fn drop(&mut self) {
        // Errors cannot be reported from drop; `close()` / `detach_recorder()` report them.
        let _ = self.finish();
    }
}

/// Hands a write error to Python as a `quadgym.errors.RecordingWarning`.
pub fn warn(py: Python<'_>, feed: &mut Feed) -> PyResult<()> {
    if let Some(message) = feed.take_error() {
        let category = py.import("quadgym.errors")?.getattr("RecordingWarning")?;
        let text =
            std::ffi::CString::new(format!("recording stopped: {message}")).unwrap_or_default();
        PyErr::warn(py, &category, &text, 1)?;
    }
    Ok(())
}
