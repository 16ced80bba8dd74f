//! The env's contract without experts: typed errors before anything moves, the reward is the sum of its
//! terms, an episode ends once, the rotor-speed mode needs the full model, snapshots replay exactly, and the
//! batch's two autoreset modes.
// Test code: panics are the failure signal; exact float equality is the determinism check.
#![allow(clippy::unwrap_used, clippy::float_cmp)]

use std::sync::Arc;

use quadgym_env_core::{
    ActionMode, AutoresetMode, BatchConfig, EnvConfig, Error, ModelConfig, NoExperts, QuadEnv,
    Scenario, VecQuadEnv,
};

fn config(duration_secs: f64) -> EnvConfig {
    let mut c = EnvConfig::new(Scenario {
        duration_secs,
        control_decimation: 10,
        ..Scenario::hover()
    });
    c.randomisation.start_position_spread_m = 0.1;
    c.start_at_reference = true;
    c
}

fn env(c: EnvConfig) -> QuadEnv {
    QuadEnv::new(c, Arc::new(NoExperts)).unwrap()
}

#[test]
fn errors_are_typed_and_the_reward_is_the_sum_of_its_terms() {
    let mut e = env(config(1.0));
    assert!(matches!(e.step(&[0.0; 4]), Err(Error::NotReset)));
    e.reset(Some(1)).unwrap();
    assert!(matches!(
        e.step(&[0.0; 3]),
        Err(Error::ActionShape {
            expected: 4,
            got: 3
        })
    ));
    assert!(matches!(
        e.step(&[0.0, f64::NAN, 0.0, 0.0]),
        Err(Error::NonFiniteAction { index: 1, .. })
    ));
    assert_eq!(e.control_steps(), 0, "a rejected action moves nothing");
    let r = e.step(&[0.1, 0.0, 0.0, 0.0]).unwrap();
    assert_eq!(r.reward, r.terms.total());
    assert!(matches!(
        e.expert_action("af-pd-smc"),
        Err(Error::UnknownExpert { .. })
    ));
}

#[test]
fn an_episode_ends_once_and_then_needs_a_reset() {
    let mut e = env(config(0.2));
    e.reset(Some(0)).unwrap();
    let mut last = None;
    for _ in 0..20 {
        last = Some(e.step(&[0.0; 4]).unwrap());
    }
    assert!(last.unwrap().truncated);
    assert!(matches!(e.step(&[0.0; 4]), Err(Error::EpisodeOver)));
    e.reset(None).unwrap();
    e.step(&[0.0; 4]).unwrap();
}

#[test]
fn rotor_speeds_need_the_full_model() {
    let mut c = config(1.0);
    c.action_mode = ActionMode::RotorSpeeds;
    let e = QuadEnv::new(c.clone(), Arc::new(NoExperts)).unwrap_err();
    assert!(e.to_string().contains("rotor_speeds"), "{e}");
    c.scenario.model = ModelConfig::Full {
        motor_time_constant_secs: 0.0,
    };
    env(c).reset(Some(0)).unwrap();
}

#[test]
fn snapshots_replay_exactly() {
    let mut e = env(config(5.0));
    e.reset(Some(5)).unwrap();
    for k in 0..50 {
        e.step(&[0.1 * f64::from(k % 3); 4]).unwrap();
    }
    let copy = QuadEnv::from_snapshot(&e.snapshot(), Arc::new(NoExperts)).unwrap();
    assert_eq!(copy.state(), e.state());
    assert_eq!(copy.observation(), e.observation());
}

#[test]
fn both_autoreset_modes_equal_the_scalar_env() {
    for (threads, mode) in [
        (1, AutoresetMode::NextStep),
        (2, AutoresetMode::NextStep),
        (2, AutoresetMode::SameStep),
    ] {
        let batch = BatchConfig {
            threads: Some(threads),
            max_simd: None,
        };
        let mut v = VecQuadEnv::new(&config(0.3), Arc::new(NoExperts), 40, batch, mode).unwrap();
        let first = v.reset(Some(7), None).unwrap();
        let mut scalar = env(config(0.3));
        let obs0 = scalar.reset(Some(7 + 13)).unwrap();
        let o = obs0.len();
        assert_eq!(&first.observations[13 * o..14 * o], &obs0[..]);
        let actions = vec![0.05; 40 * 4];
        for k in 0..30 {
            let out = v.step(&actions).unwrap();
            let s = scalar.step(&actions[..4]).unwrap();
            assert_eq!(out.rewards[13], s.reward, "{mode:?} step {k}");
            assert_eq!(out.truncated[13], s.truncated);
            if s.truncated {
                match mode {
                    AutoresetMode::SameStep => {
                        assert!(
                            out.final_observations
                                .iter()
                                .any(|(i, f)| *i == 13 && *f == s.observation)
                        );
                        let next = scalar.reset(None).unwrap();
                        assert_eq!(&out.observations[13 * o..14 * o], &next[..]);
                    }
                    AutoresetMode::NextStep => {
                        let next = v.step(&actions).unwrap();
                        assert_eq!(next.rewards[13], 0.0);
                        assert!(!next.truncated[13]);
                        assert_eq!(
                            &next.observations[13 * o..14 * o],
                            &scalar.reset(None).unwrap()[..]
                        );
                    }
                    AutoresetMode::Disabled => unreachable!(),
                }
                break;
            }
        }
    }
}

