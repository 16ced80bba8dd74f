//! Wall-clock timing of batched stepping: `cargo run --release -p quadgym-env-core --example batch_timing -- N THREADS STEPS`.

use std::time::Instant;

use quadgym_env_core::{BatchConfig, BatchSimulator, PlantInput, Scenario, WindConfig};

fn main() {
    let args: Vec<usize> = std::env::args()
        .skip(1)
        .filter_map(|a| a.parse().ok())
        .collect();
    let (n, threads, steps) = (
        args.first().copied().unwrap_or(1024),
        args.get(1).copied().unwrap_or(2),
        args.get(2).copied().unwrap_or(20_000),
    );
    let scenario = Scenario {
        wind: vec![WindConfig::paper_steps()],
        ..Scenario::hover()
    };
    let inputs = vec![PlantInput::hover(scenario.params.hover_thrust_n()); n];
    let Ok(mut sim) = BatchSimulator::new(
        &scenario,
        n,
        0,
        BatchConfig {
            threads: Some(threads),
            ..Default::default()
        },
    ) else {
        eprintln!("invalid batch");
        return;
    };
    let start = Instant::now();
    for _ in 0..steps {
        if let Err(e) = sim.step(&inputs) {
            eprintln!("{e}");
            return;
        }
    }
    let secs = start.elapsed().as_secs_f64();
    println!(
        "{n} envs, {} threads: {:.1} M env-steps/s",
        sim.threads(),
        (n * steps) as f64 / secs / 1e6
    );
}
