//! Generative tests of the README's guarantees (promises 1-3 and 5 for env-core): any options table, TOML text or
//! scenario file resolves to a config or a typed error, never a panic; any action is stepped or rejected with a
//! typed error, a rejected action leaves the env exactly as it was (its twin that never saw the bad actions stays
//! equal bit for bit), and a finite action never gives a non-finite observation or reward; the wind and reference
//! samplers are finite at any time and seed; the batch gives the same bits at any thread count.
//!
//! Each property runs `QUADGYM_PROPTEST_CASES` cases (default 200; `make fuzz` runs 100 times more). A failing
//! case is shrunk and kept in `properties.proptest-regressions` beside this file, which proptest replays first.
// Test code: panics are the failure signal; exact float equality is the point.
#![allow(clippy::unwrap_used, clippy::float_cmp, clippy::needless_pass_by_value)]

use std::sync::Arc;

use proptest::prelude::*;
use proptest::test_runner::{Config, FileFailurePersistence};
use quadgym_env_core::{
    AutoresetMode, BatchConfig, EnvConfig, Error, NoExperts, QuadEnv, Reference, ReferenceConfig,
    Scenario, VecQuadEnv, Wind, WindConfig, options,
};
use serde_json::{Map, Value};

fn config() -> Config {
    let cases = std::env::var("QUADGYM_PROPTEST_CASES")
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(200);
    Config {
        cases,
        failure_persistence: Some(Box::new(FileFailurePersistence::SourceParallel(
            "proptest-regressions",
        ))),
        ..Config::default()
    }
}

/// The error kinds an input may be rejected with (all typed, all naming what was wrong).
fn is_input_error(e: &Error) -> bool {
    matches!(
        e,
        Error::InvalidOption { .. }
            | Error::InvalidConfig { .. }
            | Error::InvalidParameter { .. }
            | Error::InvalidMode { .. }
            | Error::Toml { .. }
            | Error::UnknownPreset { .. }
            | Error::UnknownExpert { .. }
            | Error::Expert { .. }
            | Error::UnsupportedCommand { .. }
    )
}

/// JSON values of every type, weighted towards the ones the options take.
fn json_value() -> impl Strategy<Value = Value> {
    let leaf = prop_oneof![
        Just(Value::Null),
        any::<bool>().prop_map(Value::from),
        any::<i64>().prop_map(Value::from),
        (0_u64..12).prop_map(Value::from),
        (-3.0_f64..3.0).prop_map(Value::from),
        any::<f64>()
            .prop_filter("JSON numbers are finite", |v| v.is_finite())
            .prop_map(Value::from),
        prop::sample::select(vec![
            "paper",
            "os4",
            "crazyflie",
            "full",
            "rigid_body",
            "reduced",
            "rotor_speeds",
            "motor_forces",
            "body_rates",
            "cross",
            "plus",
            "residual",
            "gains",
            "thrust_accel",
            "dryden",
            "paper-a",
            "paper-b",
            "none",
            "hover",
            "random",
            "circle",
            "helix",
            "lemniscate",
            "paper-arc",
            "a",
            "b",
            "",
        ])
        .prop_map(Value::from),
        "\\PC{0,6}".prop_map(Value::from),
    ];
    leaf.prop_recursive(2, 12, 4, |inner| {
        prop_oneof![
            prop::collection::vec(inner.clone(), 0..4).prop_map(Value::Array),
            prop::collection::vec((option_key(), inner), 0..4)
                .prop_map(|kv| Value::Object(kv.into_iter().collect())),
        ]
    })
}

/// Option names (and the keys of their tables), with some that are not.
fn option_key() -> impl Strategy<Value = String> {
    let mut known: Vec<String> = options::OPTIONS
        .iter()
        .flat_map(|o| std::iter::once(o.key).chain(o.deprecated_key))
        .map(str::to_string)
        .collect();
    known.extend(options::EXTRA_KEYS.iter().map(|k| (*k).to_string()));
    known.extend(options::RENAMED.iter().map(|(old, _)| (*old).to_string()));
    known.extend(
        [
            "toward",
            "fraction_range",
            "mass_kg",
            "inertia_kg_m2",
            "type",
            "radius_m",
            "position_noise_std_m",
            "rate_bias_walk_radps_per_sqrt_s",
            "tracking",
        ]
        .map(String::from),
    );
    prop_oneof![
        8 => prop::sample::select(known),
        1 => "[a-z_]{1,10}",
    ]
}

