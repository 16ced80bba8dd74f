//! Env-steps per second of the batched env in the expert action modes, without Python:
//! `cargo run --release -p quadgym-baselines --example expert_throughput -- [NUM_ENVS] [THREADS] [STEPS]
//! [PRESET] [MODE] [EXPERT]` (defaults 1024, 2, 500, `hover`, `residual`, none): a registered id's options with the
//! action mode `MODE` (`residual`, `gains`, or any other), zero actions, default control (the preset's
//! decimation). With `EXPERT` (`af-pd-smc`, `pid`, …) every step also asks for that expert's actions of every env
//! (`expert_actions`), as a behaviour-cloning loop does.

use std::sync::Arc;
use std::time::Instant;

use quadgym_baselines::PaperExperts;
use quadgym_env_core::options;
use quadgym_env_core::{AutoresetMode, BatchConfig, VecOutput, VecQuadEnv};

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let raw: Vec<String> = std::env::args().skip(1).collect();
    let number = |i: usize, default: usize| -> Result<usize, Box<dyn std::error::Error>> {
        raw.get(i).map_or(Ok(default), |a| Ok(a.parse()?))
    };
    let (num_envs, threads, steps) = (number(0, 1024)?, number(1, 2)?, number(2, 500)?);
    let preset = raw.get(3).cloned().unwrap_or_else(|| "hover".into());
    let mode = raw.get(4).cloned().unwrap_or_else(|| "residual".into());
    let expert = raw.get(5).cloned();
    let given = serde_json::json!({ "action_mode": mode });
    let given = given.as_object().cloned().unwrap_or_default();
    let (_, config) = options::resolve(&preset, &given)?;
    let batch = BatchConfig {
        threads: Some(threads),
        max_simd: None,
    };
    let mut env = VecQuadEnv::new(
        &config,
        Arc::new(PaperExperts),
        num_envs,
        batch,
        AutoresetMode::NextStep,
    )?;
    env.reset(Some(0), None)?;
    let actions = vec![0.0; num_envs * config.action_size()];
    let mut out = VecOutput::default();
    let mut checksum = 0.0;
    let start = Instant::now();
    for _ in 0..steps {
        if let Some(name) = &expert {
            checksum += env.expert_actions(name)?.iter().sum::<f64>();
        }
        env.step_into(&actions, &mut out)?;
    }
    let secs = start.elapsed().as_secs_f64();
    #[allow(clippy::cast_precision_loss)]
    let rate = (num_envs * steps) as f64 / secs;
    println!(
        "{preset}, {mode}{}: {num_envs} envs, {} threads, {:?}: {rate:.0} env-steps/s (checksum {checksum:.3})",
        expert.map_or_else(String::new, |e| format!(" + expert_actions({e})")),
        env.threads(),
        env.simd_level()
    );
    Ok(())
}
