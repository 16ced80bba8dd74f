//! The MCAP writer alone, on one thread: one 60 s paper-B episode of AF-PD-SMC at 100 Hz (6,000 logged steps,
//! 24,000 messages: two transforms, one scene update and one state per step) encoded by the Foxglove sink and
//! written to a file in the temp folder, once per chunk compression (zstd level 1, the default; lz4; none).
//! Criterion reports messages per second.
//! Run with `cargo bench -p quadgym-baselines --bench recording`.

// Bench code: a failed setup should abort the run loudly.
#![allow(clippy::unwrap_used)]

use criterion::{Criterion, Throughput, criterion_group, criterion_main};
use quadgym_baselines::{ControllerConfig, run::run_episode};
use quadgym_env_core::Scenario;
use quadgym_logs::{EpisodeMeta, FoxgloveSink, FoxgloveTargets, McapCompression};

fn mcap_writer(c: &mut Criterion) {
    let scenario = Scenario::paper_b();
    let controller = ControllerConfig::by_name("af-pd-smc", 0.02).unwrap();
    let trace = run_episode(&scenario, &controller, 0).unwrap();
    let records = trace.step_records(10);
    let meta = EpisodeMeta {
        scenario_toml: scenario.to_toml_string().unwrap(),
        ..EpisodeMeta::default()
    };
    let path = std::env::temp_dir().join(format!("quadgym-bench-{}.mcap", std::process::id()));
    let mut group = c.benchmark_group("mcap_writer");
    group.sample_size(20);
    group.throughput(Throughput::Elements(4 * records.len() as u64));
    for compression in [
        McapCompression::Lz4,
        McapCompression::Zstd,
        McapCompression::None,
    ] {
        group.bench_function(format!("paper_b_episode_{}", compression.name()), |b| {
            b.iter(|| {
                let mut sink = FoxgloveSink::create(&FoxgloveTargets {
                    mcap: Some(path.clone()),
                    compression,
                    ..FoxgloveTargets::default()
                })
                .unwrap();
                sink.begin_episode(&meta, trace.plant_hover_thrust_n)
                    .unwrap();
                for r in &records {
                    sink.record(r).unwrap();
                }
                sink.end_episode().unwrap();
                sink.finish().unwrap();
            });
        });
        println!(
            "{}: {} bytes",
            compression.name(),
            std::fs::metadata(&path).map_or(0, |m| m.len())
        );
    }
    group.finish();
    std::fs::remove_file(&path).ok();
}

criterion_group!(benches, mcap_writer);
criterion_main!(benches);
