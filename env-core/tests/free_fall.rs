//! Free fall: with u3 = 0 and no drag, Eq. 3 reduces to z̈ = −g, so z(t) = z0 − g t² / 2 and ż = −g t.
//! RK4 integrates polynomials of degree ≤ 4 exactly, so only rounding separates the two.

// Test code: panics are the failure signal, exact float equality is the determinism check.
#![allow(
    clippy::unwrap_used,
    clippy::float_cmp,
    clippy::cast_possible_truncation,
    clippy::cast_sign_loss
)]

use quadgym_env_core::{Command, PlantInput, QuadrotorParams, Scenario, Simulator, State};

#[test]
fn free_fall_follows_the_parabola() {
    let params = QuadrotorParams {
        translational_drag_n_s_per_m: [0.0; 3],
        ..QuadrotorParams::paper()
    };
    let scenario = Scenario {
        params,
        initial_state: State::at_rest([0.0, 0.0, 100.0]),
        ..Scenario::hover()
    };
    let g = scenario.params.gravity_mps2;
    let mut sim = Simulator::new(&scenario).unwrap();
    let off = Command::Virtual(PlantInput::hover(0.0));
    for k in 1..=3000 {
        sim.step(&off).unwrap();
        if k % 500 == 0 {
            let t = sim.time_secs();
            let s = sim.state();
            assert!(
                (s.position_in_world_m[2] - (100.0 - 0.5 * g * t * t)).abs() < 1e-9,
                "t = {t}"
            );
            assert!(
                (s.velocity_in_world_mps[2] + g * t).abs() < 1e-10,
                "t = {t}"
            );
        }
    }
}
