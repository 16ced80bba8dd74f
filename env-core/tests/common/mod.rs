//! What several env-core test files share.
// Test code: a panic is the failure signal.
#![allow(clippy::expect_used)]

use std::sync::Arc;

use quadgym_env_core::{AutoresetMode, BatchConfig, EnvConfig, NoExperts, QuadEnv, VecQuadEnv};

/// Steps the batch `batch` and the scalar envs `scalars` (one per batch env, already reset) side by side for
/// `steps` control steps with `actions(step)` (`num_envs × 4`), and asserts at every step that batch env i's
/// observation is scalar env i's, bit for bit.
pub fn step_in_lockstep(
    batch: &mut VecQuadEnv,
    scalars: &mut [QuadEnv],
    steps: usize,
    actions: impl Fn(usize) -> Vec<f64>,
) {
    let o = batch.observation_size();
    for step in 0..steps {
        let a = actions(step);
        let out = batch.step(&a).expect("the batch steps");
        for (i, s) in scalars.iter_mut().enumerate() {
            let r = s
                .step(&a[i * 4..(i + 1) * 4])
                .expect("the scalar env steps");
            assert_eq!(
                &out.observations[i * o..(i + 1) * o],
                &r.observation[..],
                "env {i}, step {step}"
            );
        }
    }
}

/// A batch of `n` envs of `config` reset with `seed`, and `n` scalar envs reset with `seed + i`, after checking
/// that every batch env's reset observation is its scalar env's.
pub fn batch_and_scalars(config: &EnvConfig, n: usize, seed: u64) -> (VecQuadEnv, Vec<QuadEnv>) {
    let mut batch = VecQuadEnv::new(
        config,
        Arc::new(NoExperts),
        n,
        BatchConfig::default(),
        AutoresetMode::NextStep,
    )
    .expect("the batch builds");
    let first = batch.reset(Some(seed), None).expect("the batch resets");
    let o = batch.observation_size();
    let mut scalars = Vec::with_capacity(n);
    for i in 0..n {
        let mut s =
            QuadEnv::new(config.clone(), Arc::new(NoExperts)).expect("the scalar env builds");
        let obs = s
            .reset(Some(seed + i as u64))
            .expect("the scalar env resets");
        assert_eq!(
            &first.observations[i * o..(i + 1) * o],
            &obs[..],
            "env {i} at reset"
        );
        scalars.push(s);
    }
    (batch, scalars)
}
