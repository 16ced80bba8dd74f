//! Hover equilibrium: at rest and level, with u3 = m g and no wind, Eq. 3 gives
//! m z̈ = cos0 cos0 · m g − m g − Kz · 0 = 0 and ẍ = ÿ = 0, so the vehicle must stay put.
//! Over 10 s at 1 kHz RK4 the position may drift only by rounding: we require 1e-9 m.

// Test code: panics are the failure signal, exact float equality is the determinism check.
#![allow(
    clippy::unwrap_used,
    clippy::float_cmp,
    clippy::cast_possible_truncation,
    clippy::cast_sign_loss
)]

use quadgym_env_core::{Command, ModelConfig, PlantInput, Scenario, Simulator};

#[test]
fn hover_thrust_holds_position_for_ten_seconds() {
    for model in [
        ModelConfig::Reduced,
        ModelConfig::Full {
            motor_time_constant_secs: 0.0,
        },
    ] {
        let scenario = Scenario {
            model,
            ..Scenario::hover()
        };
        let mut sim = Simulator::new(&scenario).unwrap();
        let u = Command::Virtual(PlantInput::hover(scenario.params.hover_thrust_n()));
        for _ in 0..10_000 {
            sim.step(&u).unwrap();
        }
        let p = sim.state().position_in_world_m;
        assert!((sim.time_secs() - 10.0).abs() < 1e-12);
        assert!(p[0].abs() < 1e-9 && p[1].abs() < 1e-9, "{model:?}: {p:?}");
        assert!((p[2] - 2.0).abs() < 1e-9, "{model:?}: z = {}", p[2]);
    }
}
