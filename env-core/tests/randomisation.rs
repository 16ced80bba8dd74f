//! Actuator and inertia randomisation on the full model: every drawn parameter stays inside its range, the draws
//! repeat per seed and differ between the envs of a batch, batch env i equals the scalar env seeded `seed + i`
//! with every randomisation on, and bad ranges are errors naming the key.
// Test code: panics are the failure signal; exact float equality is the point.
#![allow(clippy::unwrap_used, clippy::float_cmp)]

mod common;

use std::sync::Arc;

use quadgym_env_core::{
    ActionMode, EnvConfig, Error, ModelConfig, NoExperts, QuadEnv, QuadrotorParams, Scenario,
    options,
};

fn config() -> EnvConfig {
    let mut c = EnvConfig::new(Scenario {
        duration_secs: 2.0,
        control_decimation: 10,
        model: ModelConfig::Full {
            motor_time_constant_secs: 0.02,
        },
        ..Scenario::hover()
    });
    c.action_mode = ActionMode::RotorSpeeds;
    c.start_at_reference = true;
    let r = &mut c.randomisation;
    r.mass_range_kg = Some([1.2, 1.8]);
    r.drag_scale_range = Some([0.5, 2.0]);
    r.inertia_scale_range = Some([0.7, 1.3]);
    r.arm_length_scale_range = Some([0.9, 1.1]);
    r.thrust_factor_scale_range = Some([0.85, 1.15]);
    r.torque_factor_scale_range = Some([0.8, 1.2]);
    r.max_rotor_speed_scale_range = Some([0.9, 1.0]);
    r.motor_time_constant_range_secs = Some([0.01, 0.05]);
    c
}

fn within(v: f64, nominal: f64, [lo, hi]: [f64; 2]) -> bool {
    v >= nominal * lo && v <= nominal * hi
}

#[test]
fn every_drawn_parameter_stays_in_its_range_and_repeats_per_seed() {
    let c = config();
    let nominal = QuadrotorParams::default();
    let r = c.randomisation.clone();
    let mut e = QuadEnv::new(c.clone(), Arc::new(NoExperts)).unwrap();
    let mut taus = Vec::new();
    for seed in 0..50 {
        e.reset(Some(seed)).unwrap();
        let (p, tau) = e.plant().unwrap();
        for axis in 0..3 {
            assert!(within(
                p.inertia_kg_m2[axis],
                nominal.inertia_kg_m2[axis],
                r.inertia_scale_range.unwrap()
            ));
        }
        assert!(
            p.inertia_kg_m2[0] / nominal.inertia_kg_m2[0]
                != p.inertia_kg_m2[1] / nominal.inertia_kg_m2[1]
        );
        assert!(within(
            p.arm_length_m,
            nominal.arm_length_m,
            r.arm_length_scale_range.unwrap()
        ));
        assert!(within(
            p.thrust_factor_n_s2,
            nominal.thrust_factor_n_s2,
            r.thrust_factor_scale_range.unwrap()
        ));
        assert!(within(
            p.drag_torque_factor_n_m_s2,
            nominal.drag_torque_factor_n_m_s2,
            r.torque_factor_scale_range.unwrap()
        ));
        assert!(within(
            p.max_rotor_speed_radps,
            nominal.max_rotor_speed_radps,
            r.max_rotor_speed_scale_range.unwrap()
        ));
        assert!((1.2..=1.8).contains(&p.mass_kg));
        let tau = tau.unwrap();
        assert!((0.01..=0.05).contains(&tau));
        taus.push(tau);
        // The same seed draws the same plant.
        let mut again = QuadEnv::new(c.clone(), Arc::new(NoExperts)).unwrap();
        again.reset(Some(seed)).unwrap();
        assert_eq!(again.plant().unwrap(), (p, Some(tau)));
    }
    taus.sort_by(f64::total_cmp);
    taus.dedup();
    assert_eq!(taus.len(), 50, "a new time constant every episode");
}

#[test]
fn the_batch_draws_per_env_and_equals_the_scalar_envs() {
    let c = config();
    let n = 21;
    let (mut v, mut scalars) = common::batch_and_scalars(&c, n, 100);
    let mut thrust_factors = Vec::new();
    for (i, s) in scalars.iter().enumerate() {
        assert_eq!(
            v.plant(i),
            s.plant(),
            "env {i} draws the scalar env's plant"
        );
        thrust_factors.push(s.plant().unwrap().0.thrust_factor_n_s2);
    }
    thrust_factors.sort_by(f64::total_cmp);
    thrust_factors.dedup();
    assert_eq!(thrust_factors.len(), n, "the envs of a batch differ");
    common::step_in_lockstep(&mut v, &mut scalars, 80, |step| {
        (0..n * 4)
            .map(|k| 0.05 * ((3 * k + step) as f64).sin())
            .collect()
    });
}

#[test]
fn bad_ranges_are_errors_naming_the_key() {
    let mut c = config();
    c.randomisation.inertia_scale_range = Some([1.3, 0.7]);
    let e = QuadEnv::new(c, Arc::new(NoExperts)).unwrap_err();
    assert!(
        matches!(&e, Error::InvalidConfig { field, .. } if field == "randomisation.inertia_scale_range"),
        "{e}"
    );
    let mut c = config();
    c.randomisation.motor_time_constant_range_secs = Some([-0.01, 0.02]);
    let e = QuadEnv::new(c, Arc::new(NoExperts)).unwrap_err();
    assert!(
        e.to_string().contains("motor_time_constant_range_secs"),
        "{e}"
    );
    for (given, key) in [
        (
            r#"{"model": "full", "thrust_factor_scale_range": [0.0, 1.0]}"#,
            "thrust_factor_scale_range",
        ),
        (
            r#"{"model": "full", "arm_length_scale_range": [1.0]}"#,
            "arm_length_scale_range",
        ),
        (
            r#"{"inertia_scale_range": [0.8, 1.2]}"#,
            "inertia_scale_range",
        ),
        (
            r#"{"model": "full", "motor_time_constant_range_secs": [0.05, 0.01]}"#,
            "motor_time_constant_range_secs",
        ),
    ] {
        let map = serde_json::from_str(given).unwrap();
        let e = options::resolve("hover", &map).unwrap_err();
        assert!(e.to_string().contains(key), "{given}: {e}");
    }
    let map = serde_json::from_str(r#"{"inertia_scale_range": [0.8, 1.2]}"#).unwrap();
    let e = options::resolve("hover", &map).unwrap_err();
    assert!(e.to_string().contains("reduced model"), "{e}");
}

#[test]
fn the_rigid_body_model_runs_in_the_batch_as_in_the_scalar_env() {
    let mut c = config();
    c.scenario.model = ModelConfig::RigidBody {
        motor_time_constant_secs: 0.02,
    };
    let n = 11;
    let (mut v, mut scalars) = common::batch_and_scalars(&c, n, 7);
    common::step_in_lockstep(&mut v, &mut scalars, 80, |step| {
        (0..n * 4)
            .map(|k| 0.05 * ((5 * k + step) as f64).cos())
            .collect()
    });
    let (_, tau) = scalars[0].plant().unwrap();
    assert!(
        (0.01..=0.05).contains(&tau.unwrap()),
        "the drawn time constant reaches the rigid body"
    );
}
