//! # quadgym-baselines
//!
//! The expert controllers of the paper and the benchmark that compares them (the `quadgym-bench` command).
//! It sits on `quadgym-env-core` (the plant and the RL environment) and `quadgym-logs` (the recorder), and it
//! gives the environment its experts: [`PaperExperts`] implements env-core's `ExpertSource`, so the env's
//! `residual` and `gains` modes and `expert_action` run the controllers of [`controllers`].
//!
//! **Data flow of one benchmark run:**
//!
//! ```text
//! Scenario ──► Simulator (env-core) ──state, reference──► Controller::control ──u3..u6──► Simulator
//!                                                             │ (SMC | A-PD-SMC | AF-PD-SMC | PID;
//!                                                             │  fuzzy tuning via `fuzzy`)
//!                                                             └─ Internals (e, ė, s, k_p, k_d, θ_d, φ_d)
//! per control step ──► Trace ──► metrics (docs/paper.md §4) ──► table, CSV, JSON ──► plots (PNG)
//!                         └──► Trace::record ──► quadgym-logs Recorder ──► .rrd / .mcap
//! ```
//!
//! **Data flow of a native training** ([`ppo`]): `VecQuadEnv` (env-core, SAME_STEP autoreset) ──observations──►
//! the policy and value networks ──actions──► the env, for a rollout; then GAE and the PPO epochs update both
//! networks; `on_update` sees the policy after each update (`quadgym.train.native` in Python).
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
pub mod experts;
pub mod fuzzy;
pub mod lanes;
pub mod metrics;
#[cfg(feature = "plots")]
pub mod plots;
pub mod ppo;
pub mod report;
pub mod run;
pub mod svg;
pub mod worlds;

// Public items
pub use controllers::{
    Channel, Controller, ControllerConfig, ControllerKind, Internals, NominalModel,
};
pub use error::{Error, Result};
pub use experts::PaperExperts;
