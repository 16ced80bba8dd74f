//! The registered presets' trajectories are pinned: a fixed action sequence from fixed seeds, on `hover`, `track`
//! (Dryden wind, random references, mass and drag randomisation) and `paper-arc`, gives exactly the observations
//! and rewards recorded in `tests/golden/trajectories.txt`, so that new options with defaults of "off" (delays,
//! sensor noise, actuator randomisation) provably leave the existing envs alone. The file was written by the
//! build before the delays existed (`QUADGYM_BLESS=1 cargo test -p quadgym-env-core --test golden_trajectories`
//! rewrites it; do that only for an intended change of the presets, and say so in the commit).
// Test code: panics are the failure signal.
#![allow(clippy::unwrap_used)]

use std::fmt::Write as _;
use std::sync::Arc;

use quadgym_env_core::{NoExperts, QuadEnv, options};

/// One line per preset and seed: the bits of every 10th observation component sum and of every reward.
fn trajectories() -> String {
    let mut out = String::new();
    for preset in ["hover", "track", "paper-arc"] {
        let (_, config) = options::resolve(preset, &serde_json::Map::new()).unwrap();
        for seed in [0_u64, 7] {
            let mut env = QuadEnv::new(config.clone(), Arc::new(NoExperts)).unwrap();
            let first = env.reset(Some(seed)).unwrap();
            let mut line = format!("{preset} {seed}");
            let mut digest = |obs: &[f32], reward: f64| {
                let sum: f64 = obs.iter().map(|&v| f64::from(v)).sum();
                let _ = write!(line, " {:016x}:{:016x}", sum.to_bits(), reward.to_bits());
            };
            digest(&first, 0.0);
            for step in 0..300_u32 {
                let x = f64::from(step);
                let action = [
                    0.05 * (0.1 * x).sin(),
                    0.02 * (0.07 * x).cos(),
                    -0.01,
                    0.015,
                ];
                let r = env.step(&action).unwrap();
                if step % 10 == 0 {
                    digest(&r.observation, r.reward);
                }
                if r.terminated || r.truncated {
                    digest(&env.reset(None).unwrap(), 0.0);
                }
            }
            out.push_str(&line);
            out.push('\n');
        }
    }
    out
}

#[test]
fn the_presets_trajectories_are_unchanged() {
    let path =
        std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/golden/trajectories.txt");
    let now = trajectories();
    if std::env::var_os("QUADGYM_BLESS").is_some() {
        std::fs::write(&path, &now).unwrap();
        return;
    }
    let pinned = std::fs::read_to_string(&path).unwrap();
    for (a, b) in pinned.lines().zip(now.lines()) {
        assert_eq!(a, b, "a preset's trajectory changed");
    }
    assert_eq!(pinned.lines().count(), now.lines().count());
}
