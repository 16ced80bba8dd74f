//! The experts on the Crazyflie 2.0 preset (27 g, `QuadrotorParams::crazyflie`, Förster 2015) through the
//! rigid-body model and the rotor mixer, with the paper's gains and the controllers told the Crazyflie's
//! mass, drag and thrust limit.
//!
//! The paper's gains are accelerations per metre and per radian (the cascade divides by nothing but the mass,
//! and the mixer turns the angular accelerations into torques through the vehicle's own inertia), so they do
//! not depend on the vehicle's size. What a 27 g vehicle changes is its thrust reserve (thrust-to-weight 2.24
//! against the paper vehicle's 6.1) and its rotor speeds; these tests show that the gains still hold it.
// Test code: panics are the failure signal.
#![allow(clippy::unwrap_used)]

use quadgym_baselines::controllers::NominalModel;
use quadgym_baselines::{ControllerConfig, metrics, run::run_episode};
use quadgym_env_core::{
    ModelConfig, QuadrotorParams, ReferenceConfig, Scenario, State, WindConfig,
};

const RIGID: ModelConfig = ModelConfig::RigidBody {
    motor_time_constant_secs: 0.0,
};

/// The paper's scenario A wind (steps at 15, 25, 40 s) scaled to the Crazyflie's mass: the same accelerations
/// (1.33, 1.0, 1.33 m/s²), 36 mN, 27 mN and 36 mN.
fn scaled_paper_wind() -> WindConfig {
    let scale = QuadrotorParams::crazyflie().mass_kg / QuadrotorParams::paper().mass_kg;
    let mut steps = WindConfig::paper_forces();
    for s in &mut steps {
        s.force_in_world_n = s.force_in_world_n.map(|f| f * scale);
    }
    WindConfig::Steps { steps }
}

fn crazyflie(reference: ReferenceConfig) -> Scenario {
    Scenario {
        name: "crazyflie".into(),
        duration_secs: 60.0,
        params: QuadrotorParams::crazyflie(),
        model: RIGID,
        reference,
        wind: vec![scaled_paper_wind()],
        initial_state: State {
            position_in_world_m: [0.0, 0.0, 1.0],
            ..State::default()
        },
        ..Scenario::paper_a()
    }
}

fn expert(name: &str, yaw_aware_tilt: bool) -> ControllerConfig {
    let mut config = ControllerConfig::by_name(name, 0.02).unwrap();
    config.set_nominal(NominalModel {
        yaw_aware_tilt,
        ..NominalModel::from_params(&QuadrotorParams::crazyflie())
    });
    config
}

/// RMSE per axis and the largest error over [5, 60] s.
fn fly(scenario: &Scenario, config: &ControllerConfig) -> ([f64; 3], f64) {
    let m = metrics::compute(&run_episode(scenario, config, 0).unwrap());
    (m.rmse_m, m.max_error_m)
}

#[test]
fn af_pd_smc_and_pid_hover_the_crazyflie() {
    let hover = crazyflie(ReferenceConfig::Hover {
        position_in_world_m: [0.0, 0.0, 1.0],
        yaw_rad: 0.0,
    });
    for name in ["af-pd-smc", "pid"] {
        let (rmse, max) = fly(&hover, &expert(name, false));
        // Stated bound: 10 cm at worst and 5 cm RMSE per axis under the wind steps (AF-PD-SMC has no integral
        // action, so a persistent force leaves an offset; the PID's integrators remove it).
        assert!(
            max < 0.1,
            "{name}: max |e| {max} m while hovering (RMSE {rmse:?})"
        );
        assert!(rmse.iter().all(|e| *e < 0.05), "{name}: RMSE {rmse:?}");
    }
}

#[test]
fn af_pd_smc_and_pid_track_a_circle_with_the_crazyflie() {
    // The `circle` reference of the envs: R = 1 m at 0.5 rad/s (0.5 m/s, 0.25 m/s² centripetal).
    let circle = crazyflie(ReferenceConfig::Circle {
        start_in_world_m: [0.0, 0.0, 1.0],
        radius_m: 1.0,
        angular_rate_radps: 0.5,
        yaw_rad: 0.0,
    });
    for name in ["af-pd-smc", "pid"] {
        let (rmse, max) = fly(&circle, &expert(name, false));
        // The same stated bound as hovering: 10 cm at worst, 5 cm RMSE per axis.
        assert!(
            max < 0.1,
            "{name}: max |e| {max} m on the circle (RMSE {rmse:?})"
        );
        assert!(rmse.iter().all(|e| *e < 0.05), "{name}: RMSE {rmse:?}");
    }
}

#[test]
fn with_yaw_aware_tilt_the_crazyflie_tracks_the_circle_at_the_papers_yaw() {
    let circle = crazyflie(ReferenceConfig::Circle {
        start_in_world_m: [0.0, 0.0, 1.0],
        radius_m: 1.0,
        angular_rate_radps: 0.5,
        yaw_rad: std::f64::consts::FRAC_PI_3,
    });
    for name in ["af-pd-smc", "pid"] {
        let (rmse, max) = fly(&circle, &expert(name, true));
        assert!(max < 0.1, "{name}: max |e| {max} m (RMSE {rmse:?})");
        let (rmse_without, _) = fly(&circle, &expert(name, false));
        let sum = |r: [f64; 3]| r.iter().sum::<f64>();
        assert!(
            sum(rmse) < sum(rmse_without),
            "{name}: yaw-aware RMSE {rmse:?} is not below the yaw-free law's {rmse_without:?}"
        );
    }
}
