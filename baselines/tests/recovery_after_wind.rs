//! Recovery after the wind.
//!
//! Scenario B (2 s pulses): once a pulse ends the disturbance is gone, so every expert must bring |e| back below
//! 5 mm within the 10 s window of each pulse.
//!
//! Scenario A (persistent steps): the PID has integral action and must recover below 5 mm. The sliding-mode
//! experts have none, so each step leaves a constant offset that the closed loop predicts: at rest inside the
//! boundary layer (ė = 0, |s| < ζ) the z law is ν = (k/ζ + k_p) e for the PD-SMC family and
//! ν = k e / (λ ζ) for SMC, and it must cancel the disturbance acceleration F_z / m, so
//! e_ss = −(F_z/m) / stiffness. The measured residual after the 2 N z step must match that within 5 %,
//! and the error must have settled (changed by < 0.1 mm over the window's last 2 s).
// Test code: panics are the failure signal; exact float equality is intended (gains are set, not computed).
#![allow(clippy::unwrap_used, clippy::float_cmp)]

mod common;

use quadgym_baselines::controllers::CONTROLLER_NAMES;
use quadgym_baselines::{ControllerConfig, metrics, run::run_episode};
use quadgym_env_core::Scenario;

#[test]
fn every_expert_recovers_after_each_pulse() {
    let scenario = Scenario::paper_b();
    for config in common::all_experts() {
        let m = metrics::compute(&run_episode(&scenario, &config, 0).unwrap());
        assert_eq!(m.disturbances.len(), 3);
        for d in &m.disturbances {
            assert!(
                d.recovery_secs.is_some(),
                "{}: no recovery after t0 = {}: {d:?}",
                config.name(),
                d.start_secs
            );
            assert!(
                d.residual_error_m < 0.005,
                "{}: residual {d:?}",
                config.name()
            );
        }
    }
}

#[test]
fn persistent_steps_leave_the_predicted_offset_or_are_integrated_away() {
    let scenario = Scenario::paper_a();
    let (fz, m) = (2.0, scenario.params.mass_kg);
    for name in CONTROLLER_NAMES {
        let config = ControllerConfig::by_name(name, 0.02).unwrap();
        let trace = run_episode(&scenario, &config, 0).unwrap();
        let metrics = metrics::compute(&trace);
        let z_step = metrics.disturbances[0];
        assert!((z_step.start_secs - 15.0).abs() < 1e-9);
        // e_z just before the x step at 25 s.
        let k = trace.time_secs.iter().position(|&t| t >= 24.9).unwrap();
        let e_z = trace.reference[k].position_in_world_m[2] - trace.state[k].position_in_world_m[2];
        let k0 = trace.time_secs.iter().position(|&t| t >= 22.9).unwrap();
        let e_z0 =
            trace.reference[k0].position_in_world_m[2] - trace.state[k0].position_in_world_m[2];
        assert!(
            (e_z - e_z0).abs() < 1e-4,
            "{name}: not settled ({e_z0} → {e_z})"
        );
        match &config {
            ControllerConfig::Pid(_) => {
                assert!(
                    z_step.recovery_secs.is_some(),
                    "PID must integrate the step away: {z_step:?}"
                );
                assert!(e_z.abs() < 0.005);
            }
            ControllerConfig::Smc(c) => {
                let g = c.gains.z;
                let predicted = -(fz / m) / (g.switching_gain / (g.lambda_secs * g.boundary_layer));
                assert!(
                    (e_z / predicted - 1.0).abs() < 0.05,
                    "SMC: e_z = {e_z}, predicted {predicted}"
                );
            }
            ControllerConfig::APdSmc(c) | ControllerConfig::AfPdSmc(c) => {
                let g = c.gains.z;
                let kp = trace.internals[k].channels[2].kp;
                let predicted = -(fz / m) / (g.switching_gain / g.boundary_layer + kp);
                assert!(
                    (e_z / predicted - 1.0).abs() < 0.05,
                    "{name}: e_z = {e_z}, predicted {predicted}"
                );
            }
        }
    }
}
