//! Python bindings for quadgym (`quadgym._core`).
//!
//! Data flow (planned): numpy arrays are converted at the edge, the GIL is released, and plain Rust functions of
//! `env-core`, `baselines` and `logs` do the work. This crate is a documented placeholder until the Python package
//! issue lands; it is not a default workspace member, so `cargo test` needs no Python.

pub use quadgym_logs as logs;
