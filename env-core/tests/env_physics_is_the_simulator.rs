//! The env's engine steps the very physics of [`Simulator`]: in the `thrust-accel` mode, with Dryden wind and
//! the paper's wind steps, a `QuadEnv` and a `Simulator` seeded alike and driven by the same virtual inputs
//! reach the same states bit for bit, for the reduced model and the full model with motor lag. So the SIMD
//! lanes of the env and the scalar simulator that the benchmark runs cannot drift apart.
// Test code: panics are the failure signal; exact float equality is the point.
#![allow(clippy::unwrap_used, clippy::float_cmp)]

use std::sync::Arc;

use quadgym_env_core::{
    Command, DrydenConfig, EnvConfig, ModelConfig, NoExperts, PlantInput, QuadEnv, Scenario,
    Simulator, WindConfig,
};

fn action(k: usize) -> [f64; 4] {
    let t = k as f64;
    [
        0.1 * (0.3 * t).sin(),
        0.2 * (0.5 * t).cos(),
        -0.1 * (0.7 * t).sin(),
        0.05,
    ]
}

#[test]
fn thrust_accel_steps_equal_the_simulator() {
    for model in [
        ModelConfig::Reduced,
        ModelConfig::Full {
            motor_time_constant_secs: 0.02,
        },
    ] {
        let mut scenario = Scenario::paper_a();
        scenario.model = model;
        scenario.duration_secs = 2.0;
        scenario
            .wind
            .push(WindConfig::Dryden(DrydenConfig::default()));
        let config = EnvConfig::new(scenario.clone());
        let mut env = QuadEnv::new(config.clone(), Arc::new(NoExperts)).unwrap();
        env.reset(Some(3)).unwrap();
        let mut sim = Simulator::with_seed(&scenario, scenario.seed).unwrap();
        let mut start = *sim.state();
        start.rotor_speeds_radps = env.state().unwrap().rotor_speeds_radps;
        sim.set_state(start).unwrap();
        assert_eq!(env.state().unwrap(), *sim.state());
        let p = &scenario.params;
        let mg = p.mass_kg * p.gravity_mps2;
        for k in 0..150 {
            let a = action(k);
            env.step(&a).unwrap();
            let u = PlantInput {
                thrust_n: (mg * (1.0 + a[0])).clamp(p.min_thrust_n, p.max_thrust_limit_n()),
                angular_accel_radps2: [a[1] * 20.0, a[2] * 20.0, a[3] * 20.0],
            };
            sim.step_control(&Command::Virtual(u)).unwrap();
            assert_eq!(env.state().unwrap(), *sim.state(), "{model:?}, step {k}");
            assert_eq!(
                env.wind_force_in_world_n(),
                sim.last_wind_force_in_world_n()
            );
            assert_eq!(env.time_secs(), sim.time_secs());
        }
    }
}
