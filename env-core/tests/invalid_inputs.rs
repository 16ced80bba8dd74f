//! Bad input never panics: every invalid state, command, batch or parameter comes back as a typed error that
//! names what was wrong, and the simulator state is left as it was.

// Test code: panics are the failure signal, exact float equality is the determinism check.
#![allow(
    clippy::unwrap_used,
    clippy::float_cmp,
    clippy::cast_possible_truncation,
    clippy::cast_sign_loss
)]

use quadgym_env_core::{
    BatchConfig, BatchSimulator, Command, Error, PlantInput, QuadrotorParams, Scenario, Simulator,
    State,
};

#[test]
fn non_finite_commands_and_states_are_rejected() {
    let mut sim = Simulator::new(&Scenario::hover()).unwrap();
    let before = *sim.state();
    let bad = Command::Virtual(PlantInput {
        thrust_n: 10.0,
        angular_accel_radps2: [0.0, f64::NAN, 0.0],
    });
    match sim.step(&bad).unwrap_err() {
        Error::NonFinite {
            what, component, ..
        } => assert_eq!((what, component), ("command", 2)),
        other => panic!("{other:?}"),
    }
    assert_eq!(*sim.state(), before);
    assert_eq!(sim.physics_step_index(), 0);

    let mut s = State::default();
    s.velocity_in_world_mps[1] = f64::INFINITY;
    assert!(matches!(
        sim.set_state(s).unwrap_err(),
        Error::NonFinite {
            what: "state",
            component: 7,
            ..
        }
    ));

    // A state at the edge of f64 overflows in one step: reported, not stored.
    let edge = State {
        position_in_world_m: [f64::MAX, 0.0, 0.0],
        velocity_in_world_mps: [f64::MAX, 0.0, 0.0],
        ..State::default()
    };
    sim.set_state(edge).unwrap();
    let err = sim
        .step(&Command::Virtual(PlantInput::hover(14.7)))
        .unwrap_err();
    assert!(
        matches!(
            err,
            Error::NonFinite {
                what: "state",
                component: 0,
                ..
            }
        ),
        "{err:?}"
    );
    assert_eq!(*sim.state(), edge);
    assert!(sim.state().is_finite());
}

#[test]
fn rotor_commands_need_the_full_model() {
    let mut sim = Simulator::new(&Scenario::hover()).unwrap();
    let e = sim
        .step(&Command::RotorSpeeds {
            rotor_speeds_radps: [600.0; 4],
        })
        .unwrap_err();
    assert!(
        matches!(
            e,
            Error::UnsupportedCommand {
                model: "reduced",
                ..
            }
        ),
        "{e}"
    );
}

#[test]
fn batch_errors_name_the_problem() {
    let mut b = BatchSimulator::new(
        &Scenario::hover(),
        3,
        0,
        BatchConfig {
            threads: Some(1),
            ..BatchConfig::default()
        },
    )
    .unwrap();
    let e = b.step(&[PlantInput::default(); 2]).unwrap_err();
    assert!(
        matches!(
            e,
            Error::BatchSize {
                expected: 3,
                got: 2,
                ..
            }
        ),
        "{e}"
    );
    let mut inputs = [PlantInput::hover(14.7); 3];
    inputs[1].thrust_n = f64::NAN;
    let e = b.step(&inputs).unwrap_err();
    assert!(e.to_string().contains("inputs[1]"), "{e}");
    let mut params = vec![QuadrotorParams::paper(); 4];
    params[2].mass_kg = 0.0;
    let e = BatchSimulator::with_params(&Scenario::hover(), &params, 0, BatchConfig::default())
        .unwrap_err();
    assert!(
        matches!(e, Error::InvalidParameter { ref field, .. } if field == "env[2].params.mass_kg"),
        "{e}"
    );
    let mut out = vec![0.0; 5];
    assert!(matches!(
        b.write_states(&mut out).unwrap_err(),
        Error::BatchSize { expected: 36, .. }
    ));
}

#[test]
fn one_thread_convention_caps_threads_by_batch_size_and_rejects_zero() {
    use quadgym_env_core::{MIN_ENVS_PER_THREAD, resolve_threads};
    let env_batch = |t, n| resolve_threads(t, n, MIN_ENVS_PER_THREAD);
    assert_eq!(env_batch(Some(8), 20).unwrap(), 2);
    assert_eq!(env_batch(Some(8), 1).unwrap(), 1);
    assert_eq!(env_batch(Some(3), 1000).unwrap(), 3);
    let e = env_batch(Some(0), 64).unwrap_err();
    assert!(
        matches!(e, Error::InvalidConfig { ref field, .. } if field == "threads"),
        "{e}"
    );
    // The physics batch follows the same convention, with its own floor of work: 40 envs take 2 threads of 2.
    for (n, threads) in [(9, 1), (40, 2)] {
        let config = BatchConfig {
            threads: Some(2),
            ..BatchConfig::default()
        };
        let batch = BatchSimulator::new(&Scenario::hover(), n, 0, config).unwrap();
        assert_eq!(batch.threads(), threads, "{n} envs");
    }
}
