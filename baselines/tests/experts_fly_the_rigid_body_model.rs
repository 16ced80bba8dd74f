//! The experts on the rigid-body model (quaternion attitude, body rates) through the rotor mixer.
//!
//! The paper's tilt law turns a desired acceleration into θ_d, φ_d for the paper's thrust direction
//! (−sin θ, cos θ sin φ, cos θ cos φ), which leaves out the yaw; a rigid body's thrust turns with ψ. So on the
//! paper's arc and wind at ψ = 0 every expert flies the rigid body as it flies the paper's full model (the
//! models differ at second order near level flight), while at the paper's ψ = π/3 the tilt commands point the
//! wrong way and the experts lose the reference (measured in the second test; yaw-aware tilt commands are
//! future work, in the README's Sim-to-real section).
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
    let lost = common::all_experts()
        .iter()
        .filter(|config| {
            let m = metrics::compute(
                &run_episode(&scenario_a(RIGID, std::f64::consts::FRAC_PI_3), config, 0).unwrap(),
            );
            m.max_error_m > 1.0
        })
        .count();
    assert!(
        lost > 0,
        "the yaw-free tilt law should fail somewhere on the rigid body at ψ = π/3"
    );
}
