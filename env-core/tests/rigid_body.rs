//! The rigid-body model: torque-free tumbling of an asymmetric body conserves the world-frame angular momentum
//! and the rotational energy to 1e-9 (relative) over 10 s; the quaternion stays unit to 1e-12; near hover it
//! agrees with the paper's full model to first order (their difference shrinks with the square of the
//! perturbation); and a flip through 90° and back is integrated without a singularity.
// Test code: panics are the failure signal.
#![allow(clippy::unwrap_used, clippy::cast_precision_loss)]

use quadgym_env_core::model::rigid::{RigidBodyModel, RigidState, rotation_matrix};
use quadgym_env_core::{FullModel, Integrator, QuadrotorParams, State};

fn tumbling_body() -> QuadrotorParams {
    QuadrotorParams {
        inertia_kg_m2: [0.02, 0.03, 0.045],
        ..QuadrotorParams::paper()
    }
}

fn momentum_and_energy(p: &QuadrotorParams, s: &RigidState) -> ([f64; 3], f64) {
    let j = p.inertia_kg_m2;
    let w = s.body_rate_radps;
    let body = [j[0] * w[0], j[1] * w[1], j[2] * w[2]];
    let r = rotation_matrix(s.attitude_quaternion);
    let world = std::array::from_fn(|i| (0..3).map(|k| r[i][k] * body[k]).sum());
    (world, 0.5 * (0..3).map(|i| j[i] * w[i] * w[i]).sum::<f64>())
}

#[test]
fn torque_free_tumbling_conserves_momentum_and_energy() {
    let p = tumbling_body();
    let model = RigidBodyModel::new(p.clone(), 0.0);
    // Rotors at rest: no thrust, no torque; the body falls and tumbles about an axis near its middle one.
    let mut s = RigidBodyModel::rigid_state(&State {
        attitude_rad: [0.2, -0.3, 0.5],
        ..State::default()
    });
    s.body_rate_radps = [1.0, 0.5, -0.8];
    let (l0, e0) = momentum_and_energy(&p, &s);
    let norm = |v: [f64; 3]| v.iter().map(|x| x * x).sum::<f64>().sqrt();
    let mut worst_unit: f64 = 0.0;
    for _ in 0..10_000 {
        s = model.step_rigid(Integrator::Rk4, &s, [0.0; 4], [0.0; 3], 1e-3);
        let q = s.attitude_quaternion;
        worst_unit = worst_unit.max((q.iter().map(|v| v * v).sum::<f64>().sqrt() - 1.0).abs());
    }
    let (l1, e1) = momentum_and_energy(&p, &s);
    let dl = norm(std::array::from_fn(|i| l1[i] - l0[i])) / norm(l0);
    assert!(dl < 1e-9, "angular momentum drifts by {dl:e}");
    assert!(
        ((e1 - e0) / e0).abs() < 1e-9,
        "energy drifts by {:e}",
        (e1 - e0) / e0
    );
    assert!(worst_unit < 1e-12, "|q| - 1 reached {worst_unit:e}");
    // It really tumbled: the body rates changed a lot.
    assert!(
        (s.body_rate_radps[0] - 1.0).abs() > 0.1,
        "{:?}",
        s.body_rate_radps
    );
}

fn hover_start(eps: f64, p: &QuadrotorParams) -> State {
    State {
        position_in_world_m: [0.0, 0.0, 2.0],
        attitude_rad: [eps, -0.7 * eps, 0.5 * eps],
        attitude_rate_radps: [0.3 * eps, 0.2 * eps, -0.4 * eps],
        velocity_in_world_mps: [eps, 0.0, -eps],
        rotor_speeds_radps: [p.hover_rotor_speed_radps(); 4],
    }
}

fn gap_after(eps: f64) -> f64 {
    let p = QuadrotorParams::paper();
    let rigid = RigidBodyModel::new(p.clone(), 0.0);
    let full = FullModel::new(p.clone(), 0.0);
    let hover = p.hover_rotor_speed_radps();
    // A small differential on top of hover: pitch and yaw torques of the perturbation's order.
    let cmd = [
        hover * (1.0 + eps),
        hover,
        hover * (1.0 - eps),
        hover * (1.0 + 0.5 * eps),
    ];
    let (mut a, mut b) = (hover_start(eps, &p), hover_start(eps, &p));
    for _ in 0..500 {
        a = rigid.step(Integrator::Rk4, &a, cmd, [0.0; 3], 1e-3);
        b = full.step(Integrator::Rk4, &b, cmd, [0.0; 3], 1e-3);
    }
    let (x, y) = (a.to_array(), b.to_array());
    (0..12).map(|i| (x[i] - y[i]).abs()).fold(0.0, f64::max)
}

