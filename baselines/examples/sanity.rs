//! Prints the headline metrics of every expert on the paper scenarios (a quick look; the benchmark command is
//! `quadgym-bench`).
// Test code: panics are the failure signal; exact float equality is intended (gains are set, not computed).
#![allow(clippy::unwrap_used, clippy::float_cmp)]
use quadgym_baselines::{ControllerConfig, metrics, run::run_episode};
use quadgym_env_core::Scenario;

fn main() {
    for scenario in [Scenario::paper_a(), Scenario::paper_b()] {
        for name in ["smc", "a-pd-smc", "af-pd-smc", "pid"] {
            let c = ControllerConfig::by_name(name, 0.02).unwrap();
            let t = run_episode(&scenario, &c, 0).unwrap();
            let m = metrics::compute(&t);
            println!(
                "{} {name:10} rmse {:?} max {:.4} yaw {:?} dist {:?} tvu3 {:.1} tvkp {:.1} tilt {:.3}",
                scenario.name,
                m.rmse_m.map(|v| (v * 1e4).round() / 10.0),
                m.max_error_m,
                m.yaw_settling_secs,
                m.disturbances
                    .iter()
                    .map(|d| (
                        (d.peak_error_m * 1e4).round() / 10.0,
                        d.recovery_secs.map(|r| (r * 100.0).round() / 100.0),
                        (d.residual_error_m * 1e4).round() / 10.0
                    ))
                    .collect::<Vec<_>>(),
                m.tv_inputs[0],
                m.tv_kp,
                m.max_tilt_command_rad
            );
        }
    }
}