#[test]
fn bad_batches_are_rejected_before_anything_moves() {
    let batch = BatchConfig {
        threads: Some(1),
        max_simd: None,
    };
    let mut v = VecQuadEnv::new(
        &config(1.0),
        Arc::new(NoExperts),
        3,
        batch,
        AutoresetMode::NextStep,
    )
    .unwrap();
    assert!(matches!(v.step(&[0.0; 12]), Err(Error::NotReset)));
    v.reset(Some(0), None).unwrap();
    let before = v.states();
    assert!(matches!(
        v.step(&[0.0; 11]),
        Err(Error::BatchShape {
            expected: [3, 4],
            got: 11
        })
    ));
    let mut bad = [0.0; 12];
    bad[6] = f64::NAN;
    let e = v.step(&bad).unwrap_err();
    assert!(matches!(e, Error::Batch { env: 1, .. }), "{e:?}");
    assert!(matches!(e.root(), Error::NonFiniteAction { index: 2, .. }));
    assert!(v.reset(None, Some(&[true, false])).is_err());
    assert_eq!(v.states(), before, "nothing moved");
}

#[test]
fn a_diverging_env_terminates_with_a_finite_state_and_alone() {
    // An absurd drag makes the explicit integration blow up (a stiff plant): the velocity overflows.
    let mut c = config(1.0);
    c.scenario.params.translational_drag_n_s_per_m = [1e300; 3];
    c.randomisation.start_velocity_spread_mps = 0.2;
    let mut scalar = env(c.clone());
    scalar.reset(Some(0)).unwrap();
    let r = (0..20)
        .map(|_| scalar.step(&[0.0; 4]).unwrap())
        .find(|r| r.terminated)
        .unwrap();
    assert_eq!(
        r.reason,
        Some(quadgym_env_core::task::TerminationReason::NonFiniteState)
    );
    assert!(
        scalar.state().unwrap().is_finite(),
        "the last finite state is kept"
    );
    assert!(r.observation.iter().all(|v| v.is_finite()));
    assert!(r.reward.is_finite());
    // The same in a batch: every env diverges, and each ends with the same reason and finite outputs.
    let batch = BatchConfig {
        threads: Some(1),
        max_simd: None,
    };
    let mut v =
        VecQuadEnv::new(&c, Arc::new(NoExperts), 9, batch, AutoresetMode::SameStep).unwrap();
    v.reset(Some(0), None).unwrap();
    let out = v.step(&[0.0; 36]).unwrap();
    assert!(out.observations.iter().all(|x| x.is_finite()));
    assert!(out.rewards.iter().all(|x| x.is_finite()));
    assert!(
        out.reasons
            .iter()
            .all(|r| *r == Some(quadgym_env_core::task::TerminationReason::NonFiniteState))
    );
    assert!(v.states().iter().all(quadgym_env_core::State::is_finite));
    // In a batch, only the env that ends is affected: its neighbours in the SIMD block go on.
    c.scenario.params.translational_drag_n_s_per_m = [0.0; 3];
    c.randomisation.start_velocity_spread_mps = 0.0;
    c.action_scaling.max_angular_accel_radps2 = 1e307;
    let batch = BatchConfig {
        threads: Some(1),
        max_simd: None,
    };
    let mut v =
        VecQuadEnv::new(&c, Arc::new(NoExperts), 8, batch, AutoresetMode::NextStep).unwrap();
    v.reset(Some(0), None).unwrap();
    let mut actions = vec![0.0; 32];
    actions[4 * 3 + 1] = 1.0;
    let mut ended = false;
    for _ in 0..20 {
        let out = v.step(&actions).unwrap();
        assert!(out.observations.iter().all(|x| x.is_finite()));
        ended |= out.terminated[3];
        for i in [0, 1, 2, 4, 5, 6, 7] {
            assert!(!out.terminated[i], "env {i} is not touched by env 3");
        }
    }
    assert!(ended, "env 3 tilted past the limit");
}

#[test]
fn episode_infos_are_the_probes_fields() {
    // Robust-v0 draws a mass and delays per episode; 11 envs leave the last block part empty.
    let (_, c) = quadgym_env_core::options::resolve("robust", &serde_json::Map::new()).unwrap();
    let batch = BatchConfig {
        threads: Some(2),
        max_simd: None,
    };
    let mut v =
        VecQuadEnv::new(&c, Arc::new(NoExperts), 11, batch, AutoresetMode::NextStep).unwrap();
    assert!(
        v.episode_infos().iter().all(Option::is_none),
        "no env is reset yet"
    );
    v.reset(Some(4), None).unwrap();
    let infos = v.episode_infos();
    assert_eq!(infos.len(), 11);
    for (i, info) in infos.iter().enumerate() {
        let p = v.probe(i).unwrap();
        let info = info.unwrap();
        assert_eq!(info.episode_seed, p.episode_seed);
        assert_eq!(info.plant_mass_kg, p.plant_mass_kg);
        assert_eq!(info.action_delay_steps, p.action_delay_steps);
        assert_eq!(info.observation_delay_steps, p.observation_delay_steps);
    }
    let masses: std::collections::BTreeSet<u64> = infos
        .iter()
        .map(|e| e.unwrap().plant_mass_kg.to_bits())
        .collect();
    assert!(masses.len() > 1, "the envs draw their own vehicles");
}
