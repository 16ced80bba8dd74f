//! Torque-free rotation: with equal rotor speeds the thrust is symmetric, τ = 0 and the rotor gyroscopic
//! term vanishes, so the full model obeys J ω̇ = −ω × J ω (body rates ≈ Euler rates in η order).
//! Since ω · (ω × J ω) = 0, the rotational kinetic energy ½ Σ J_i ω_i² is conserved, and so is |J ω|.
//! RK4 at 1 ms must keep both to 1e-9 relative over 5 s of tumbling.

// Test code: panics are the failure signal, exact float equality is the determinism check.
#![allow(
    clippy::unwrap_used,
    clippy::float_cmp,
    clippy::cast_possible_truncation,
    clippy::cast_sign_loss
)]

use quadgym_env_core::model::RotorPlant;
use quadgym_env_core::{Command, Integrator, Model, ModelConfig, QuadrotorParams, State};

#[test]
fn torque_free_tumbling_conserves_energy_and_momentum() {
    let model = Model::new(
        ModelConfig::Full {
            motor_time_constant_secs: 0.0,
        },
        QuadrotorParams::paper(),
    )
    .unwrap();
    let Model::Rotors(RotorPlant::Full(full)) = &model else {
        unreachable!()
    };
    let j = full.inertia_eta_kg_m2();
    let mut s = State {
        attitude_rate_radps: [1.0, -2.0, 3.0],
        ..State::at_rest([0.0, 0.0, 10.0])
    };
    let energy = |s: &State| {
        (0..3)
            .map(|i| 0.5 * j[i] * s.attitude_rate_radps[i].powi(2))
            .sum::<f64>()
    };
    let momentum = |s: &State| {
        (0..3)
            .map(|i| (j[i] * s.attitude_rate_radps[i]).powi(2))
            .sum::<f64>()
            .sqrt()
    };
    let (e0, h0) = (energy(&s), momentum(&s));
    let equal = Command::RotorSpeeds {
        rotor_speeds_radps: [500.0; 4],
    };
    for _ in 0..5000 {
        s = model
            .step(Integrator::Rk4, &s, &equal, [0.0; 3], 1e-3)
            .unwrap();
    }
    assert!(
        ((energy(&s) - e0) / e0).abs() < 1e-9,
        "energy drift {}",
        (energy(&s) - e0) / e0
    );
    assert!(((momentum(&s) - h0) / h0).abs() < 1e-9);
    // The motion is not trivial: the rates themselves changed.
    assert!((s.attitude_rate_radps[0] - 1.0).abs() > 1e-3);
}