#[test]
fn near_hover_it_agrees_with_the_papers_full_model_to_first_order() {
    let (big, small) = (gap_after(1e-3), gap_after(1e-4));
    // Both models share every first-order term; their difference is second order in the perturbation.
    assert!(big < 100.0 * 1e-6, "gap {big:e} at eps = 1e-3");
    assert!(
        big / small > 50.0,
        "the gap shrinks like eps^2: {big:e} -> {small:e}"
    );
}

#[test]
fn a_flip_through_ninety_degrees_and_back_has_no_singularity() {
    let p = QuadrotorParams::paper();
    let model = RigidBodyModel::new(p.clone(), 0.0);
    let hover = p.hover_rotor_speed_radps();
    let mut s = RigidBodyModel::rigid_state(&State {
        position_in_world_m: [0.0, 0.0, 10.0],
        rotor_speeds_radps: [hover; 4],
        ..State::default()
    });
    // Front against rear with Ω1² + Ω3² kept at 2 Ω_h²: a pure pitch torque, no yaw torque.
    let pitch = |sign: f64| {
        let d: f64 = 0.15 * sign;
        [
            hover * (1.0 + d).sqrt(),
            hover,
            hover * (1.0 - d).sqrt(),
            hover,
        ]
    };
    let mut max_theta: f64 = 0.0;
    let mut phase = 0;
    for k in 0..20_000 {
        let env = RigidBodyModel::env_state(&s);
        let (theta, rate) = (env.attitude_rad[0], env.attitude_rate_radps[0]);
        assert!(
            env.to_array().iter().all(|v| v.is_finite()),
            "step {k}: {env:?}"
        );
        max_theta = max_theta.max(theta);
        // Nose up to 1 rad, brake (it coasts over the top, past 90°), fall back, brake again at 1 rad.
        phase = match phase {
            0 if theta > 1.0 => 1,
            1 if theta < 1.0 && rate < 0.0 => 2,
            2 if rate >= 0.0 => 3,
            other => other,
        };
        let cmd = match phase {
            0 | 2 => pitch(1.0),
            1 => pitch(-1.0),
            _ => break,
        };
        s = model.step_rigid(Integrator::Rk4, &s, cmd, [0.0; 3], 1e-3);
    }
    assert_eq!(phase, 3, "the flip came back");
    assert!(
        max_theta > std::f64::consts::FRAC_PI_2 + 0.2,
        "passed 90°: {max_theta}"
    );
    let back = RigidBodyModel::env_state(&s);
    assert!(
        back.attitude_rad[0].abs() < 0.2,
        "back near level: {back:?}"
    );
    assert!(
        back.attitude_rad[1].abs() < 1e-9 && back.attitude_rad[2].abs() < 1e-9,
        "a pure pitch: {back:?}"
    );
    let q = s.attitude_quaternion;
    assert!((q.iter().map(|v| v * v).sum::<f64>().sqrt() - 1.0).abs() < 1e-12);
}

/// The engine keeps the rigid body's quaternion between steps, where it once recovered the paper's angles from it
/// after every physics step and rebuilt the quaternion from them before the next: the two paths differ by
/// rounding only (the one change of bits of the move to SIMD lanes), here after 10 s of an aggressive flight.
#[test]
fn keeping_the_quaternion_differs_from_the_angle_round_trip_by_rounding_only() {
    let p = QuadrotorParams::crazyflie();
    let model = RigidBodyModel::new(p.clone(), 0.02);
    let hover = p.hover_rotor_speed_radps();
    let start = State {
        position_in_world_m: [0.0, 0.0, 2.0],
        attitude_rad: [0.3, -0.2, 0.7],
        rotor_speeds_radps: [hover; 4],
        ..State::default()
    };
    let (mut kept, mut round_trip) = (RigidBodyModel::rigid_state(&start), start);
    let mut worst: f64 = 0.0;
    for k in 0..10_000 {
        let t = f64::from(k) * 1e-3;
        let cmd = [
            hover * (1.0 + 0.05 * (7.0 * t).sin()),
            hover * (1.0 - 0.04 * (5.0 * t).cos()),
            hover * (1.0 + 0.03 * (3.0 * t).sin()),
            hover * (1.0 - 0.02 * (11.0 * t).sin()),
        ];
        kept = model.step_rigid(Integrator::Rk4, &kept, cmd, [0.0; 3], 1e-3);
        round_trip = model.step(Integrator::Rk4, &round_trip, cmd, [0.0; 3], 1e-3);
        let (a, b) = (
            RigidBodyModel::env_state(&kept).to_array(),
            round_trip.to_array(),
        );
        worst = worst.max((0..12).map(|i| (a[i] - b[i]).abs()).fold(0.0, f64::max));
    }
    // It flew: the attitude wandered far from the start.
    let end = RigidBodyModel::env_state(&kept);
    assert!(end.to_array().iter().all(|v| v.is_finite()));
    assert!((end.attitude_rad[2] - 0.7).abs() > 0.1, "{end:?}");
    assert!(worst < 1e-9, "the paths drift apart by {worst:e}");
    assert!(worst > 0.0, "the paths are not the same bits");
}
