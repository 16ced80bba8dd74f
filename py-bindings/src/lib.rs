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
//! envs), `world.rs` (worlds of several drones), `record.rs` (the recorder's targets and warnings), `rrd.rs` (reading `.rrd` files back), `render.rs` (frames
//! of recorded episodes), `errors.rs`.

// pyo3 hands extracted arguments (numpy views, strings) to #[pyfunction]s by value; that is its convention.
#![allow(clippy::needless_pass_by_value)]

mod env;
mod errors;
mod experts;
mod options;
mod ppo;
mod record;
mod render;
mod rrd;
mod vector;
mod world;

use pyo3::prelude::*;

/// `hypotf` for this extension's own code. glibc 2.35 added new versions of `hypotf` and `hypot`, and linking
/// against them raised the wheel's floor from `manylinux_2_34` to `manylinux_2_35`, which RHEL 9 and Rocky 9
/// (glibc 2.34) cannot install. The renderer's geometry (tiny-skia, through `f32::hypot`) is its only caller.
/// Defined here, the reference binds inside the extension, which Python loads with `RTLD_LOCAL`, so no other
/// library sees this definition. In f64 the squares of any two f32 are exact and can neither overflow nor
/// underflow, so `sqrt(x² + y²)` rounded once to f32 is the correctly rounded result but for double-rounding
/// ties; an infinite side gives +inf even beside a NaN, as C requires.
#[allow(unsafe_code)] // an exported C symbol; the body is plain arithmetic
#[allow(clippy::imprecise_flops)] // f64::hypot is glibc's `hypot`, the very symbol avoided; exact enough here
#[unsafe(no_mangle)]
pub extern "C" fn hypotf(x: f32, y: f32) -> f32 {
    if x.is_infinite() || y.is_infinite() {
        return f32::INFINITY;
    }
    let (x, y) = (f64::from(x), f64::from(y));
    #[allow(clippy::cast_possible_truncation)] // the one rounding, f64 to f32
    let h = (x * x + y * y).sqrt() as f32;
    h
}

/// The compiled module.
#[pymodule]
fn _core(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add("__version__", env!("CARGO_PKG_VERSION"))?;
    m.add("RRD_ENTITY_PATHS", quadgym_logs::ENTITY_PATHS.to_vec())?;
    m.add("THREADS_ENV_VAR", quadgym_env_core::THREADS_ENV_VAR)?;
    m.add("RECORD_KEYS", record::RECORD_KEYS.to_vec())?;
    m.add(
        "TERMINATION_REASONS",
        quadgym_env_core::task::TerminationReason::ALL
            .map(quadgym_env_core::task::TerminationReason::name)
            .to_vec(),
    )?;
    m.add(
        "EXPERT_NAMES",
        quadgym_baselines::controllers::CONTROLLER_NAMES.to_vec(),
    )?;
    m.add(
        "METRIC_WINDOW_START_SECS",
        quadgym_baselines::metrics::WINDOW_START_SECS,
    )?;
    m.add(
        "SUCCESS_MAX_ERROR_M",
        quadgym_env_core::task::SUCCESS_MAX_ERROR_M,
    )?;
    m.add(
        "TRACKING_METRIC_COLUMNS",
        quadgym_baselines::metrics::TRACKING_COLUMNS.to_vec(),
    )?;
    m.add_class::<env::PyQuadEnv>()?;
    m.add_class::<experts::PyExpert>()?;
    m.add_class::<vector::PyQuadVecEnv>()?;
    m.add_class::<world::PyQuadWorldEnv>()?;
    m.add_class::<env::PyEnvSpec>()?;
    m.add_class::<ppo::PyPpoPolicy>()?;
    m.add_function(wrap_pyfunction!(ppo::native_ppo_defaults, m)?)?;
    m.add(
        "NATIVE_PPO_DEFAULT_ENVS",
        quadgym_baselines::ppo::DEFAULT_ENVS,
    )?;
    m.add_function(wrap_pyfunction!(ppo::train_native_ppo, m)?)?;
    m.add_function(wrap_pyfunction!(options::option_table, m)?)?;
    m.add_function(wrap_pyfunction!(options::deprecated_options, m)?)?;
    m.add_function(wrap_pyfunction!(options::registered_ids, m)?)?;
    m.add_function(wrap_pyfunction!(options::world_ids, m)?)?;
    m.add_function(wrap_pyfunction!(options::action_mode_docs, m)?)?;
    m.add_function(wrap_pyfunction!(options::observation_layout_doc, m)?)?;
    m.add_function(wrap_pyfunction!(options::resolve_threads, m)?)?;
    m.add_function(wrap_pyfunction!(experts::benchmark_metrics, m)?)?;
    m.add_function(wrap_pyfunction!(experts::episode_metrics, m)?)?;
    m.add_function(wrap_pyfunction!(experts::episode_success, m)?)?;
    m.add_function(wrap_pyfunction!(experts::simulate, m)?)?;
    m.add_function(wrap_pyfunction!(experts::body_frame_state, m)?)?;
    m.add_function(wrap_pyfunction!(experts::check_c_identifier, m)?)?;
    m.add_function(wrap_pyfunction!(experts::plot_lines, m)?)?;
    m.add_function(wrap_pyfunction!(rrd::read_rrd_columns, m)?)?;
    m.add_function(wrap_pyfunction!(render::render_recorded, m)?)?;
    m.add_function(wrap_pyfunction!(render::render_recorded_world, m)?)?;
    m.add_function(wrap_pyfunction!(experts::_raise_panic_for_tests, m)?)?;
    m.add_function(wrap_pyfunction!(experts::_bench_raw_batch, m)?)?;
    m.add_function(wrap_pyfunction!(experts::_simd_level, m)?)?;
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::hypotf;

    #[test]
    #[allow(clippy::float_cmp)] // exact results are the point
    fn hypotf_is_the_hypotenuse_over_the_whole_f32_range() {
        assert_eq!(hypotf(3.0, 4.0), 5.0);
        assert_eq!(hypotf(-3.0, 4.0), 5.0);
        assert_eq!(hypotf(f32::MAX, f32::MAX), f32::INFINITY);
        assert_eq!(hypotf(3e38, 1.0), 3e38);
        assert_eq!(hypotf(1e-45, 0.0), 1e-45);
        assert_eq!(hypotf(f32::INFINITY, f32::NAN), f32::INFINITY);
        assert_eq!(hypotf(f32::NAN, f32::NEG_INFINITY), f32::INFINITY);
        assert!(hypotf(f32::NAN, 1.0).is_nan());
        for (x, y) in [(0.1_f32, 0.7_f32), (1e-20, 3e-20), (123.456, -7.5)] {
            let exact = f64::from(x).hypot(f64::from(y));
            #[allow(clippy::cast_possible_truncation)]
            let rounded = exact as f32;
            assert_eq!(hypotf(x, y), rounded, "{x}, {y}");
        }
    }
}
