//! Physics steps per second: one env, and batches of 1024 and 16384 on 1 and 2 threads, for the three plants
//! (RK4 at 1 ms, paper parameters, paper wind steps). Run with `cargo bench -p quadgym-env-core --bench step`.

// Bench code: a failed setup should abort the run loudly.
#![allow(clippy::unwrap_used)]

use std::hint::black_box;

use criterion::{Criterion, Throughput, criterion_group, criterion_main};
use quadgym_env_core::{
    BatchConfig, BatchSimulator, Command, ModelConfig, PlantInput, Scenario, Simulator, WindConfig,
};

fn scenario(model: ModelConfig) -> Scenario {
    Scenario {
        model,
        wind: vec![WindConfig::paper_steps()],
        ..Scenario::hover()
    }
}

fn models() -> [(&'static str, ModelConfig); 3] {
    [
        ("reduced", ModelConfig::Reduced),
        (
            "full",
            ModelConfig::Full {
                motor_time_constant_secs: 0.0,
            },
        ),
        (
            "rigid_body",
            ModelConfig::RigidBody {
                motor_time_constant_secs: 0.0,
            },
        ),
    ]
}

fn single(c: &mut Criterion) {
    let mut group = c.benchmark_group("single_env");
    group.throughput(Throughput::Elements(1000));
    for (name, model) in models() {
        let s = scenario(model);
        let u = Command::Virtual(PlantInput {
            thrust_n: s.params.hover_thrust_n(),
            angular_accel_radps2: [0.01, -0.01, 0.0],
        });
        group.bench_function(name, |b| {
            let mut sim = Simulator::new(&s).unwrap();
            b.iter(|| {
                sim.reset(0).unwrap();
                for _ in 0..1000 {
                    black_box(sim.step(black_box(&u)).unwrap());
                }
            });
        });
    }
    group.finish();
}

fn batch(c: &mut Criterion) {
    batch_of(c, 1024);
    batch_of(c, 16384);
}

fn batch_of(c: &mut Criterion, n: usize) {
    let mut group = c.benchmark_group(format!("batch_{n}"));
    group.throughput(Throughput::Elements(n as u64));
    for (name, model) in models() {
        let s = scenario(model);
        let inputs = vec![
            PlantInput {
                thrust_n: s.params.hover_thrust_n(),
                angular_accel_radps2: [0.01, -0.01, 0.0],
            };
            n
        ];
        for threads in [1, 2] {
            let mut sim = BatchSimulator::new(
                &s,
                n,
                0,
                BatchConfig {
                    threads: Some(threads),
                    ..Default::default()
                },
            )
            .unwrap();
            group.bench_function(format!("{name}/{threads}_threads"), |b| {
                b.iter(|| sim.step(black_box(&inputs)).unwrap());
            });
        }
    }
    group.finish();
}

criterion_group!(benches, single, batch);
criterion_main!(benches);
