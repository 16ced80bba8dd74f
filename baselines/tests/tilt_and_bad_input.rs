//! Safety of the command path. A set-point 140 m away and a 10 m circle at 3 rad/s (90 m/s² of feed-forward)
//! ask for far more than the vehicle can do; the arcsin arguments are clamped so that |θ_d|, |φ_d| never exceed
//! the 0.5 rad limit, and the limit is actually reached by every expert on at least one of them. A non-finite state or reference
//! returns a typed error, never a NaN command, and leaves the controller as it was.
// Test code: panics are the failure signal; exact float equality is intended (gains are set, not computed).
#![allow(clippy::unwrap_used, clippy::float_cmp)]

mod common;

use quadgym_baselines::{Controller, Error, metrics, run::run_episode};
use quadgym_env_core::{RefSample, ReferenceConfig, Scenario, State};

#[test]
fn extreme_references_keep_the_tilt_command_within_the_limit() {
    let references = [
        ReferenceConfig::Hover {
            position_in_world_m: [100.0, -100.0, 50.0],
            yaw_rad: 3.0,
        },
        ReferenceConfig::Circle {
            start_in_world_m: [0.0, 0.0, 2.0],
            radius_m: 10.0,
            angular_rate_radps: 3.0,
            yaw_rad: 0.0,
        },
    ];
    for config in common::all_experts() {
        let mut reached: f64 = 0.0;
        for reference in &references {
            let scenario = Scenario {
                duration_secs: 5.0,
                reference: reference.clone(),
                ..Scenario::hover()
            };
            let trace = run_episode(&scenario, &config, 0).unwrap();
            let m = metrics::compute(&trace);
            assert!(
                m.max_tilt_command_rad <= 0.5 + 1e-12,
                "{}: {}",
                config.name(),
                m.max_tilt_command_rad
            );
            let limit = scenario.params.max_thrust_limit_n();
            assert!(
                trace
                    .input
                    .iter()
                    .all(|u| u[0] >= 0.0 && u[0] <= limit + 1e-9),
                "{}",
                config.name()
            );
            reached = reached.max(m.max_tilt_command_rad);
        }
        assert!(
            reached > 0.499,
            "{}: the limit should be reached ({reached})",
            config.name()
        );
    }
}

#[test]
fn non_finite_inputs_give_typed_errors() {
    for config in common::all_experts() {
        let mut c = config.build().unwrap();
        let good_state = State::at_rest([0.0, 0.0, 1.0]);
        let good_ref = RefSample {
            position_in_world_m: [0.0, 0.0, 1.0],
            ..RefSample::default()
        };
        let first = c.control(0.0, &good_state, &good_ref).unwrap();
        let before = *c.internals();

        let mut bad_state = good_state;
        bad_state.attitude_rate_radps[1] = f64::NAN;
        match c.control(0.001, &bad_state, &good_ref) {
            Err(Error::NonFiniteInput {
                what: "state",
                component: 10,
                ..
            }) => {}
            other => panic!("{}: {other:?}", config.name()),
        }
        let mut bad_ref = good_ref;
        bad_ref.velocity_in_world_mps[0] = f64::INFINITY;
        match c.control(0.001, &good_state, &bad_ref) {
            Err(Error::NonFiniteInput {
                what: "reference",
                component: 3,
                ..
            }) => {}
            other => panic!("{}: {other:?}", config.name()),
        }
        assert_eq!(
            *c.internals(),
            before,
            "{}: a failed call changed the internals",
            config.name()
        );
        // The next good call continues as if the bad ones never happened.
        let again = c.control(0.001, &good_state, &good_ref).unwrap();
        assert!(again.to_array().iter().all(|v| v.is_finite()));
        assert!(first.to_array().iter().all(|v| v.is_finite()));
    }
}
