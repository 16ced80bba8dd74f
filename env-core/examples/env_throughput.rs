//! Env-steps per second of the batched env without Python: `cargo run --release --example env_throughput --
//! [NUM_ENVS] [THREADS] [DECIMATION] [STEPS] [PRESET]` (defaults 1024, 2, 1, 2000, `hover`): a registered id's
//! options (`hover`, `track`, `paper-arc`) with the reduced model, physics dt 1 ms and random actions in
//! [−0.05, 0.05].

use std::sync::Arc;
use std::time::Instant;

use quadgym_env_core::options;
use quadgym_env_core::{AutoresetMode, BatchConfig, NoExperts, VecOutput, VecQuadEnv};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let raw: Vec<String> = std::env::args().skip(1).collect();
    let preset = raw.get(4).cloned().unwrap_or_else(|| "hover".into());
    let args: Vec<usize> = raw
        .iter()
        .take(4)
        .map(|a| a.parse())
        .collect::<Result<_, _>>()?;
    let arg = |i: usize, default: usize| args.get(i).copied().unwrap_or(default);
    let (num_envs, threads, decimation, steps) = (arg(0, 1024), arg(1, 2), arg(2, 1), arg(3, 2000));
    let given = serde_json::json!({
        "physics_dt_secs": 0.001,
        "control_decimation": decimation,
        "episode_secs": 10.0,
    });
    let given = given.as_object().cloned().unwrap_or_default();
    let (_, config) = options::resolve(&preset, &given)?;
    let batch = BatchConfig {
        threads: Some(threads),
        max_simd: None,
    };
    let mut env = VecQuadEnv::new(
        &config,
        Arc::new(NoExperts),
        num_envs,
        batch,
        AutoresetMode::NextStep,
    )?;
    env.reset(Some(0), None)?;
    let mut rng = ChaCha8Rng::seed_from_u64(0);
    let actions: Vec<Vec<f64>> = (0..8)
        .map(|_| {
            (0..num_envs * 4)
                .map(|_| rng.random_range(-0.05..0.05))
                .collect()
        })
        .collect();
    let mut out = VecOutput::default();
    // QUADGYM_BENCH_NO_COLLECT=1 leaves the results in the blocks, to time the step without its outputs.
    let collect = std::env::var_os("QUADGYM_BENCH_NO_COLLECT").is_none();
    let start = Instant::now();
    for k in 0..steps {
        if collect {
            env.step_into(&actions[k % 8], &mut out)?;
        } else {
            env.step_only(&actions[k % 8])?;
        }
    }
    let secs = start.elapsed().as_secs_f64();
    #[allow(clippy::cast_precision_loss)]
    let rate = (num_envs * steps) as f64 / secs;
    println!(
        "{preset}: {num_envs} envs, {} threads, decimation {decimation}, {:?}: {rate:.0} env-steps/s",
        env.threads(),
        env.simd_level()
    );
    Ok(())
}
