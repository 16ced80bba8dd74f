//! The batch output names the envs that a step call reset by autoreset: with `NextStep`, exactly those whose
//! episode ended on the previous step; with `SameStep`, those whose episode ended in the call; none after a
//! `reset`. The bindings hand this mask on instead of deriving it.
// Test code: panics are the failure signal.
#![allow(clippy::unwrap_used)]

use std::sync::Arc;

use quadgym_env_core::options;
use quadgym_env_core::{AutoresetMode, BatchConfig, NoExperts, VecQuadEnv};
use serde_json::json;

fn batch(mode: AutoresetMode) -> VecQuadEnv {
    let given = json!({"max_episode_steps": 3, "action_mode": "thrust_accel"});
    let (_, config) = options::resolve("hover", given.as_object().unwrap()).unwrap();
    let batch = BatchConfig {
        threads: Some(1),
        max_simd: None,
    };
    VecQuadEnv::new(&config, Arc::new(NoExperts), 11, batch, mode).unwrap()
}

#[test]
fn next_step_autoreset_marks_the_envs_that_ended_on_the_previous_step() {
    let mut env = batch(AutoresetMode::NextStep);
    let out = env.reset(Some(0), None).unwrap();
    assert!(out.autoreset.iter().all(|r| !r));
    let actions = vec![0.0; 11 * 4];
    let mut ended = vec![false; 11];
    let mut resets = 0;
    for _ in 0..10 {
        let out = env.step(&actions).unwrap();
        assert_eq!(out.autoreset, ended);
        resets += out.autoreset.iter().filter(|r| **r).count();
        ended = out
            .terminated
            .iter()
            .zip(&out.truncated)
            .map(|(t, u)| *t || *u)
            .collect();
    }
    assert_eq!(
        resets,
        2 * 11,
        "every env ends every 3 steps and resets on the 4th"
    );
    let out = env.reset(Some(0), None).unwrap();
    assert!(out.autoreset.iter().all(|r| !r));
}

#[test]
fn same_step_autoreset_marks_the_envs_that_ended_in_the_call() {
    let mut env = batch(AutoresetMode::SameStep);
    env.reset(Some(0), None).unwrap();
    let actions = vec![0.0; 11 * 4];
    for _ in 0..7 {
        let out = env.step(&actions).unwrap();
        let ended: Vec<bool> = out
            .terminated
            .iter()
            .zip(&out.truncated)
            .map(|(t, u)| *t || *u)
            .collect();
        assert_eq!(out.autoreset, ended);
        let finals: Vec<usize> = out.final_observations.iter().map(|(i, _)| *i).collect();
        let marked: Vec<usize> = (0..11).filter(|i| out.autoreset[*i]).collect();
        assert_eq!(finals, marked);
    }
}
