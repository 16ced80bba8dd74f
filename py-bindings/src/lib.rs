//! # quadgym-py: the private compiled module `quadgym._core`
//!
//! **Data flow.** Python (`quadgym/envs.py`, `quadgym/vector.py`) hands its keyword arguments to
//! `_core.EnvSpec` (`env.rs`), which resolves and validates them once with `quadgym_env_core::options`;
//! the envs here (`QuadEnv`, `QuadVecEnv`) take that spec, never config text; numpy arrays are
//! converted at the edge; the work is done by plain Rust: the environment of `quadgym-env-core` (`QuadEnv`,
//! `VecQuadEnv`) with the experts of `quadgym-baselines` (`PaperExperts`), the experts and metrics of
//! `quadgym-baselines`, and the recorder of `quadgym-logs`; results come back as fresh numpy arrays.
//! Every error and every panic is turned into a `quadgym.errors.QuadgymError` subclass (`errors::guard`), and
//! the call-level arguments (seeds, `num_envs`, `threads`, `reset_mask`) are checked once, in `errors::args`.
//! The bindings only map: the batch output already names its reward columns and its autoreset mask, and
//! recording is `quadgym_logs::EnvRecorder`. Files mirror the Rust areas: `env.rs` (`EnvSpec` and the
//! scalar env), `options.rs` (the option tables), `experts.rs` (controllers and metrics), `vector.rs` (batched
//! envs), `record.rs` (the recorder's targets and warnings), `rrd.rs` (reading `.rrd` files back), `render.rs` (frames
//! of recorded episodes), `errors.rs`.

// pyo3 hands extracted arguments (numpy views, strings) to #[pyfunction]s by value; that is its convention.
#![allow(clippy::needless_pass_by_value)]

mod env;
mod errors;
mod experts;
mod options;
mod record;
mod render;
mod rrd;
mod vector;

use pyo3::prelude::*;

/// The compiled module.
#[pymodule]
fn _core(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add("__version__", env!("CARGO_PKG_VERSION"))?;
    m.add("RRD_ENTITY_PATHS", quadgym_logs::ENTITY_PATHS.to_vec())?;
    m.add("THREADS_ENV_VAR", quadgym_env_core::THREADS_ENV_VAR)?;
    m.add("RECORD_KEYS", record::RECORD_KEYS.to_vec())?;
    m.add(
        "EXPERT_NAMES",
        quadgym_baselines::controllers::CONTROLLER_NAMES.to_vec(),
    )?;
    m.add(
        "METRIC_WINDOW_START_SECS",
        quadgym_baselines::metrics::WINDOW_START_SECS,
    )?;
    m.add(
        "TRACKING_METRIC_COLUMNS",
        quadgym_baselines::metrics::TRACKING_COLUMNS.to_vec(),
    )?;
    m.add_class::<env::PyQuadEnv>()?;
    m.add_class::<experts::PyExpert>()?;
    m.add_class::<vector::PyQuadVecEnv>()?;
    m.add_class::<env::PyEnvSpec>()?;
    m.add_function(wrap_pyfunction!(options::option_table, m)?)?;
    m.add_function(wrap_pyfunction!(options::deprecated_options, m)?)?;
    m.add_function(wrap_pyfunction!(options::registered_ids, m)?)?;
    m.add_function(wrap_pyfunction!(options::action_mode_docs, m)?)?;
    m.add_function(wrap_pyfunction!(options::observation_layout_doc, m)?)?;
    m.add_function(wrap_pyfunction!(options::resolve_threads, m)?)?;
    m.add_function(wrap_pyfunction!(experts::benchmark_metrics, m)?)?;
    m.add_function(wrap_pyfunction!(experts::episode_metrics, m)?)?;
    m.add_function(wrap_pyfunction!(experts::simulate, m)?)?;
    m.add_function(wrap_pyfunction!(experts::plot_lines, m)?)?;
    m.add_function(wrap_pyfunction!(rrd::read_rrd_columns, m)?)?;
    m.add_function(wrap_pyfunction!(render::render_recorded, m)?)?;
    m.add_function(wrap_pyfunction!(experts::_raise_panic_for_tests, m)?)?;
    m.add_function(wrap_pyfunction!(experts::_bench_raw_batch, m)?)?;
    m.add_function(wrap_pyfunction!(experts::_simd_level, m)?)?;
    Ok(())
}
