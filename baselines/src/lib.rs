//! # quadgym-baselines
//!
//! The expert controllers of the paper and the benchmark that compares them (the `quadgym-bench` command).
//! It sits on `quadgym-env-core` (the plant) and `quadgym-logs` (the recorder); the RL environment (`env`,
//! `vector`, `options`) lives here too until it moves to env-core, where the expert interface that it hosts
//! already starts (`quadgym_env_core::expert`).
//!
//! **Data flow of one benchmark run:**
//!
//! ```text
//! Scenario ──► Simulator (env-core) ──state, reference──► Controller::control ──u3..u6──► Simulator
//!                                                             │ (SMC | A-PD-SMC | AF-PD-SMC | PID;
//!                                                             │  fuzzy tuning via `fuzzy`)
//!                                                             └─ Internals (e, ė, s, k_p, k_d, θ_d, φ_d)
//! per control step ──► Trace ──► metrics (NOTES §4) ──► table, CSV, JSON ──► plots (PNG)
//!                         └──► Trace::record ──► quadgym-logs Recorder ──► .rrd / .mcap
//! ```
//!
//! ```
//! use quadgym_baselines::{ControllerConfig, run::run_episode};
//! use quadgym_env_core::Scenario;
//!
//! let mut scenario = Scenario::paper_a();
//! scenario.duration_secs = 6.0;
//! let trace = run_episode(&scenario, &ControllerConfig::by_name("af-pd-smc", 0.02).unwrap(), 0).unwrap();
//! let last = trace.position_error_norm_m().last().copied().unwrap();
//! assert!(last < 0.05, "error after take-off: {last}");
//! ```

// Tests compare floats exactly where values are set, not computed.
#![cfg_attr(test, allow(clippy::float_cmp))]

// Private modules
mod error;

// Public modules
pub mod controllers;
pub mod env;
pub mod fuzzy;
pub mod metrics;
pub mod options;
pub mod plots;
pub mod report;
pub mod run;
pub mod vector;

// Public items
pub use controllers::{
    Channel, Controller, ControllerConfig, ControllerKind, Internals, NominalModel,
};
pub use error::{Error, Result};
