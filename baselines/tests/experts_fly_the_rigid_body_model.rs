//! The experts on the rigid-body model (quaternion attitude, body rates) through the rotor mixer.
//!
//! The paper's tilt law turns a desired acceleration into θ_d, φ_d for the paper's thrust direction
//! (−sin θ, cos θ sin φ, cos θ cos φ), which leaves out the yaw; a rigid body's thrust turns with ψ. So on the
//! paper's arc and wind at ψ = 0 every expert flies the rigid body as it flies the paper's full model (the
//! models differ at second order near level flight), while at the paper's ψ = π/3 the tilt commands point the
//! wrong way and the experts lose the reference (measured in the second test). With the yaw-aware tilt law
//! (`NominalModel::yaw_aware_tilt`, the env option `yaw_aware_tilt`) they fly it at ψ = π/3 too (third test).
// Test code: panics are the failure signal.
#![allow(clippy::unwrap_used)]

mod common;

use quadgym_baselines::{metrics, run::run_episode};
use quadgym_env_core::{ModelConfig, ReferenceConfig, Scenario};

fn scenario_a(model: ModelConfig, yaw_rad: f64) -> Scenario {
    let mut s = Scenario {
        model,
        ..Scenario::paper_a()
    };
    if let ReferenceConfig::PaperArc { yaw_rad: yaw, .. } = &mut s.reference {
        *yaw = yaw_rad;
    }
    s
}

/// Scenario A on the rigid body with its yaw `yaw_rad` from the start (the vehicle starts at that yaw, as the envs
/// start on the reference): the tilt law alone, without the yaw step. The paper's start at ψ = 0 with a π/3 yaw
/// reference asks for more yaw torque than the paper vehicle's rotors give (d/b = 9 mm), and the saturated mixer
/// then also starves roll and pitch: that start flips the rigid body for some experts whichever tilt law they use.
fn held_yaw(yaw_rad: f64) -> Scenario {
    let mut s = scenario_a(RIGID, yaw_rad);
    s.initial_state.attitude_rad[2] = yaw_rad;
    s
}

const RIGID: ModelConfig = ModelConfig::RigidBody {
    motor_time_constant_secs: 0.0,
};
const FULL: ModelConfig = ModelConfig::Full {
    motor_time_constant_secs: 0.0,
};

#[test]
fn at_zero_yaw_every_expert_flies_the_rigid_body_as_the_full_model() {
    for config in common::all_experts() {
        let a = metrics::compute(&run_episode(&scenario_a(RIGID, 0.0), &config, 0).unwrap());
        let b = metrics::compute(&run_episode(&scenario_a(FULL, 0.0), &config, 0).unwrap());
        assert!(
            a.max_error_m < 0.2,
            "{}: max |e| {}",
            config.name(),
            a.max_error_m
        );
        for axis in 0..3 {
            assert!(
                (a.rmse_m[axis] - b.rmse_m[axis]).abs() <= 0.1 * b.rmse_m[axis] + 1e-3,
                "{} axis {axis}: RMSE {} on the rigid body against {} on the full model",
                config.name(),
                a.rmse_m[axis],
                b.rmse_m[axis]
            );
        }
    }
}

#[test]
fn at_the_papers_yaw_the_yaw_free_tilt_law_loses_the_rigid_body() {
    // Held at ψ = π/3 from the start, so that only the tilt law differs from the level run.
    let lost = common::all_experts()
        .iter()
        .filter(|config| {
            let m = metrics::compute(
                &run_episode(&held_yaw(std::f64::consts::FRAC_PI_3), config, 0).unwrap(),
            );
            m.max_error_m > 1.0
        })
        .count();
    assert!(
        lost > 0,
        "the yaw-free tilt law should fail somewhere on the rigid body at ψ = π/3"
    );
}

#[test]
fn with_yaw_aware_tilt_every_expert_flies_the_rigid_body_at_the_papers_yaw() {
    for mut config in common::all_experts() {
        config.set_nominal(quadgym_baselines::controllers::NominalModel {
            yaw_aware_tilt: true,
            ..Default::default()
        });
        let yawed = metrics::compute(
            &run_episode(&held_yaw(std::f64::consts::FRAC_PI_3), &config, 0).unwrap(),
        );
        let level = metrics::compute(&run_episode(&scenario_a(RIGID, 0.0), &config, 0).unwrap());
        assert!(
            yawed.max_error_m < 0.2,
            "{}: max |e| {} at psi = pi/3",
            config.name(),
            yawed.max_error_m
        );
        // The wind is fixed in the world, so the yawed run sees it from another angle: close, not equal.
        let sum = |m: &metrics::Metrics| m.rmse_m.iter().sum::<f64>();
        assert!(
            sum(&yawed) <= 1.5 * sum(&level) + 1e-3,
            "{}: RMSE {:?} at psi = pi/3 against {:?} at 0",
            config.name(),
            yawed.rmse_m,
            level.rmse_m
        );
    }
}

/// The paper's start (ψ = 0, the π/3 yaw reference from t = 0) on the rigid body: the `direct` mixer, saturated by
/// the yaw step, starves roll and pitch and every expert flips; the `yaw_last` mixer delivers thrust and tilt and
/// cuts only the yaw. With the yaw-aware tilt law every expert then flies it and the yaw settles within 2 s; with
/// the yaw-free law they stay within 0.5 m (the yaw settles only after 40 s there).
#[test]
fn with_the_yaw_last_mixer_the_experts_fly_the_papers_start() {
    for yaw_aware_tilt in [false, true] {
        for mut config in common::all_experts() {
            config.set_nominal(quadgym_baselines::controllers::NominalModel {
                yaw_aware_tilt,
                ..Default::default()
            });
            let name = config.name();
            let mut s = scenario_a(RIGID, std::f64::consts::FRAC_PI_3);
            let direct = metrics::compute(&run_episode(&s, &config, 0).unwrap());
            s.params.mixer = quadgym_env_core::params::Mixer::YawLast;
            let last = metrics::compute(&run_episode(&s, &config, 0).unwrap());
            println!(
                "yaw_aware_tilt={yaw_aware_tilt} {name}: direct RMSE {:?} max {:.3} m; yaw_last RMSE {:?} max \
                 {:.3} m, yaw settled after {:?} s",
                direct.rmse_m,
                direct.max_error_m,
                last.rmse_m,
                last.max_error_m,
                last.yaw_settling_secs
            );
            assert!(
                direct.max_error_m > 1.0,
                "{name}: the direct mixer flew the paper's start"
            );
            if yaw_aware_tilt {
                assert!(
                    last.max_error_m < 0.1,
                    "{name}: max |e| {}",
                    last.max_error_m
                );
                assert!(
                    last.yaw_settling_secs.is_some_and(|t| t < 2.0),
                    "{name}: {last:?}"
                );
            } else {
                assert!(
                    last.max_error_m < 0.5,
                    "{name}: max |e| {}",
                    last.max_error_m
                );
            }
        }
    }
}