fn options_table() -> impl Strategy<Value = Map<String, Value>> {
    prop::collection::vec((option_key(), json_value()), 0..6)
        .prop_map(|kv| kv.into_iter().collect())
}

/// Steps a freshly built env a few times: it must not panic, and a finite action must give finite outputs.
fn fly_briefly(config: EnvConfig, seed: u64) -> Result<(), TestCaseError> {
    let Ok(mut env) = QuadEnv::new(config, Arc::new(NoExperts)) else {
        return Ok(()); // a typed construction error is an answer
    };
    let n = env.action_size();
    match env.reset(Some(seed)) {
        Ok(obs) => prop_assert!(obs.iter().all(|v| v.is_finite()), "reset obs {obs:?}"),
        Err(e) => {
            prop_assert!(
                is_input_error(&e) || matches!(e, Error::NonFinite { .. }),
                "{e:?}"
            );
            return Ok(());
        }
    }
    for k in 0..5 {
        let action: Vec<f64> = (0..n).map(|i| 0.3 * ((k * n + i) as f64).sin()).collect();
        match env.step(&action) {
            Ok(r) => {
                prop_assert!(r.observation.iter().all(|v| v.is_finite()));
                prop_assert!(r.reward.is_finite(), "reward {}", r.reward);
                if r.terminated || r.truncated {
                    break;
                }
            }
            Err(e) => prop_assert!(is_input_error(&e), "step {k}: {e:?}"),
        }
    }
    Ok(())
}

