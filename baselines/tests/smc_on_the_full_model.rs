//! Why SMC's x RMSE is about 2 m on the paper's full model in scenario A while the other experts keep ~30 mm
//! (docs/paper.md §2 and the README's "The experts and the yaw"). Reproduce the table with
//! `cargo test --release -p quadgym-baselines --test smc_on_the_full_model -- --nocapture`.
//!
//! The evidence, each point a test below:
//! - it is not the law's code: the same SMC flies the reduced model at 26 mm, and the full model too (within
//!   1 % of the reduced model on every axis) once the paper's yaw step is taken out, whether by a yaw reference
//!   of 0 or by starting the vehicle at the reference yaw;
//! - it is not the full model's mapping: with ten times the rotor drag-torque factor d (more yaw authority and
//!   nothing else changed) SMC flies the paper's start as on the reduced model;
//! - it is the paper's start on rotors: ψ_d = π/3 from t = 0 asks for far more yaw acceleration than the paper
//!   vehicle's rotors give (d/b = 9 mm, about 4 rad/s² at hover), so the exact mixer drives two rotors to 0 and
//!   two to their limit for most of the first three seconds, for every expert. Thrust and pitch/roll torques are
//!   then not delivered; SMC's boundary-layer gains (k/(λζ) = 5000 rad/s² per rad in pitch) turn that into a
//!   pitch beyond 90°, the vehicle is thrown about 10 m along x in the first two seconds, and it is back on the
//!   reference only after about 11 s, so [5, 60] s holds six seconds of that recovery.
//!
//! Decision: the law's real behaviour under rotor saturation, which the paper's reduced model cannot show; no fix
//! in the law. A mixer that gives thrust and tilt priority over yaw is the fix on the vehicle's side.
// Test code: panics are the failure signal.
#![allow(clippy::unwrap_used)]

mod common;

use quadgym_baselines::{ControllerConfig, metrics, run::run_episode};
use quadgym_env_core::{ModelConfig, ReferenceConfig, Scenario};

const FULL: ModelConfig = ModelConfig::Full {
    motor_time_constant_secs: 0.0,
};

struct Flight {
    rmse_m: [f64; 3],
    max_abs_pitch_rad: f64,
    saturated_steps_first_3_s: usize,
}

fn fly(scenario: &Scenario, config: &ControllerConfig) -> Flight {
    let trace = run_episode(scenario, config, 0).unwrap();
    let max_rotor = scenario.params.max_rotor_speed_radps;
    // 3 s of the scenario's 1 ms steps.
    assert!((scenario.physics_dt_secs - 0.001).abs() < 1e-15);
    let steps_3_s = 3000;
    Flight {
        rmse_m: metrics::compute(&trace).rmse_m,
        max_abs_pitch_rad: trace
            .state
            .iter()
            .map(|s| s.attitude_rad[0].abs())
            .fold(0.0, f64::max),
        saturated_steps_first_3_s: trace
            .state
            .iter()
            .take(steps_3_s)
            .filter(|s| {
                s.rotor_speeds_radps
                    .iter()
                    .any(|w| *w <= 0.0 || *w >= max_rotor)
            })
            .count(),
    }
}

/// Every axis's RMSE of `f` within `fraction` of the reduced model's.
fn assert_rmse_within(f: &Flight, reduced: &Flight, fraction: f64, case: &str) {
    for axis in 0..3 {
        assert!(
            (f.rmse_m[axis] - reduced.rmse_m[axis]).abs() <= fraction * reduced.rmse_m[axis],
            "{case}, axis {axis}: {} on the full model against {} on the reduced",
            f.rmse_m[axis],
            reduced.rmse_m[axis]
        );
    }
}

fn paper_a(model: ModelConfig) -> Scenario {
    Scenario {
        model,
        ..Scenario::paper_a()
    }
}

fn smc() -> ControllerConfig {
    ControllerConfig::by_name("smc", 0.02).unwrap()
}

#[test]
fn at_the_paper_s_start_the_yaw_step_saturates_the_rotors_and_smc_pitches_over() {
    println!("scenario A, full model, the paper's start (ψ = 0, ψ_d = π/3 from t = 0):");
    for config in common::all_experts() {
        let f = fly(&paper_a(FULL), &config);
        println!(
            "{:>10}: RMSE x {:.4} y {:.4} z {:.4} m, max |θ| {:.2} rad, rotors at 0 or at their limit in {} of \
             the first 3000 steps",
            config.name(),
            f.rmse_m[0],
            f.rmse_m[1],
            f.rmse_m[2],
            f.max_abs_pitch_rad,
            f.saturated_steps_first_3_s
        );
        assert!(
            f.saturated_steps_first_3_s > 500,
            "{}: {} saturated steps",
            config.name(),
            f.saturated_steps_first_3_s
        );
        if config.name() == "smc" {
            assert!(f.rmse_m[0] > 1.0, "SMC's x RMSE {}", f.rmse_m[0]);
            assert!(
                f.max_abs_pitch_rad > std::f64::consts::FRAC_PI_2,
                "SMC pitches over: max |θ| {}",
                f.max_abs_pitch_rad
            );
        } else {
            assert!(
                f.rmse_m[0] < 0.05,
                "{}: x RMSE {}",
                config.name(),
                f.rmse_m[0]
            );
        }
    }
}

#[test]
fn without_the_yaw_step_smc_flies_the_full_model_as_the_reduced_one() {
    let reduced = fly(&paper_a(ModelConfig::Reduced), &smc());
    assert!(reduced.rmse_m[0] < 0.05, "reduced: {:?}", reduced.rmse_m);
    let mut no_yaw = paper_a(FULL);
    if let ReferenceConfig::PaperArc { yaw_rad, .. } = &mut no_yaw.reference {
        *yaw_rad = 0.0;
    }
    let mut at_reference_yaw = paper_a(FULL);
    at_reference_yaw.initial_state.attitude_rad[2] = std::f64::consts::FRAC_PI_3;
    for (name, s) in [
        ("yaw reference 0", no_yaw),
        ("start at ψ = π/3", at_reference_yaw),
    ] {
        let f = fly(&s, &smc());
        println!("SMC, full model, {name}: RMSE {:?} m", f.rmse_m);
        assert_rmse_within(&f, &reduced, 0.01, name);
        assert!(
            f.max_abs_pitch_rad < 0.2,
            "{name}: max |θ| {}",
            f.max_abs_pitch_rad
        );
    }
}

#[test]
fn with_ten_times_the_yaw_authority_smc_flies_the_paper_s_start() {
    let reduced = fly(&paper_a(ModelConfig::Reduced), &smc());
    let mut s = paper_a(FULL);
    s.params.drag_torque_factor_n_m_s2 *= 10.0;
    let f = fly(&s, &smc());
    println!(
        "SMC, full model, 10 d: RMSE {:?} m, {} saturated steps",
        f.rmse_m, f.saturated_steps_first_3_s
    );
    assert_rmse_within(&f, &reduced, 0.05, "10 d");
}

#[test]
fn with_the_yaw_last_mixer_smc_flies_the_paper_s_start() {
    let reduced = fly(&paper_a(ModelConfig::Reduced), &smc());
    let mut s = paper_a(FULL);
    s.params.mixer = quadgym_env_core::params::Mixer::YawLast;
    let f = fly(&s, &smc());
    println!(
        "SMC, full model, yaw_last mixer: RMSE {:?} m, {} saturated steps",
        f.rmse_m, f.saturated_steps_first_3_s
    );
    assert_rmse_within(&f, &reduced, 0.05, "yaw_last");
}
