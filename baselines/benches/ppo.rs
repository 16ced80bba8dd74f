//! The native PPO learner's costs: a bare `sgemm` of its largest minibatch shape (2,048 × 64 by 64 × 64, through
//! the crate its products go through) and one whole PPO iteration on `Hover-v0` with the fast backend's defaults
//! (a rollout of 32 steps of 256 envs, then 4 epochs × 4 minibatches of 2,048), and of the 64 envs the time-to-fly
//! bench uses (minibatches of 512). An iteration here includes building the env and the learner's two-thread pool.
//! Run with `cargo bench -p quadgym-baselines --bench ppo`.

// Bench code: a failed setup should abort the run loudly.
#![allow(clippy::unwrap_used, clippy::cast_possible_wrap)]

use std::hint::black_box;
use std::sync::Arc;

use criterion::{Criterion, criterion_group, criterion_main};
use quadgym_baselines::PaperExperts;
use quadgym_baselines::ppo::{PpoSettings, train};
use quadgym_env_core::options::EnvOptions;

fn sgemm(c: &mut Criterion) {
    let (m, k, n) = (2048, 64, 64);
    let a: Vec<f32> = (0..m * k).map(|i| (i % 7) as f32 * 0.1).collect();
    let b: Vec<f32> = (0..k * n).map(|i| (i % 5) as f32 * 0.1).collect();
    let mut out = vec![0.0_f32; m * n];
    c.bench_function("sgemm_2048x64_by_64x64", |bench| {
        bench.iter(|| {
            // SAFETY: the three buffers hold m·k, k·n and m·n values, row-major with these strides.
            #[allow(unsafe_code)]
            unsafe {
                matrixmultiply::sgemm(
                    m,
                    k,
                    n,
                    1.0,
                    a.as_ptr(),
                    k as isize,
                    1,
                    b.as_ptr(),
                    n as isize,
                    1,
                    0.0,
                    out.as_mut_ptr(),
                    n as isize,
                    1,
                );
            }
            black_box(&out);
        });
    });
}

fn iterations(c: &mut Criterion) {
    let config = EnvOptions::preset("hover")
        .unwrap()
        .to_valid_config("hover")
        .unwrap();
    let mut group = c.benchmark_group("ppo_hover");
    group.sample_size(10);
    for envs in [256_usize, 64] {
        let settings = PpoSettings::default();
        let steps = (envs * settings.rollout_steps) as u64;
        group.bench_function(format!("one_iteration_{envs}_envs"), |b| {
            b.iter(|| {
                let mut none = |_: u64, _: f64, _| Ok(());
                black_box(
                    train(
                        config.clone(),
                        Arc::new(PaperExperts),
                        steps,
                        envs,
                        0,
                        &settings,
                        1,
                        &mut none,
                    )
                    .unwrap(),
                )
            });
        });
    }
    group.finish();
}

criterion_group!(benches, sgemm, iterations);
criterion_main!(benches);