proptest! {
    #![proptest_config(config())]

    #[test]
    fn any_options_table_resolves_or_names_its_error(
        preset in prop::sample::select(vec!["custom", "hover", "track", "paper-arc", "robust", "nope"]),
        given in options_table(),
        seed in any::<u64>(),
    ) {
        match options::resolve(preset, &given) {
            Ok((_, config)) => fly_briefly(config, seed)?,
            Err(e) => {
                prop_assert!(matches!(e, Error::InvalidOption { .. }), "{e:?}");
                prop_assert!(!e.to_string().is_empty());
            }
        }
    }

    #[test]
    fn any_toml_text_resolves_or_names_its_error(text in "\\PC{0,80}", valid in options_table()) {
        for t in [text.clone(), toml::to_string(&valid).unwrap_or_default(), format!("preset = \"robust\"\n{text}")] {
            if let Err(e) = options::resolve_toml(&t) {
                prop_assert!(matches!(e, Error::Toml { .. } | Error::InvalidOption { .. }), "{e:?}");
            }
        }
    }

    #[test]
    fn a_mutated_scenario_file_parses_or_names_its_error(
        edits in prop::collection::vec((any::<prop::sample::Index>(), any::<u8>()), 1..6),
        cut in any::<prop::sample::Index>(),
    ) {
        let mut bytes = Scenario::paper_a().to_toml_string().unwrap().into_bytes();
        for (at, byte) in edits {
            let i = at.index(bytes.len());
            bytes[i] = byte;
        }
        bytes.truncate(cut.index(bytes.len() + 1));
        let text = String::from_utf8_lossy(&bytes);
        match Scenario::from_toml_str(&text) {
            Ok(s) => {
                // A scenario that parses is checked on use.
                let _ = s.validate();
            }
            Err(e) => prop_assert!(is_input_error(&e), "{e:?}"),
        }
    }

    #[test]
    fn any_action_is_stepped_or_rejected_and_a_rejection_changes_nothing(
        preset in prop::sample::select(vec!["hover", "track", "robust", "paper-arc"]),
        seed in any::<u64>(),
        actions in prop::collection::vec(action(), 1..40),
    ) {
        let mut given = Map::new();
        given.insert("episode_secs".into(), Value::from(0.3));
        let (_, config) = options::resolve(preset, &given).unwrap();
        let mut env = QuadEnv::new(config.clone(), Arc::new(NoExperts)).unwrap();
        let mut twin = QuadEnv::new(config, Arc::new(NoExperts)).unwrap();
        prop_assert_eq!(env.reset(Some(seed)).unwrap(), twin.reset(Some(seed)).unwrap());
        for a in &actions {
            match env.step(a) {
                Ok(r) => {
                    let t = twin.step(a).unwrap();
                    prop_assert_eq!(&r.observation, &t.observation);
                    prop_assert_eq!(r.reward.to_bits(), t.reward.to_bits());
                    prop_assert!(r.observation.iter().all(|v| v.is_finite()));
                    prop_assert!(r.reward.is_finite());
                    if r.terminated {
                        prop_assert!(r.reason.is_some(), "a termination names its reason");
                    }
                    if r.terminated || r.truncated {
                        prop_assert_eq!(env.reset(None).unwrap(), twin.reset(None).unwrap());
                    }
                }
                Err(e) => {
                    let finite = a.iter().all(|v| v.is_finite());
                    prop_assert!(
                        matches!(e, Error::ActionShape { .. } | Error::NonFiniteAction { .. }),
                        "{e:?}"
                    );
                    prop_assert!(!(finite && a.len() == 4), "a valid action was rejected: {e:?}");
                }
            }
        }
    }

    #[test]
    fn any_batch_of_actions_is_stepped_or_rejected_and_a_rejection_changes_nothing(
        seed in any::<u64>(),
        threads in 1_usize..4,
        batches in prop::collection::vec(prop::collection::vec(action_value(), 12), 1..20),
        poison in prop::collection::vec(any::<bool>(), 20),
    ) {
        let mut given = Map::new();
        given.insert("episode_secs".into(), Value::from(0.2));
        let (_, config) = options::resolve("track", &given).unwrap();
        let make = |threads| {
            let batch = BatchConfig { threads: Some(threads), ..BatchConfig::default() };
            VecQuadEnv::new(&config, Arc::new(NoExperts), 3, batch, AutoresetMode::NextStep).unwrap()
        };
        // The twin runs on another thread count: promise 5 along the way.
        let (mut env, mut twin) = (make(threads), make(1));
        prop_assert_eq!(env.reset(Some(seed), None).unwrap().observations, twin.reset(Some(seed), None).unwrap().observations);
        for (k, a) in batches.iter().enumerate() {
            let mut a = a.clone();
            if poison[k] {
                a[k % 12] = f64::NAN;
            }
            match env.step(&a) {
                Ok(r) => {
                    let t = twin.step(&a).unwrap();
                    prop_assert_eq!(&r.observations, &t.observations);
                    prop_assert_eq!(&r.rewards, &t.rewards);
                    prop_assert!(r.observations.iter().all(|v| v.is_finite()));
                    prop_assert!(r.rewards.iter().all(|v| v.is_finite()));
                }
                Err(e) => {
                    prop_assert!(matches!(e, Error::NonFiniteAction { .. } | Error::Batch { .. }), "{e:?}");
                    prop_assert!(a.iter().any(|v| !v.is_finite()), "finite actions rejected: {e:?}");
                }
            }
        }
    }

    #[test]
    fn the_wind_and_the_references_are_finite_at_any_time_and_seed(
        seed in any::<u64>(),
        times in prop::collection::vec(0.0_f64..1e5, 1..30),
        which in 0_usize..4,
    ) {
        let winds = [
            vec![WindConfig::Dryden(quadgym_env_core::DrydenConfig::default())],
            vec![WindConfig::paper_steps()],
            vec![WindConfig::paper_pulses()],
            vec![WindConfig::paper_steps(), WindConfig::Dryden(quadgym_env_core::DrydenConfig::default())],
        ];
        let mut wind = Wind::new(&winds[which], seed).unwrap();
        let mut sorted = times.clone();
        sorted.sort_by(f64::total_cmp);
        for t in &sorted {
            prop_assert!(wind.sample(*t, 0.001).iter().all(|f| f.is_finite()), "wind at {t}");
        }
        for name in ["random", "paper-arc", "circle", "helix", "lemniscate", "hover"] {
            let mut given = Map::new();
            given.insert("reference".into(), Value::from(name));
            let (_, c) = options::resolve("custom", &given).unwrap();
            let r = Reference::new(&c.scenario.reference, seed).unwrap();
            for t in &times {
                let s = r.sample(*t);
                let values = s.position_in_world_m.iter().chain(&s.velocity_in_world_mps).chain(&s.acceleration_in_world_mps2);
                prop_assert!(values.copied().chain([s.yaw_rad, s.yaw_rate_radps, s.yaw_accel_radps2]).all(f64::is_finite), "{name} at {t}");
            }
        }
        let _ = ReferenceConfig::paper_arc();
    }
}

