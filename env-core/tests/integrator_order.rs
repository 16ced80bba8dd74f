//! Convergence order: a method of order p has global error ∝ dt^p, so halving dt divides the error by 2^p —
//! about 16 for RK4 and 2 for Euler. The test problem is a non-trivial tilted flight (constant pitch and roll
//! accelerations with thrust above hover) whose x, y depend on sin/cos of the angles; the reference solution
//! is RK4 at dt/64.

// Test code: panics are the failure signal, exact float equality is the determinism check.
#![allow(
    clippy::unwrap_used,
    clippy::float_cmp,
    clippy::cast_possible_truncation,
    clippy::cast_sign_loss
)]

use quadgym_env_core::{
    Integrator, Model, ModelConfig, PlantInput, QuadrotorParams, State, state::Command,
};

fn run(integrator: Integrator, dt: f64, t_end: f64) -> [f64; 12] {
    let model = Model::new(ModelConfig::Reduced, QuadrotorParams::paper()).unwrap();
    let u = Command::Virtual(PlantInput {
        thrust_n: 16.0,
        angular_accel_radps2: [0.3, -0.2, 0.1],
    });
    let mut s = State::at_rest([0.0, 0.0, 1.0]);
    let n = (t_end / dt).round() as usize;
    for _ in 0..n {
        s = model
            .step(integrator, &s, &u, [0.1, -0.2, 0.3], dt)
            .unwrap();
    }
    s.to_array()
}

fn error(a: &[f64; 12], b: &[f64; 12]) -> f64 {
    a.iter()
        .zip(b)
        .map(|(x, y)| (x - y).abs())
        .fold(0.0, f64::max)
}

#[test]
fn rk4_is_fourth_order_and_euler_first() {
    let t_end = 2.0;
    let reference = run(Integrator::Rk4, 0.1 / 64.0, t_end);
    let e1 = error(&run(Integrator::Rk4, 0.1, t_end), &reference);
    let e2 = error(&run(Integrator::Rk4, 0.05, t_end), &reference);
    let ratio = e1 / e2;
    assert!(
        (14.0..18.0).contains(&ratio),
        "RK4 error ratio {ratio} ({e1:e} / {e2:e})"
    );

    let e1 = error(&run(Integrator::Euler, 0.01, t_end), &reference);
    let e2 = error(&run(Integrator::Euler, 0.005, t_end), &reference);
    let ratio = e1 / e2;
    assert!((1.8..2.2).contains(&ratio), "Euler error ratio {ratio}");
}
