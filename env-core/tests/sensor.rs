//! The sensor model and the action history: white noise of the stated spread that leaves the plant alone, a
//! per-episode bias that is constant within an episode, a rate-bias random walk whose variance grows linearly in
//! time, batch env i equal to the scalar env seeded `seed + i` with everything on, the hosted expert shown the
//! measured state, the last k actions in the observation, and named errors.
// Test code: panics are the failure signal; exact float equality is the point.
#![allow(
    clippy::unwrap_used,
    clippy::float_cmp,
    clippy::cast_precision_loss,
    clippy::cast_possible_truncation
)]

mod common;

use std::sync::Arc;

use quadgym_env_core::{
    AutoresetMode, BatchConfig, EnvConfig, Error, NoExperts, QuadEnv, Scenario, SensorModel,
    VecQuadEnv, options,
};

fn config(sensor: SensorModel) -> EnvConfig {
    let mut c = EnvConfig::new(Scenario {
        duration_secs: 5.0,
        control_decimation: 10,
        ..Scenario::hover()
    });
    c.start_at_reference = true;
    c.sensor = sensor;
    c
}

fn env(c: EnvConfig) -> QuadEnv {
    QuadEnv::new(c, Arc::new(NoExperts)).unwrap()
}

fn mean_std(v: &[f64]) -> (f64, f64) {
    let n = v.len() as f64;
    let mean = v.iter().sum::<f64>() / n;
    let var = v.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / (n - 1.0);
    (mean, var.sqrt())
}

#[test]
fn white_noise_has_its_spread_and_leaves_the_plant_alone() {
    let sensor = SensorModel {
        position_noise_std_m: 0.01,
        ..SensorModel::default()
    };
    let mut noisy = env(config(sensor));
    let mut clean = env(config(SensorModel::default()));
    noisy.reset(Some(1)).unwrap();
    clean.reset(Some(1)).unwrap();
    let mut diffs = Vec::new();
    for _ in 0..400 {
        let a = [0.01, 0.0, 0.0, 0.0];
        let n = noisy.step(&a).unwrap();
        let c = clean.step(&a).unwrap();
        assert_eq!(
            noisy.state(),
            clean.state(),
            "noise is in the observation only"
        );
        assert_eq!(n.reward, c.reward, "the reward uses the true state");
        // The observation holds reference − position: the noise enters with a minus sign.
        for k in 0..3 {
            diffs.push(f64::from(c.observation[k]) - f64::from(n.observation[k]));
        }
        // Velocity, attitude and rates are clean; the look-ahead points are relative to the measured position.
        assert_eq!(
            &n.observation[3..15],
            &c.observation[3..15],
            "only the position is noisy"
        );
        for k in 0..3 {
            let ahead = f64::from(c.observation[15 + k]) - f64::from(n.observation[15 + k]);
            assert!((ahead - diffs[diffs.len() - 3 + k]).abs() < 1e-6);
        }
    }
    let (mean, std) = mean_std(&diffs);
    // 1,200 samples: the standard error of the mean is 0.29 mm and the std's relative error about 2 %.
    assert!(mean.abs() < 0.0015, "mean {mean}");
    assert!((std / 0.01 - 1.0).abs() < 0.1, "std {std}");
}

#[test]
fn a_bias_is_constant_within_an_episode_and_drawn_per_episode() {
    let sensor = SensorModel {
        position_bias_std_m: 0.05,
        ..SensorModel::default()
    };
    let mut noisy = env(config(sensor));
    let mut clean = env(config(SensorModel::default()));
    let mut biases = Vec::new();
    for seed in 0..300 {
        let first = noisy.reset(Some(seed)).unwrap();
        let truth = clean.reset(Some(seed)).unwrap();
        let bias = f64::from(truth[0]) - f64::from(first[0]);
        for _ in 0..5 {
            let n = noisy.step(&[0.0; 4]).unwrap();
            let c = clean.step(&[0.0; 4]).unwrap();
            let now = f64::from(c.observation[0]) - f64::from(n.observation[0]);
            assert!((now - bias).abs() < 1e-6, "the bias stays: {now} vs {bias}");
        }
        biases.push(bias);
    }
    let (mean, std) = mean_std(&biases);
    assert!(mean.abs() < 0.05 * 4.0 / 300_f64.sqrt(), "mean {mean}");
    assert!((std / 0.05 - 1.0).abs() < 0.2, "std {std}");
}

