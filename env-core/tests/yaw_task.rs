//! The yaw task (`observe_yaw_error`, `reward_weights.yaw`): the observed yaw error is the reference's yaw
//! minus the state's, wrapped; the reward's tracking term is the position task's minus the weighted yaw error;
//! the lanes of a batch equal the scalar envs seeded `seed + i`, bit for bit; and without either option the
//! task keeps the position task's bits.
// Test code: panics are the failure signal; exact float equality is the point.
#![allow(clippy::unwrap_used, clippy::float_cmp)]

use std::sync::Arc;

use quadgym_env_core::task::wrap_angle_rad;
use quadgym_env_core::{AutoresetMode, BatchConfig, NoExperts, QuadEnv, VecQuadEnv, options};
use serde_json::{Value, json};

fn track(extra: &Value) -> quadgym_env_core::EnvConfig {
    options::resolve("track", extra.as_object().unwrap())
        .unwrap()
        .1
}

fn yaw_task() -> quadgym_env_core::EnvConfig {
    track(&json!({"observe_yaw_error": true, "reward_weights": {"yaw": 0.3}}))
}

#[test]
fn the_observed_yaw_error_is_the_wrapped_difference_and_is_weighed() {
    let mut e = QuadEnv::new(yaw_task(), Arc::new(NoExperts)).unwrap();
    let mut plain = QuadEnv::new(track(&json!({})), Arc::new(NoExperts)).unwrap();
    let n = e.observation_size();
    assert_eq!(n, plain.observation_size() + 1);
    let mut largest = 0.0_f64;
    for seed in 0..4 {
        let mut obs = e.reset(Some(seed)).unwrap();
        plain.reset(Some(seed)).unwrap();
        for k in 0..300 {
            let state = e.state().unwrap();
            let r = e.reference_now().unwrap();
            let expected = wrap_angle_rad(r.yaw_rad - state.attitude_rad[2]);
            #[allow(clippy::cast_possible_truncation)]
            let want = expected as f32;
            assert_eq!(obs[n - 1], want, "seed {seed} step {k}");
            largest = largest.max(expected.abs());
            // A turning action, so that the yaw leaves the reference's.
            let action = [0.0, 0.0, 0.0, 0.4];
            let s = e.step(&action).unwrap();
            let p = plain.step(&action).unwrap();
            // The same flight (the observation does not change the plant): the yaw term is the difference.
            let after = e.state().unwrap();
            let r = e.reference_now().unwrap();
            let yaw_error = wrap_angle_rad(r.yaw_rad - after.attitude_rad[2]).abs();
            assert!(
                (s.terms.tracking - (p.terms.tracking - 0.3 * yaw_error)).abs() < 1e-12,
                "seed {seed} step {k}: {} against {}",
                s.terms.tracking,
                p.terms.tracking
            );
            assert_eq!(s.terms.effort, p.terms.effort);
            obs = s.observation;
            if s.terminated || s.truncated {
                break;
            }
        }
    }
    assert!(largest > 0.2, "the yaw error was exercised: {largest}");
}

#[test]
fn the_lanes_equal_the_scalar_env_bit_for_bit() {
    let config = yaw_task();
    for threads in [1, 2] {
        let batch = BatchConfig {
            threads: Some(threads),
            max_simd: None,
        };
        let mut v = VecQuadEnv::new(
            &config,
            Arc::new(NoExperts),
            19,
            batch,
            AutoresetMode::SameStep,
        )
        .unwrap();
        let first = v.reset(Some(40), None).unwrap();
        let o = first.observations.len() / 19;
        for i in [0, 7, 18] {
            let mut scalar = QuadEnv::new(config.clone(), Arc::new(NoExperts)).unwrap();
            let obs = scalar.reset(Some(40 + i as u64)).unwrap();
            assert_eq!(&first.observations[i * o..(i + 1) * o], &obs[..]);
        }
        let mut scalars: Vec<QuadEnv> = (0..19)
            .map(|i| {
                let mut s = QuadEnv::new(config.clone(), Arc::new(NoExperts)).unwrap();
                s.reset(Some(40 + i)).unwrap();
                s
            })
            .collect();
        for k in 0..150_u32 {
            let actions: Vec<f64> = (0..19 * 4_u32)
                .map(|j| 0.3 * (f64::from((j * 7 + k * 3) % 11) / 5.0 - 1.0))
                .collect();
            let out = v.step(&actions).unwrap();
            for (i, s) in scalars.iter_mut().enumerate() {
                let r = s.step(&actions[i * 4..(i + 1) * 4]).unwrap();
                assert_eq!(out.rewards[i], r.reward, "env {i} step {k}");
                if r.terminated || r.truncated {
                    s.reset(None).unwrap();
                } else {
                    assert_eq!(
                        &out.observations[i * o..(i + 1) * o],
                        &r.observation[..],
                        "env {i} step {k}"
                    );
                }
            }
        }
    }
}

#[test]
fn without_the_options_the_position_task_is_unchanged() {
    let mut a = QuadEnv::new(track(&json!({})), Arc::new(NoExperts)).unwrap();
    let mut b = QuadEnv::new(
        track(&json!({"reward_weights": {"yaw": 0.0}})),
        Arc::new(NoExperts),
    )
    .unwrap();
    assert_eq!(a.reset(Some(3)).unwrap(), b.reset(Some(3)).unwrap());
    for _ in 0..100 {
        let (x, y) = (
            a.step(&[0.1, 0.0, 0.0, 0.2]).unwrap(),
            b.step(&[0.1, 0.0, 0.0, 0.2]).unwrap(),
        );
        assert_eq!(x.reward.to_bits(), y.reward.to_bits());
        assert_eq!(x.observation, y.observation);
    }
}
