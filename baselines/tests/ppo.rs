//! The native PPO learner on the env: the same seed gives the same bits, and the policy `on_update` gives
//! after `k` updates is the policy of a `k`-update training (what the time-to-fly bench relies on).
// Test code: panics are the failure signal; exact float equality is the determinism check.
#![allow(clippy::unwrap_used, clippy::float_cmp, clippy::cast_precision_loss)]

use std::sync::Arc;

use quadgym_baselines::PaperExperts;
use quadgym_baselines::ppo::{PpoPolicy, PpoSettings, Trained, train};
use quadgym_env_core::options::EnvOptions;

const ENVS: usize = 16;

fn settings() -> PpoSettings {
    PpoSettings {
        rollout_steps: 8,
        hidden: vec![16, 16],
        ..PpoSettings::default()
    }
}

fn run(updates: u64, seed: u64, seen: &mut Vec<(u64, PpoPolicy)>) -> Trained {
    let config = EnvOptions::preset("hover")
        .unwrap()
        .to_valid_config("hover")
        .unwrap();
    let steps = updates * (ENVS * 8) as u64;
    let mut on_update = |done: u64, secs: f64, policy: PpoPolicy| {
        assert!(secs > 0.0);
        seen.push((done, policy));
        Ok(())
    };
    train(
        config,
        Arc::new(PaperExperts),
        steps,
        ENVS,
        seed,
        &settings(),
        1,
        &mut on_update,
    )
    .unwrap()
}

fn probe(policy: &PpoPolicy) -> Vec<f32> {
    let o = policy.observation_size();
    let obs: Vec<f32> = (0..4 * o)
        .map(|k| ((k * 37 % 11) as f32 - 5.0) * 0.1)
        .collect();
    policy.act(&obs).unwrap()
}

#[test]
fn same_seed_same_bits_and_a_prefix_is_a_shorter_run() {
    let (mut seen_long, mut seen_short) = (Vec::new(), Vec::new());
    let long = run(3, 5, &mut seen_long);
    let short = run(2, 5, &mut seen_short);
    assert_eq!(long.steps_done, 3 * 128);
    assert_eq!(
        seen_long.iter().map(|(d, _)| *d).collect::<Vec<_>>(),
        [128, 256]
    );
    // The policy after two of three updates is the two-update run's.
    assert_eq!(probe(&seen_long[1].1), probe(&short.policy));
    let prefix: Vec<_> = long
        .curve
        .iter()
        .filter(|c| c.timesteps <= 256)
        .map(|c| (c.timesteps, c.episode_return))
        .collect();
    let shorter: Vec<_> = short
        .curve
        .iter()
        .map(|c| (c.timesteps, c.episode_return))
        .collect();
    assert_eq!(prefix, shorter);
    // And the same run again gives the same bits.
    let again = run(3, 5, &mut Vec::new());
    assert_eq!(probe(&again.policy), probe(&long.policy));
    // Another seed another policy.
    let other = run(3, 6, &mut Vec::new());
    assert_ne!(probe(&other.policy), probe(&long.policy));
}

#[test]
fn on_update_errors_stop_the_training() {
    let config = EnvOptions::preset("hover")
        .unwrap()
        .to_valid_config("hover")
        .unwrap();
    let mut calls = 0;
    let mut on_update = |_: u64, _: f64, _: PpoPolicy| {
        calls += 1;
        Err(quadgym_baselines::Error::InvalidArgument {
            flag: "stop",
            message: "here".into(),
        })
    };
    let err = train(
        config,
        Arc::new(PaperExperts),
        10_000,
        ENVS,
        0,
        &settings(),
        1,
        &mut on_update,
    )
    .unwrap_err();
    assert!(err.to_string().contains("stop"), "{err}");
    assert_eq!(calls, 1);
}

#[test]
fn act_refuses_partial_rows() {
    let trained = run(1, 0, &mut Vec::new());
    let o = trained.policy.observation_size();
    let err = trained.policy.act(&vec![0.0; o + 1]).unwrap_err();
    assert!(
        err.to_string().contains(&format!("not rows of {o}")),
        "{err}"
    );
    let actions = trained.policy.act(&vec![0.0; 2 * o]).unwrap();
    assert_eq!(actions.len(), 2 * trained.policy.action_size());
    assert!(actions.iter().all(|a| (-1.0..=1.0).contains(a)));
}