#[test]
fn the_rate_bias_walk_grows_linearly_in_variance() {
    let sigma = 0.1;
    let sensor = SensorModel {
        rate_bias_walk_radps_per_sqrt_s: sigma,
        ..SensorModel::default()
    };
    let n = 2048;
    let make = |c: &EnvConfig| {
        VecQuadEnv::new(
            c,
            Arc::new(NoExperts),
            n,
            BatchConfig::default(),
            AutoresetMode::NextStep,
        )
        .unwrap()
    };
    let mut noisy = make(&config(sensor));
    let mut clean = make(&config(SensorModel::default()));
    let o = noisy.observation_size();
    noisy.reset(Some(3), None).unwrap();
    clean.reset(Some(3), None).unwrap();
    let actions = vec![0.0; n * 4];
    let mut variance_at = Vec::new();
    for step in 1..=400 {
        let a = noisy.step(&actions).unwrap();
        let b = clean.step(&actions).unwrap();
        if step == 100 || step == 400 {
            // The pitch-rate component of the observation: measured − true = the walked bias.
            let bias: Vec<f64> = (0..n)
                .map(|i| {
                    f64::from(a.observations[i * o + 12]) - f64::from(b.observations[i * o + 12])
                })
                .collect();
            let (_, std) = mean_std(&bias);
            variance_at.push((f64::from(step) * 0.01, std * std));
        }
    }
    // Var b(t) = σ² t. With 2,048 envs the sample variance's relative standard error is √(2/2047) ≈ 3.1 %; a
    // 15 % tolerance is about 4.8 standard errors (a false failure below 1e-5 for a fixed seed's draw).
    for (t, var) in &variance_at {
        let expected = sigma * sigma * t;
        assert!(
            (var / expected - 1.0).abs() < 0.15,
            "t = {t}: {var} vs {expected}"
        );
    }
    let ratio = variance_at[1].1 / variance_at[0].1;
    assert!(
        (ratio / 4.0 - 1.0).abs() < 0.2,
        "linear growth: ratio {ratio}"
    );
}

#[test]
fn the_batch_with_every_option_on_equals_the_scalar_envs() {
    let mut c = config(SensorModel {
        position_noise_std_m: 0.01,
        velocity_noise_std_mps: 0.02,
        attitude_noise_std_rad: 0.003,
        rate_noise_std_radps: 0.01,
        position_bias_std_m: 0.02,
        attitude_bias_std_rad: 0.01,
        rate_bias_std_radps: 0.005,
        rate_bias_walk_radps_per_sqrt_s: 0.01,
    });
    c.task.action_history = 3;
    c.delays.action_steps = quadgym_env_core::DelaySteps::Range([0, 2]);
    c.delays.observation_steps = quadgym_env_core::DelaySteps::Range([0, 2]);
    c.randomisation.mass_range_kg = Some([1.2, 1.8]);
    let n = 19;
    let (mut v, mut scalars) = common::batch_and_scalars(&c, n, 40);
    common::step_in_lockstep(&mut v, &mut scalars, 60, |step| {
        (0..n * 4)
            .map(|k| 0.02 * ((k + step) as f64).sin())
            .collect()
    });
}

#[test]
fn the_observation_holds_the_last_k_actions_newest_first() {
    let mut c = config(SensorModel::default());
    c.task.action_history = 3;
    let mut e = env(c.clone());
    let first = e.reset(Some(0)).unwrap();
    let tail = first.len() - 12;
    assert_eq!(first.len(), c.observation_size());
    assert!(
        first[tail..].iter().all(|&v| v == 0.0),
        "zeros before the first action"
    );
    let actions: Vec<[f64; 4]> = (0..6)
        .map(|s| [0.1 * f64::from(s), 0.0, -0.05, 0.02])
        .collect();
    for (s, a) in actions.iter().enumerate() {
        let obs = e.step(a).unwrap().observation;
        for j in 0..3 {
            let expected = if s >= j { actions[s - j] } else { [0.0; 4] };
            let got: Vec<f64> = obs[tail + 4 * j..tail + 4 * j + 4]
                .iter()
                .map(|&v| f64::from(v))
                .collect();
            let want: Vec<f64> = expected.iter().map(|&v| f64::from(v as f32)).collect();
            assert_eq!(got, want, "step {s}, action {j} back");
        }
    }
}

#[test]
fn bad_sensor_options_are_named_errors() {
    for (given, key) in [
        (
            r#"{"sensor": {"position_noise_std_m": -0.1}}"#,
            "sensor.position_noise_std_m",
        ),
        (
            r#"{"sensor": {"rate_bias_walk_radps_per_sqrt_s": "fast"}}"#,
            "sensor",
        ),
        (r#"{"sensor": {"gyro_noise": 0.1}}"#, "gyro_noise"),
        (r#"{"action_history": 0}"#, "action_history"),
        (r#"{"action_history": 65}"#, "action_history"),
    ] {
        let map = serde_json::from_str(given).unwrap();
        let e = options::resolve("hover", &map).unwrap_err();
        assert!(e.to_string().contains(key), "{given}: {e}");
    }
    let mut c = config(SensorModel {
        attitude_bias_std_rad: f64::NAN,
        ..SensorModel::default()
    });
    c.task.action_history = 1;
    let e = QuadEnv::new(c, Arc::new(NoExperts)).unwrap_err();
    assert!(
        matches!(&e, Error::InvalidConfig { field, .. } if field == "sensor.attitude_bias_std_rad"),
        "{e}"
    );
}
