//! The portable lane path: every preset's env batch run with its SIMD level capped at the baseline (what a CPU
//! without AVX2, or a non-x86 target, runs) gives the bits of the widest level this CPU has, for observations,
//! rewards and episode ends alike, through autoresets.
// Test code: panics are the failure signal; exact float equality is the determinism check.
#![allow(clippy::unwrap_used, clippy::float_cmp)]

use std::sync::Arc;

use quadgym_env_core::{AutoresetMode, BatchConfig, NoExperts, SimdLevel, VecQuadEnv, options};

fn run(preset: &str, max_simd: SimdLevel) -> Vec<(Vec<f32>, Vec<f64>, Vec<bool>)> {
    // Short episodes, so that the run crosses autoresets; thrust-accel needs no expert.
    let given = serde_json::json!({"episode_secs": 0.5, "action_mode": "thrust_accel"});
    let mut given = given.as_object().cloned().unwrap();
    if preset == "robust" {
        // The rigid body on its rotors, driven by virtual inputs here (rotor speeds are its default).
        given.insert("model".into(), "full".into());
    }
    let (_, config) = options::resolve(preset, &given).unwrap();
    let batch = BatchConfig {
        threads: Some(1),
        max_simd: Some(max_simd),
    };
    let n = 11;
    let mut env = VecQuadEnv::new(
        &config,
        Arc::new(NoExperts),
        n,
        batch,
        AutoresetMode::NextStep,
    )
    .unwrap();
    let first = env.reset(Some(3), None).unwrap();
    let mut out = vec![(first.observations, first.rewards, first.truncated)];
    let size = config.action_size();
    for k in 0..120_usize {
        let actions: Vec<f64> = (0..n * size)
            .map(|j| 0.05 * (((j * 7 + k * 3) % 11) as f64 / 5.0 - 1.0))
            .collect();
        let o = env.step(&actions).unwrap();
        out.push((o.observations, o.rewards, o.truncated));
    }
    out
}

#[test]
fn every_preset_gives_the_same_bits_at_the_baseline_level() {
    let widest = *SimdLevel::available().last().unwrap();
    for preset in ["hover", "track", "paper-arc", "robust"] {
        let baseline = run(preset, SimdLevel::Baseline);
        let wide = run(preset, widest);
        assert!(
            baseline.iter().any(|(_, _, t)| t.iter().any(|x| *x)),
            "{preset}: no episode ended"
        );
        assert_eq!(baseline, wide, "{preset}: Baseline against {widest:?}");
    }
}
