//! An episode of the full model starts with its rotors at the hover speed of its own plant.
//!
//! With a first-order motor lag Ω̇ = (Ω_cmd − Ω)/τ, rotors starting from rest deliver no thrust at first: a
//! vehicle placed on its reference then falls about g t²/2 until the rotors catch up (about 12 cm in the first
//! half second at τ = 0.02 s). Started at Ω_hover = √(m g / 4b) with zero action (thrust m g, no angular
//! acceleration) the vehicle is in equilibrium, so it must hold its start: drag is zero at rest and the mixer maps
//! the hover command back to Ω_hover exactly, up to rounding.
// Test code: panics are the failure signal; the start speed is set, not computed, so it is compared exactly.
#![allow(clippy::unwrap_used, clippy::float_cmp)]

use std::sync::Arc;

use quadgym_env_core::{EnvConfig, ModelConfig, NoExperts, QuadEnv, Scenario};

fn hover_config(mass_range_kg: Option<[f64; 2]>) -> EnvConfig {
    let mut config = EnvConfig::new(Scenario {
        model: ModelConfig::Full {
            motor_time_constant_secs: 0.02,
        },
        duration_secs: 2.0,
        control_decimation: 10,
        ..Scenario::hover()
    });
    config.start_at_reference = true;
    config.randomisation.mass_range_kg = mass_range_kg;
    config
}

#[test]
fn the_full_model_with_motor_lag_holds_its_hover_start_for_a_second() {
    let mut env = QuadEnv::new(hover_config(None), Arc::new(NoExperts)).unwrap();
    env.reset(Some(0)).unwrap();
    let start = env.state().unwrap();
    let hover = env.config().scenario.params.hover_rotor_speed_radps();
    assert_eq!(start.rotor_speeds_radps, [hover; 4]);
    for _ in 0..100 {
        env.step(&[0.0; 4]).unwrap();
    }
    let now = env.state().unwrap();
    assert!((env.time_secs() - 1.0).abs() < 1e-9);
    for a in 0..3 {
        let drift = (now.position_in_world_m[a] - start.position_in_world_m[a]).abs();
        assert!(drift < 1e-3, "axis {a} drifted {drift} m in 1 s");
    }
}

#[test]
fn the_start_rotor_speed_follows_the_drawn_mass() {
    let mut env = QuadEnv::new(hover_config(Some([1.2, 1.8])), Arc::new(NoExperts)).unwrap();
    for seed in 0..5 {
        env.reset(Some(seed)).unwrap();
        let mass = env.plant_mass_kg().unwrap();
        let params = env.config().scenario.params.clone().with_mass(mass);
        let expected = params.hover_rotor_speed_radps();
        assert_eq!(env.state().unwrap().rotor_speeds_radps, [expected; 4]);
    }
}
