//! The vehicle drawn between two presets (`vehicle_blend`), the hover-thrust observation, and the `robust`
//! preset of `quadgym/Robust-v0` that combines them with every other sim-to-real option.
// Test code: panics are the failure signal; exact float equality is the point.
#![allow(clippy::unwrap_used, clippy::float_cmp)]

mod common;

use std::sync::Arc;

use quadgym_env_core::{Error, NoExperts, QuadEnv, QuadrotorParams, options};
use serde_json::{Map, Value, json};

fn given(v: &Value) -> Map<String, Value> {
    v.as_object().unwrap().clone()
}

fn robust() -> quadgym_env_core::EnvConfig {
    options::resolve("robust", &Map::new()).unwrap().1
}

#[test]
fn drawn_vehicles_lie_between_the_presets_repeat_per_seed_and_are_observed() {
    let (cf, paper) = (QuadrotorParams::crazyflie(), QuadrotorParams::paper());
    let mut e = QuadEnv::new(robust(), Arc::new(NoExperts)).unwrap();
    let n = e.observation_size();
    let mut masses = Vec::new();
    for seed in 0..200 {
        let obs = e.reset(Some(seed)).unwrap();
        let (p, tau) = e.plant().unwrap();
        assert!(
            p.mass_kg >= cf.mass_kg && p.mass_kg <= paper.mass_kg,
            "mass {}",
            p.mass_kg
        );
        assert!(
            (0.01..=0.04).contains(&tau.unwrap()),
            "motor time constant {tau:?}"
        );
        p.validate().unwrap();
        // The last observation is the drawn plant's hover thrust fraction (the delay repeats the reset row).
        let fraction = p.hover_thrust_fraction();
        assert!(fraction > 0.0 && fraction <= 1.0);
        #[allow(clippy::cast_possible_truncation)]
        let expected = fraction as f32;
        assert_eq!(obs[n - 1], expected, "seed {seed}");
        masses.push(p.mass_kg);
        let again = e.reset(Some(seed)).unwrap();
        assert_eq!(obs, again, "seed {seed} repeats");
        assert_eq!(e.plant().unwrap().0, p);
    }
    // Geometric: the median vehicle is near sqrt(0.027 · 1.5) = 0.2 kg, far below the arithmetic mean.
    masses.sort_by(f64::total_cmp);
    let median = masses[masses.len() / 2];
    assert!((0.12..0.33).contains(&median), "median mass {median}");
    assert!(
        masses[0] < 0.05 && masses[masses.len() - 1] > 1.0,
        "{masses:?}"
    );
}

#[test]
fn the_robust_batch_draws_per_env_and_equals_the_scalar_envs() {
    let c = robust();
    let n = 9;
    let (mut v, mut scalars) = common::batch_and_scalars(&c, n, 40);
    let masses: Vec<f64> = (0..n).map(|i| v.plant(i).unwrap().0.mass_kg).collect();
    for i in 1..n {
        assert_ne!(masses[i], masses[0], "env {i} drew env 0's vehicle");
    }
    common::step_in_lockstep(&mut v, &mut scalars, 60, |step| {
        (0..n * 4)
            .map(|k| 0.3 * ((step * 7 + k) as f64 * 0.37).sin())
            .collect()
    });
}

#[test]
fn the_robust_batch_in_motor_forces_mode_equals_the_scalar_envs() {
    let (_, c) =
        options::resolve("robust", &given(&json!({"action_mode": "motor_forces"}))).unwrap();
    let n = 9;
    let (mut v, mut scalars) = common::batch_and_scalars(&c, n, 41);
    common::step_in_lockstep(&mut v, &mut scalars, 60, |step| {
        (0..n * 4)
            .map(|k| -0.1 + 0.3 * ((step * 5 + k) as f64 * 0.41).sin())
            .collect()
    });
}

#[test]
fn the_robust_batch_in_body_rates_mode_equals_the_scalar_envs() {
    let (_, c) = options::resolve("robust", &given(&json!({"action_mode": "body_rates"}))).unwrap();
    let n = 9;
    let (mut v, mut scalars) = common::batch_and_scalars(&c, n, 43);
    common::step_in_lockstep(&mut v, &mut scalars, 60, |step| {
        (0..n * 4)
            .map(|k| 0.3 * ((step * 3 + k) as f64 * 0.53).sin())
            .collect()
    });
}

