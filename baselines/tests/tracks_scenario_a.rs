//! Tracking the paper's scenario A (arc reference, persistent wind steps of 2 N, 1.5 N and 2 N): after the
//! 5 s take-off every expert must keep the position error below 0.2 m, and ψ must settle at π/3 (2 % band)
//! within 3 s and stay there.
// Test code: panics are the failure signal; exact float equality is intended (gains are set, not computed).
#![allow(clippy::unwrap_used, clippy::float_cmp)]

mod common;

use std::f64::consts::FRAC_PI_3;

use quadgym_baselines::{metrics, run::run_episode};
use quadgym_env_core::Scenario;

#[test]
fn every_expert_tracks_scenario_a() {
    let scenario = Scenario::paper_a();
    for config in common::all_experts() {
        let trace = run_episode(&scenario, &config, 0).unwrap();
        let m = metrics::compute(&trace);
        assert!(
            m.max_error_m < 0.2,
            "{}: max |e| after take-off {}",
            config.name(),
            m.max_error_m
        );
        let settle = m.yaw_settling_secs.unwrap();
        assert!(settle < 3.0, "{}: yaw settles at {settle} s", config.name());
        let final_yaw = trace.state.last().unwrap().attitude_rad[2];
        assert!(
            (final_yaw - FRAC_PI_3).abs() < 0.02 * FRAC_PI_3,
            "{}: ψ = {final_yaw}",
            config.name()
        );
    }
}
