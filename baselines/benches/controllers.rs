//! Cost of one control call per expert, and the wall time of the whole paper run (60 s at 1 kHz, 4 controllers,
//! scenarios A and B, in parallel as `quadgym-bench` runs it, without plots).
//! Run with `cargo bench -p quadgym-baselines --bench controllers`.

// Bench code: a failed setup should abort the run loudly.
#![allow(clippy::unwrap_used)]

use std::hint::black_box;

use criterion::{Criterion, criterion_group, criterion_main};
use quadgym_baselines::controllers::CONTROLLER_NAMES;
use quadgym_baselines::{Controller, ControllerConfig, run::run_episode};
use quadgym_env_core::{RefSample, Scenario, State};
use rayon::prelude::*;

fn control_call(c: &mut Criterion) {
    let mut group = c.benchmark_group("control_call");
    let state = State {
        position_in_world_m: [0.01, -0.02, 1.98],
        attitude_rad: [0.01, -0.01, 1.0],
        velocity_in_world_mps: [0.1, 0.05, -0.02],
        attitude_rate_radps: [0.02, -0.01, 0.0],
        rotor_speeds_radps: [0.0; 4],
    };
    let reference = RefSample {
        position_in_world_m: [0.0, 0.0, 2.0],
        yaw_rad: 1.047,
        ..RefSample::default()
    };
    for name in CONTROLLER_NAMES {
        let mut ctrl = ControllerConfig::by_name(name, 0.02)
            .unwrap()
            .build()
            .unwrap();
        let mut t = 0.0;
        group.bench_function(name, |b| {
            b.iter(|| {
                t += 0.001;
                black_box(
                    ctrl.control(t, black_box(&state), black_box(&reference))
                        .unwrap(),
                )
            });
        });
    }
    group.finish();
}

fn paper_run(c: &mut Criterion) {
    let mut group = c.benchmark_group("paper_run");
    group.sample_size(10);
    let jobs: Vec<(Scenario, ControllerConfig)> = [Scenario::paper_a(), Scenario::paper_b()]
        .into_iter()
        .flat_map(|s| {
            CONTROLLER_NAMES.map(|n| (s.clone(), ControllerConfig::by_name(n, 0.02).unwrap()))
        })
        .collect();
    group.bench_function("8_runs_60s_1khz", |b| {
        b.iter(|| {
            jobs.par_iter()
                .map(|(s, c)| run_episode(s, c, 0).unwrap().len())
                .sum::<usize>()
        });
    });
    group.finish();
}

criterion_group!(benches, control_call, paper_run);
criterion_main!(benches);
