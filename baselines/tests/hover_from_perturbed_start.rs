//! Hover regulation: starting 0.3 m off in x, −0.2 m in y, 0.2 m low, tilted and yawed, every expert must bring
//! the vehicle back to (0, 0, 2) level within 10 s (position within 1 cm, angles within 0.01 rad).
// Test code: panics are the failure signal; exact float equality is intended (gains are set, not computed).
#![allow(clippy::unwrap_used, clippy::float_cmp)]

mod common;

use quadgym_baselines::run::run_episode;
use quadgym_env_core::{Scenario, State};

#[test]
fn every_expert_recovers_hover() {
    let scenario = Scenario {
        initial_state: State {
            position_in_world_m: [0.3, -0.2, 1.8],
            attitude_rad: [0.1, -0.08, 0.2],
            velocity_in_world_mps: [0.2, 0.1, -0.1],
            attitude_rate_radps: [0.3, -0.2, 0.1],
            rotor_speeds_radps: [0.0; 4],
        },
        ..Scenario::hover()
    };
    for config in common::all_experts() {
        let trace = run_episode(&scenario, &config, 0).unwrap();
        let last = trace.state.last().unwrap();
        let e = trace.position_error_norm_m().last().copied().unwrap();
        assert!(e < 0.01, "{}: |e| = {e}", config.name());
        for (a, v) in last.attitude_rad.iter().enumerate() {
            assert!(v.abs() < 0.01, "{}: angle {a} = {v}", config.name());
        }
    }
}