fn action_value() -> impl Strategy<Value = f64> {
    prop_oneof![
        6 => -1.5_f64..1.5,
        1 => any::<f64>(),
        1 => prop::sample::select(vec![f64::NAN, f64::INFINITY, f64::NEG_INFINITY, f64::MAX, -f64::MAX, 1e300, 0.0]),
    ]
}

/// Mostly 4 values (the action size), sometimes another length.
fn action() -> impl Strategy<Value = Vec<f64>> {
    prop_oneof![
        8 => prop::collection::vec(action_value(), 4),
        1 => prop::collection::vec(action_value(), 0..8),
    ]
}

fn fewer_cases() -> Config {
    let c = config();
    Config {
        cases: (c.cases / 10).max(1),
        ..c
    }
}

proptest! {
    #![proptest_config(fewer_cases())]

    /// Promise 5: the same seeds give the same bits whatever the thread count, the batch size and the envs reset
    /// by mask: batch env i always equals a scalar env seeded `seed + i` and reset alike.
    #[test]
    fn a_batch_equals_its_scalar_envs_at_any_size_thread_count_and_reset_mask(
        preset in prop::sample::select(vec!["track", "robust"]),
        n in 1_usize..70,
        threads in 1_usize..5,
        seed in any::<u64>(),
        masks in prop::collection::vec(prop::collection::vec(any::<bool>(), 70), 8),
    ) {
        let mut given = Map::new();
        given.insert("episode_secs".into(), Value::from(0.25));
        let (_, config) = options::resolve(preset, &given).unwrap();
        let batch = BatchConfig { threads: Some(threads), ..BatchConfig::default() };
        let mut v = VecQuadEnv::new(&config, Arc::new(NoExperts), n, batch, AutoresetMode::Disabled).unwrap();
        let o = v.observation_size();
        let first = v.reset(Some(seed), None).unwrap();
        let mut scalars: Vec<QuadEnv> = (0..n)
            .map(|i| {
                let mut s = QuadEnv::new(config.clone(), Arc::new(NoExperts)).unwrap();
                s.reset(Some(seed.wrapping_add(i as u64))).unwrap();
                s
            })
            .collect();
        for (i, s) in scalars.iter().enumerate() {
            prop_assert_eq!(&first.observations[i * o..(i + 1) * o], &s.observation()[..], "env {} at reset", i);
        }
        let mut done = vec![false; n];
        for (round, mask) in masks.iter().enumerate() {
            for step in 0..4 {
                if done.iter().any(|d| *d) {
                    break; // an ended episode waits for the masked reset below
                }
                let actions: Vec<f64> = (0..n * 4).map(|k| 0.2 * ((k + 3 * step + round) as f64).cos()).collect();
                let out = v.step(&actions).unwrap();
                for (i, s) in scalars.iter_mut().enumerate() {
                    let r = s.step(&actions[i * 4..(i + 1) * 4]).unwrap();
                    prop_assert_eq!(&out.observations[i * o..(i + 1) * o], &r.observation[..], "env {} round {} step {}", i, round, step);
                    prop_assert_eq!(out.rewards[i].to_bits(), r.reward.to_bits());
                    done[i] = r.terminated || r.truncated;
                }
            }
            let mask: Vec<bool> = (0..n).map(|i| mask[i] || done[i]).collect();
            let out = v.reset(None, Some(&mask)).unwrap();
            for (i, s) in scalars.iter_mut().enumerate() {
                if mask[i] {
                    s.reset(None).unwrap();
                    done[i] = false;
                }
                prop_assert_eq!(&out.observations[i * o..(i + 1) * o], &s.observation()[..], "env {} after masked reset {}", i, round);
            }
        }
    }
}