#[test]
fn a_fraction_range_of_one_point_is_that_vehicle() {
    let (_, c) = options::resolve(
        "custom",
        &given(&json!({
            "model": "rigid_body", "action_mode": "rotor_speeds", "params": "crazyflie",
            "vehicle_blend": {"toward": {"rotor_layout": "cross"}, "fraction_range": [1.0, 1.0]},
        })),
    )
    .unwrap();
    let mut e = QuadEnv::new(c, Arc::new(NoExperts)).unwrap();
    e.reset(Some(3)).unwrap();
    let p = e.plant().unwrap().0;
    let paper = QuadrotorParams::paper();
    assert!((p.mass_kg - paper.mass_kg).abs() < 1e-12);
    assert!((p.max_thrust_limit_n() - paper.max_thrust_limit_n()).abs() < 1e-9);
    assert!((p.thrust_factor_n_s2 - paper.thrust_factor_n_s2).abs() < 1e-18);
}

#[test]
fn bad_vehicle_blends_are_errors_naming_the_key() {
    let base = json!({"model": "rigid_body", "params": "crazyflie"});
    let cases = [
        (
            json!({"toward": "paper", "fraction_range": [0.6, 0.2]}),
            "vehicle_blend.fraction_range",
        ),
        (
            json!({"toward": "paper", "fraction_range": [0.0, 1.5]}),
            "vehicle_blend.fraction_range",
        ),
        (
            json!({"toward": "paper", "fraction_range": [-0.1, 0.5]}),
            "vehicle_blend.fraction_range",
        ),
        (
            json!({"toward": "paper", "fraction_range": [0.0]}),
            "vehicle_blend.fraction_range",
        ),
        (
            json!({"toward": "nope", "fraction_range": [0.0, 1.0]}),
            "vehicle_blend.toward",
        ),
        (
            json!({"toward": {"mass_kg": -1.0}, "fraction_range": [0.0, 1.0]}),
            "vehicle_blend.toward.mass_kg",
        ),
        (json!({"fraction_range": [0.0, 1.0]}), "vehicle_blend"),
        (json!({"toward": "paper"}), "vehicle_blend"),
        (
            json!({"toward": "paper", "fraction_range": [0.0, 1.0], "extra": 1}),
            "vehicle_blend.extra",
        ),
        (json!("paper"), "vehicle_blend"),
    ];
    for (blend, key) in cases {
        let mut g = given(&base);
        g.insert("vehicle_blend".into(), blend.clone());
        match options::resolve("custom", &g) {
            Err(Error::InvalidOption { key: k, message }) => {
                assert_eq!(k, key, "{blend}: {message}");
            }
            other => panic!("{blend}: expected InvalidOption {key}, got {other:?}"),
        }
    }
    let mut g = given(&base);
    g.insert(
        "vehicle_blend".into(),
        json!({"toward": "paper", "fraction_range": [0.0, 1.0]}),
    );
    match options::resolve("custom", &g) {
        Err(Error::InvalidOption { key, message }) => {
            assert_eq!(key, "vehicle_blend.toward.rotor_layout", "{message}");
            assert!(
                message.contains("only vehicles of one rotor layout blend"),
                "{message}"
            );
        }
        other => panic!("a + vehicle blended with a × one: expected InvalidOption, got {other:?}"),
    }
    let blend = json!({"toward": {"rotor_layout": "cross"}, "fraction_range": [0.0, 1.0]});
    for (extra, key) in [
        (json!({"model": "reduced"}), "vehicle_blend"),
        (json!({"mass_range_kg": [0.1, 0.2]}), "mass_range_kg"),
    ] {
        let mut g = given(&base);
        g.insert("vehicle_blend".into(), blend.clone());
        for (k, v) in given(&extra) {
            g.insert(k, v);
        }
        match options::resolve("custom", &g) {
            Err(Error::InvalidOption { key: k, message }) => {
                assert_eq!(k, key, "{extra}: {message}");
            }
            other => panic!("{extra}: expected InvalidOption {key}, got {other:?}"),
        }
    }
    match options::resolve("custom", &given(&json!({"observe_hover_thrust": true}))) {
        Err(Error::InvalidOption { key, .. }) => assert_eq!(key, "observe_hover_thrust"),
        other => panic!("observe_hover_thrust on the reduced model: {other:?}"),
    }
}
