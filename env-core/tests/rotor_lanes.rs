//! The rotor plants on SIMD lanes equal their scalar models bit for bit: a physics-only batch of the full model
//! and of the rigid body, mixing vehicles of both rotor layouts (the paper's `+`, the OS4 with rotor inertia,
//! the Crazyflie's `×`) in one block, with and without motor lag, under Dryden wind and the paper's gusts, run
//! at every SIMD level this CPU has, gives exactly the states of [`FullModel::step`] and
//! [`RigidBodyModel::step_rigid`] stepped one env at a time (the rigid body keeping its quaternion, as the lanes
//! do).
// Test code: panics are the failure signal, exact float equality is the point.
#![allow(clippy::unwrap_used, clippy::float_cmp, clippy::cast_precision_loss)]

mod common;

use quadgym_env_core::model::rigid::RigidBodyModel;
use quadgym_env_core::{
    FullModel, Integrator, ModelConfig, PlantInput, QuadrotorParams, Scenario, SimdLevel, State,
    Wind,
};

const SEED: u64 = 40;

fn vehicles(n: usize) -> Vec<QuadrotorParams> {
    let presets = [
        QuadrotorParams::paper(),
        QuadrotorParams::os4(),
        QuadrotorParams::crazyflie(),
    ];
    (0..n).map(|i| presets[i % 3].clone()).collect()
}

fn scenario(model: ModelConfig) -> Scenario {
    common::windy(
        model,
        Scenario {
            // Tilted and yawed, rotors at rest: the lagged motors spin up, the others start at their commands.
            initial_state: State {
                position_in_world_m: [0.0, 0.0, 2.0],
                attitude_rad: [0.05, -0.03, 0.4],
                attitude_rate_radps: [0.2, -0.1, 0.3],
                ..State::default()
            },
            ..Scenario::hover()
        },
    )
}

/// A virtual input about hover for vehicle `p`, different per env and step, large enough to reach the rotor
/// limits now and then.
fn input(p: &QuadrotorParams, env: usize, k: usize) -> PlantInput {
    let (e, t) = (env as f64, k as f64 * 1e-3);
    PlantInput {
        thrust_n: p.hover_thrust_n() * (1.0 + 0.3 * (t * (3.0 + 0.1 * e)).sin()),
        angular_accel_radps2: [
            4.0 * (5.0 * t + e).sin(),
            -3.0 * (4.0 * t - e).cos(),
            1.5 * (2.0 * t + 0.3 * e).sin(),
        ],
    }
}

/// Env `env` stepped alone by the scalar model: the full model on its env state, the rigid body on its
/// quaternion state.
fn scalar(model: ModelConfig, p: &QuadrotorParams, env: usize, steps: usize) -> State {
    let s = scenario(model);
    let tau = model.motor_time_constant_secs().unwrap();
    let full = FullModel::new(p.clone(), tau);
    let rigid = RigidBodyModel::new(p.clone(), tau);
    let mut wind = Wind::new(&s.wind, SEED + env as u64).unwrap();
    let dt = s.physics_dt_secs;
    let mut state = s.initial_state;
    let mut body = RigidBodyModel::rigid_state(&state);
    for k in 0..steps {
        let force = wind.sample(k as f64 * dt, dt);
        let u = input(p, env, k);
        if is_full(model) {
            let cmd = full.rotor_command_from_virtual(&state, &u);
            state = full.step(Integrator::Rk4, &state, cmd, force, dt);
        } else {
            let cmd = rigid.rotor_command_from_virtual(&RigidBodyModel::env_state(&body), &u);
            body = rigid.step_rigid(Integrator::Rk4, &body, cmd, force, dt);
        }
    }
    if is_full(model) {
        state
    } else {
        RigidBodyModel::env_state(&body)
    }
}

fn is_full(model: ModelConfig) -> bool {
    matches!(model, ModelConfig::Full { .. })
}

#[test]
fn the_rotor_lanes_give_the_scalar_models_bits_at_every_simd_level() {
    let (n, steps) = (13, 1200);
    let params = vehicles(n);
    for model in [
        ModelConfig::Full {
            motor_time_constant_secs: 0.0,
        },
        ModelConfig::Full {
            motor_time_constant_secs: 0.02,
        },
        ModelConfig::RigidBody {
            motor_time_constant_secs: 0.0,
        },
        ModelConfig::RigidBody {
            motor_time_constant_secs: 0.02,
        },
    ] {
        let expected: Vec<_> = (0..n)
            .map(|i| scalar(model, &params[i], i, steps).to_full_array())
            .collect();
        // The vehicles flew apart and spun their rotors: the comparison is not of resting states.
        assert!(expected.iter().all(|s| s.iter().all(|v| v.is_finite())));
        assert!(expected[0][..12] != expected[1][..12] && expected[1][..12] != expected[2][..12]);
        assert!(
            expected.iter().all(|s| s[12..16].iter().all(|w| *w > 0.0)),
            "{model:?}"
        );
        for level in SimdLevel::available() {
            let got: Vec<_> =
                common::batch_states(&scenario(model), &params, SEED, level, steps, |i, k| {
                    input(&params[i], i, k)
                })
                .iter()
                .map(State::to_full_array)
                .collect();
            for i in 0..n {
                assert_eq!(got[i], expected[i], "{model:?} {level:?} env {i}");
            }
        }
    }
}
