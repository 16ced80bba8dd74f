//! Determinism of the env batch: env i of a `VecQuadEnv` seeded `seed` is the scalar `QuadEnv` seeded `seed + i`,
//! bit for bit, whatever the batch size or the thread count, in every action mode, with domain randomisation,
//! random references and Dryden wind on (the `track` preset), through a whole episode and its NEXT_STEP
//! autoreset. Each env owns its generator and the batch only partitions envs over threads, so nothing a thread
//! does can reach another env's numbers.
// Test code: panics are the failure signal; exact float equality is the determinism check.
#![allow(clippy::unwrap_used, clippy::float_cmp, clippy::cast_precision_loss)]

use std::sync::Arc;

use quadgym_baselines::PaperExperts;
use quadgym_env_core::options;
use quadgym_env_core::{AutoresetMode, BatchConfig, EnvConfig, QuadEnv, SimdLevel, VecQuadEnv};
use serde_json::{Map, Value, json};

/// A deterministic, env- and step-dependent action in [−0.4, 0.4].
fn action(env: usize, step: usize, k: usize) -> f64 {
    0.4 * ((env as f64) * 0.37 + (step as f64) * 0.11 + (k as f64) * 1.3).sin()
}

fn config(mode: &str) -> EnvConfig {
    let mut given: Map<String, Value> = Map::new();
    given.insert("action_mode".into(), json!(mode));
    given.insert("episode_secs".into(), json!(0.3));
    if mode == "rotor_speeds" {
        given.insert("model".into(), json!("full"));
        given.insert("motor_time_constant_secs".into(), json!(0.02));
    }
    options::resolve("track", &given).unwrap().1
}

#[test]
fn env_i_of_any_batch_is_the_scalar_env_seeded_seed_plus_i() {
    let seed = 40;
    let steps = 45; // a 30-step episode, its autoreset, and part of the next episode
    for mode in ["thrust_accel", "rotor_speeds", "residual", "gains"] {
        let config = config(mode);
        let a = config.action_mode.size();
        for n in [1, 7, 8, 9, 1024] {
            // The scalar twins, stepped once and compared with every batch of this size.
            let mut twins: Vec<QuadEnv> = (0..n)
                .map(|_| {
                    let mut e = QuadEnv::new(config.clone(), Arc::new(PaperExperts)).unwrap();
                    e.set_record_actions(false);
                    e
                })
                .collect();
            let mut expected: Vec<Vec<(Vec<f32>, f64)>> = Vec::with_capacity(steps + 1);
            expected.push(
                twins
                    .iter_mut()
                    .enumerate()
                    .map(|(i, e)| (e.reset(Some(seed + i as u64)).unwrap(), 0.0))
                    .collect(),
            );
            let mut done = vec![false; n];
            for k in 0..steps {
                let mut row = Vec::with_capacity(n);
                for (i, e) in twins.iter_mut().enumerate() {
                    if done[i] {
                        // NEXT_STEP: the step after an episode's end resets (reward 0) and ignores the action.
                        row.push((e.reset(None).unwrap(), 0.0));
                        done[i] = false;
                    } else {
                        let act: Vec<f64> = (0..a).map(|c| action(i, k, c)).collect();
                        let r = e.step(&act).unwrap();
                        done[i] = r.terminated || r.truncated;
                        row.push((r.observation, r.reward));
                    }
                }
                expected.push(row);
            }
            // Every thread count, and on one thread every SIMD level of this CPU (the scalar env runs the
            // baseline level).
            let runs = [(1, None), (2, None)]
                .into_iter()
                .chain(SimdLevel::available().into_iter().map(|l| (1, Some(l))));
            for (threads, max_simd) in runs {
                let batch = BatchConfig {
                    threads: Some(threads),
                    max_simd,
                };
                let mut v = VecQuadEnv::new(
                    &config,
                    Arc::new(PaperExperts),
                    n,
                    batch,
                    AutoresetMode::NextStep,
                )
                .unwrap();
                let out = v.reset(Some(seed), None).unwrap();
                let o = out.observations.len() / n;
                for i in 0..n {
                    assert_eq!(out.observations[i * o..(i + 1) * o], expected[0][i].0[..]);
                }
                for k in 0..steps {
                    let actions: Vec<f64> = (0..n)
                        .flat_map(|i| (0..a).map(move |c| action(i, k, c)))
                        .collect();
                    let out = v.step(&actions).unwrap();
                    for i in 0..n {
                        let (obs, reward) = &expected[k + 1][i];
                        let what = format!(
                            "{mode}, {n} envs, {threads} threads, {max_simd:?}, env {i}, step {k}"
                        );
                        assert_eq!(out.observations[i * o..(i + 1) * o], obs[..], "{what}");
                        assert_eq!(out.rewards[i], *reward, "{what}");
                    }
                }
            }
        }
    }
}
