//! Determinism. Every env owns its wind stream (seeded `seed + i`) and every batched plant (the reduced model, the
//! full model and the rigid body) runs the same lane arithmetic as the scalar one, so: the same seed must give bit-identical runs; env i of a batch must equal
//! a scalar simulator seeded `seed + i`; and neither the batch size nor the thread count may change anything.

// Test code: panics are the failure signal, exact float equality is the determinism check.
#![allow(
    clippy::unwrap_used,
    clippy::float_cmp,
    clippy::cast_possible_truncation,
    clippy::cast_sign_loss
)]

mod common;

use quadgym_env_core::{
    BatchConfig, BatchSimulator, Command, ModelConfig, PlantInput, Scenario, SimdLevel, Simulator,
};

fn scenario(model: ModelConfig) -> Scenario {
    common::windy(model, Scenario::hover())
}

fn input(env: usize, k: usize) -> PlantInput {
    let (e, t) = (env as f64, k as f64 * 1e-3);
    PlantInput {
        thrust_n: 14.7 + 0.5 * (t * (1.0 + 0.1 * e)).sin(),
        angular_accel_radps2: [0.3 * (2.0 * t + e).sin(), -0.2 * (t - e).cos(), 0.05 * e],
    }
}

fn run_batch(model: ModelConfig, n: usize, threads: usize, steps: usize) -> Vec<[f64; 12]> {
    let mut b = BatchSimulator::new(
        &scenario(model),
        n,
        100,
        BatchConfig {
            threads: Some(threads),
            ..BatchConfig::default()
        },
    )
    .unwrap();
    if n >= 70 {
        assert_eq!(b.threads(), threads, "{model:?}");
    }
    for k in 0..steps {
        let inputs: Vec<_> = (0..n).map(|i| input(i, k)).collect();
        b.step(&inputs).unwrap();
    }
    b.states()
        .iter()
        .map(quadgym_env_core::State::to_array)
        .collect()
}

fn run_scalar(model: ModelConfig, env: usize, steps: usize) -> [f64; 12] {
    let mut sim = Simulator::with_seed(&scenario(model), 100 + env as u64).unwrap();
    for k in 0..steps {
        sim.step(&Command::Virtual(input(env, k))).unwrap();
    }
    sim.state().to_array()
}

/// Every plant: the reduced model and the two rotor plants, whose lanes integrate their own states.
const MODELS: [ModelConfig; 3] = [
    ModelConfig::Reduced,
    ModelConfig::Full {
        motor_time_constant_secs: 0.02,
    },
    ModelConfig::RigidBody {
        motor_time_constant_secs: 0.02,
    },
];

#[test]
fn same_seed_is_bit_identical_and_other_seeds_differ() {
    let s = scenario(ModelConfig::Reduced);
    let run = |seed| {
        let mut sim = Simulator::with_seed(&s, seed).unwrap();
        for k in 0..2000 {
            sim.step(&Command::Virtual(input(0, k))).unwrap();
        }
        sim.state().to_array()
    };
    assert_eq!(run(3), run(3));
    assert_ne!(run(3), run(4));
}

#[test]
fn batch_equals_scalar_and_ignores_size_and_threads() {
    for model in MODELS {
        let steps = 1000;
        // 70 envs: enough work that the batch really uses 2 threads for both models.
        let big = run_batch(model, 70, 2, steps);
        assert_eq!(
            big,
            run_batch(model, 70, 1, steps),
            "{model:?}: 1 vs 2 threads"
        );
        assert_eq!(
            big[..5],
            run_batch(model, 5, 2, steps)[..],
            "{model:?}: batch size"
        );
        for env in [0, 7, 8, 20, 69] {
            assert_eq!(
                big[env],
                run_scalar(model, env, steps),
                "{model:?}: env {env} vs scalar"
            );
        }
    }
}

#[test]
fn every_simd_level_gives_the_scalar_bits() {
    // Forcing each level this CPU has (the baseline everywhere, AVX2 and AVX-512 where present) runs the block
    // step compiled for that width, for every plant; each must equal the scalar simulator bit for bit, so a machine without
    // AVX-512 gives the same results as one with it.
    let levels = SimdLevel::available();
    assert_eq!(levels[0], SimdLevel::Baseline);
    let (n, steps) = (19, 1500);
    for model in MODELS {
        let scalar: Vec<[f64; 12]> = (0..n).map(|i| run_scalar(model, i, steps)).collect();
        for &level in &levels {
            let s = scenario(model);
            let states: Vec<[f64; 12]> =
                common::batch_states(&s, &vec![s.params.clone(); n], 100, level, steps, input)
                    .iter()
                    .map(quadgym_env_core::State::to_array)
                    .collect();
            assert_eq!(states, scalar, "{model:?} {level:?}");
        }
    }
}
