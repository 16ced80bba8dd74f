//! Eq. 1 with τ = J u + C(η, η̇) η̇ gives η̈ = J⁻¹(J u + C η̇ − C η̇) = u: the full rigid-body model
//! collapses onto the paper's reduced model (Eq. 2-3). At any state the two derivatives must agree to rounding;
//! along a trajectory they may differ only because the rotor command is held over each 1 ms step while η̇ moves.

// Test code: panics are the failure signal, exact float equality is the determinism check.
#![allow(
    clippy::unwrap_used,
    clippy::float_cmp,
    clippy::cast_possible_truncation,
    clippy::cast_sign_loss
)]

use quadgym_env_core::model::full::FullDrive;
use quadgym_env_core::{
    Command, Dynamics, FullModel, Model, ModelConfig, PlantInput, QuadrotorParams, ReducedModel,
    State,
};

fn states() -> Vec<(State, PlantInput)> {
    let mut out = Vec::new();
    for k in 0..50 {
        let f = f64::from(k);
        let s = State {
            position_in_world_m: [0.1 * f, -0.2, 1.0],
            attitude_rad: [0.3 * (0.7 * f).sin(), 0.25 * (1.3 * f).cos(), 0.1 * f],
            velocity_in_world_mps: [0.5, -0.3 * (f * 0.2).sin(), 0.2],
            attitude_rate_radps: [
                0.8 * (f * 0.9).sin(),
                -0.6 * (f * 0.4).cos(),
                0.5 * (f * 0.3).sin(),
            ],
            rotor_speeds_radps: [0.0; 4],
        };
        let u = PlantInput {
            thrust_n: 14.0 + (f * 0.5).sin(),
            angular_accel_radps2: [2.0 * (f * 0.1).cos(), -1.5 * (f * 0.2).sin(), 0.3],
        };
        out.push((s, u));
    }
    out
}

#[test]
fn derivatives_agree_at_every_state() {
    for params in [
        QuadrotorParams::paper(),
        QuadrotorParams {
            rotor_inertia_kg_m2: 0.0,
            ..QuadrotorParams::os4()
        },
    ] {
        let full = FullModel::new(params.clone(), 0.0);
        let reduced = ReducedModel::new(params);
        for (s, u) in states() {
            let force = [0.2, -0.1, 0.3];
            let cmd = full.rotor_command_from_virtual(&s, &u);
            let d_full = full
                .derivative(
                    &s,
                    &FullDrive {
                        rotor_command_radps: cmd,
                        force_in_world_n: force,
                    },
                )
                .to_array();
            let d_red = reduced.derivative(&s, &u, force);
            for i in 0..12 {
                assert!(
                    (d_full[i] - d_red[i]).abs() < 1e-9 * (1.0 + d_red[i].abs()),
                    "component {i}: {} vs {}",
                    d_full[i],
                    d_red[i]
                );
            }
        }
    }
}

fn max_gap(dt: f64) -> (f64, f64) {
    let params = QuadrotorParams::paper();
    let full = Model::new(
        ModelConfig::Full {
            motor_time_constant_secs: 0.0,
        },
        params.clone(),
    )
    .unwrap();
    let reduced = Model::new(ModelConfig::Reduced, params).unwrap();
    let (mut a, mut b) = (
        State::at_rest([0.0, 0.0, 1.0]),
        State::at_rest([0.0, 0.0, 1.0]),
    );
    let n = (5.0 / dt).round() as usize;
    for k in 0..n {
        let t = k as f64 * dt;
        let u = Command::Virtual(PlantInput {
            thrust_n: 15.0,
            angular_accel_radps2: [0.5 * t.sin(), -0.4 * (2.0 * t).cos(), 0.2],
        });
        a = full
            .step(quadgym_env_core::Integrator::Rk4, &a, &u, [0.0; 3], dt)
            .unwrap();
        b = reduced
            .step(quadgym_env_core::Integrator::Rk4, &b, &u, [0.0; 3], dt)
            .unwrap();
    }
    let (a, b) = (a.to_array(), b.to_array());
    let gap = (0..12).map(|i| (a[i] - b[i]).abs()).fold(0.0, f64::max);
    let scale = b.iter().map(|v| v.abs()).fold(0.0, f64::max);
    (gap, scale)
}

#[test]
fn trajectories_agree_under_the_virtual_command() {
    // The only gap is the zero-order hold of C η̇ over a step, so it must shrink linearly with dt.
    let (gap_1ms, scale) = max_gap(1e-3);
    let (gap_half, _) = max_gap(5e-4);
    assert!(gap_1ms / scale < 2e-4, "relative gap {}", gap_1ms / scale);
    let ratio = gap_1ms / gap_half;
    assert!((1.8..2.2).contains(&ratio), "gap ratio {ratio}");
}
