//! Episode recording for quadgym.
//!
//! Data flow (planned): the simulator and the experts feed one record per control step into an episode recorder,
//! which fans out to a rerun sink (`.rrd`, live viewer) and an MCAP sink (Foxglove). This crate is a documented
//! placeholder so that the workspace layering `env-core ← baselines ← logs ← py-bindings` is in place; the
//! recorder itself is tracked by the logs issue.

pub use quadgym_baselines as baselines;
