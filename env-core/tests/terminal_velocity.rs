//! Terminal velocity under drag: with u3 = 0, m ż' = −m g − Kz ż. From rest,
//! ż(t) = v_t (1 − e^{−t/τ}) with v_t = −m g / Kz and τ = m / Kz, and
//! z(t) = z0 + v_t (t − τ (1 − e^{−t/τ})). A large Kz = 0.5 N·s/m gives τ = 3 s, so 20 s reach v_t.

// Test code: panics are the failure signal, exact float equality is the determinism check.
#![allow(
    clippy::unwrap_used,
    clippy::float_cmp,
    clippy::cast_possible_truncation,
    clippy::cast_sign_loss
)]

use quadgym_env_core::{Command, PlantInput, QuadrotorParams, Scenario, Simulator, State};

#[test]
fn falling_with_drag_matches_the_closed_form() {
    let params = QuadrotorParams {
        translational_drag_n_s_per_m: [0.5, 0.5, 0.5],
        ..QuadrotorParams::paper()
    };
    let (m, g, k) = (params.mass_kg, params.gravity_mps2, 0.5);
    let scenario = Scenario {
        params,
        initial_state: State::at_rest([0.0, 0.0, 0.0]),
        ..Scenario::hover()
    };
    let mut sim = Simulator::new(&scenario).unwrap();
    let off = Command::Virtual(PlantInput::hover(0.0));
    let (v_t, tau) = (-m * g / k, m / k);
    for _ in 0..20_000 {
        sim.step(&off).unwrap();
    }
    let t = sim.time_secs();
    let s = sim.state();
    let v = v_t * (1.0 - (-t / tau).exp());
    let z = v_t * (t - tau * (1.0 - (-t / tau).exp()));
    assert!(
        (s.velocity_in_world_mps[2] - v).abs() < 1e-9,
        "{} vs {v}",
        s.velocity_in_world_mps[2]
    );
    assert!(
        (s.position_in_world_m[2] - z).abs() < 1e-8,
        "{} vs {z}",
        s.position_in_world_m[2]
    );
    // After 20 s ≈ 6.7 τ the speed is within 0.2 % of terminal.
    assert!((s.velocity_in_world_mps[2] / v_t - 1.0).abs() < 2e-3);
}
