//! The experts over lanes equal the scalar experts to the last bit, at every SIMD level this CPU has: every
//! role the env asks for (the residual base, the gains law, each named controller), with and without the
//! yaw-aware tilt, eight lanes flying three vehicles and their perturbations, random masks, time steps that
//! repeat or go back, gains set per lane, resets and new vehicles mid-run, and inputs that fail (non-finite
//! states, references and times, and states whose command overflows) with the scalar expert's own error.
// Test code: panics are the failure signal.
#![allow(clippy::unwrap_used)]

use quadgym_baselines::PaperExperts;
use quadgym_baselines::controllers::CONTROLLER_NAMES;
use quadgym_env_core::expert::{LaneInputs, MAX_EXPERT_LANES};
use quadgym_env_core::simd::SimdLevel;
use quadgym_env_core::{
    Expert, ExpertRole, ExpertSettings, ExpertSource, PlantInput, QuadrotorParams, RefSample,
    Result, State,
};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

const W: usize = MAX_EXPERT_LANES;

/// A vehicle per lane: the three presets, then perturbed copies.
fn vehicle(l: usize) -> QuadrotorParams {
    let base = [
        QuadrotorParams::paper(),
        QuadrotorParams::os4(),
        QuadrotorParams::crazyflie(),
    ][l % 3]
        .clone();
    let scale = 1.0 + 0.07 * l as f64;
    let mut p = base.clone().with_mass(base.mass_kg * scale);
    for k in &mut p.translational_drag_n_s_per_m {
        *k *= 2.0 - scale;
    }
    p
}

fn random_state(rng: &mut ChaCha8Rng, wild: bool) -> State {
    let spread = if wild { 3.0 } else { 0.3 };
    let mut v = |s: f64| rng.random_range(-s..s) * spread;
    State {
        position_in_world_m: [v(1.0), v(1.0), 2.0 + v(1.0)],
        attitude_rad: [v(0.5), v(0.5), v(3.0)],
        velocity_in_world_mps: [v(2.0), v(2.0), v(2.0)],
        attitude_rate_radps: [v(3.0), v(3.0), v(3.0)],
        rotor_speeds_radps: [0.0; 4],
    }
}

fn random_reference(rng: &mut ChaCha8Rng) -> RefSample {
    let mut v = |s: f64| rng.random_range(-s..s);
    RefSample {
        position_in_world_m: [v(1.0), v(1.0), 2.0 + v(1.0)],
        velocity_in_world_mps: [v(1.0), v(1.0), v(1.0)],
        acceleration_in_world_mps2: [v(2.0), v(2.0), v(2.0)],
        yaw_rad: v(3.5),
        yaw_rate_radps: v(1.0),
        yaw_accel_radps2: v(1.0),
    }
}

/// The bits of a result: a plant input's components, or the error.
fn bits(r: &Result<PlantInput>) -> String {
    match r {
        Ok(u) => format!("{:x?}", u.to_array().map(f64::to_bits)),
        Err(e) => format!("error: {e:?}"),
    }
}

fn roles() -> Vec<ExpertRole<'static>> {
    let mut roles = vec![ExpertRole::ResidualBase, ExpertRole::GainsLaw];
    roles.extend(CONTROLLER_NAMES.iter().map(|n| ExpertRole::Named(n)));
    roles
}

/// Flies `lanes` lanes of `role` next to one scalar expert per lane for `steps` calls and asserts equal bits.
fn compare(
    role: ExpertRole<'_>,
    settings: &ExpertSettings,
    lanes: usize,
    simd: SimdLevel,
    seed: u64,
) {
    let source = PaperExperts;
    let first = vehicle(0);
    let mut batched = source
        .build_lanes(role, &first, settings, lanes)
        .unwrap()
        .unwrap();
    assert_eq!(batched.lanes(), lanes);
    let mut scalar: Vec<Box<dyn Expert>> = (0..lanes)
        .map(|l| source.build(role, &vehicle(l), settings).unwrap())
        .collect();
    for l in 0..lanes {
        batched.set_lane(l, &vehicle(l)).unwrap();
    }
    let gains = batched.middle_gains();
    assert_eq!(gains, scalar[0].middle_gains());
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let mut t = [0.0; W];
    let (mut failures, mut successes) = (0, 0);
    for step in 0..600 {
        let mut active = [false; W];
        let mut states = [State::default(); W];
        let mut references = [RefSample::default(); W];
        for l in 0..lanes {
            active[l] = rng.random_bool(0.85);
            // Mostly forward in time; sometimes the same time (dt = 0) or back (dt clamped to 0).
            t[l] += match rng.random_range(0..20) {
                0 => 0.0,
                1 => -0.01,
                _ => 0.01,
            };
            states[l] = random_state(&mut rng, step % 50 == 7);
            references[l] = random_reference(&mut rng);
            match rng.random_range(0..200) {
                0 => states[l].attitude_rate_radps[1] = f64::NAN,
                1 => references[l].yaw_accel_radps2 = f64::INFINITY,
                2 => states[l].velocity_in_world_mps[2] = 1e308,
                _ => {}
            }
        }
        let mut times = t;
        if step == 300 {
            times[lanes - 1] = f64::NAN;
        }
        if rng.random_range(0..40) == 0 {
            let l = rng.random_range(0..lanes);
            batched.reset_lane(l);
            scalar[l].reset();
        }
        if rng.random_range(0..60) == 0 {
            let l = rng.random_range(0..lanes);
            let p = vehicle(rng.random_range(0..W));
            batched.set_lane(l, &p).unwrap();
            scalar[l] = source.build(role, &p, settings).unwrap();
        }
        if let Some((kp_m, kd_m)) = gains
            && role == ExpertRole::GainsLaw
        {
            for l in 0..lanes {
                let kp = kp_m.map(|k| k * rng.random_range(0.5..1.5));
                let kd = kd_m.map(|k| k * rng.random_range(0.5..1.5));
                batched.set_gains(l, kp, kd).unwrap();
                scalar[l].set_gains(kp, kd).unwrap();
            }
        }
        let inputs = LaneInputs {
            active: &active[..lanes],
            t_secs: &times[..lanes],
            states: &states[..lanes],
            references: &references[..lanes],
        };
        let mut out: Vec<Result<PlantInput>> = (0..lanes)
            .map(|_| Err(quadgym_env_core::Error::NotReset))
            .collect();
        batched.control(simd, &inputs, &mut out);
        for l in 0..lanes {
            if !active[l] {
                assert!(
                    matches!(out[l], Err(quadgym_env_core::Error::NotReset)),
                    "an inactive lane is left as it was"
                );
                continue;
            }
            let expected = scalar[l].control(times[l], &states[l], &references[l]);
            assert_eq!(
                bits(&out[l]),
                bits(&expected),
                "{role:?}, {settings:?}, {simd:?}, {lanes} lanes, step {step}, lane {l}"
            );
            assert_eq!(
                format!("{:?}", batched.internals(l)),
                format!("{:?}", scalar[l].internals()),
                "internals: {role:?}, {simd:?}, step {step}, lane {l}"
            );
            if expected.is_ok() {
                successes += 1;
            } else {
                failures += 1;
            }
        }
    }
    assert!(successes > 400 * lanes, "{successes} successful calls");
    assert!(
        failures > 3,
        "the failing inputs were exercised: {failures}"
    );
}

#[test]
fn every_lane_expert_equals_its_scalar_expert_at_every_simd_level() {
    let levels = SimdLevel::available();
    for simd in &levels {
        for (k, role) in roles().into_iter().enumerate() {
            for yaw_aware_tilt in [false, true] {
                let settings = ExpertSettings {
                    gain_spread: if yaw_aware_tilt { 0.2 } else { 0.02 },
                    yaw_aware_tilt,
                };
                for lanes in [1, 3, W] {
                    compare(role, &settings, lanes, *simd, k as u64 * 31 + lanes as u64);
                }
            }
        }
    }
}

#[test]
fn a_bad_vehicle_is_refused_and_leaves_the_lane_as_it_was() {
    let mut e = PaperExperts
        .build_lanes(
            ExpertRole::ResidualBase,
            &vehicle(0),
            &ExpertSettings::default(),
            W,
        )
        .unwrap()
        .unwrap();
    let mut bad = vehicle(0);
    bad.mass_kg = -1.0;
    let err = e.set_lane(2, &bad).unwrap_err();
    assert!(err.to_string().contains("mass_kg"), "{err}");
    let mut scalar = PaperExperts
        .build(
            ExpertRole::ResidualBase,
            &vehicle(0),
            &ExpertSettings::default(),
        )
        .unwrap();
    let state = State {
        position_in_world_m: [0.1, 0.0, 1.9],
        ..State::default()
    };
    let reference = RefSample {
        position_in_world_m: [0.0, 0.0, 2.0],
        ..RefSample::default()
    };
    let mut active = [false; W];
    active[2] = true;
    let mut out: Vec<Result<PlantInput>> = (0..W)
        .map(|_| Err(quadgym_env_core::Error::NotReset))
        .collect();
    e.control(
        SimdLevel::detect(),
        &LaneInputs {
            active: &active,
            t_secs: &[0.0; W],
            states: &[state; W],
            references: &[reference; W],
        },
        &mut out,
    );
    assert_eq!(
        bits(&out[2]),
        bits(&scalar.control(0.0, &state, &reference))
    );
    let e = e.set_gains(0, [1.0; 6], [1.0; 6]).unwrap_err();
    assert!(e.to_string().contains("not set from outside"), "{e}");
}

/// The paper experts without their lane form: the env hosts one scalar expert per lane ([`ScalarLanes`]), as
/// it did before the lane form existed.
#[derive(Debug)]
struct ScalarOnly;

impl ExpertSource for ScalarOnly {
    fn names(&self) -> Vec<String> {
        PaperExperts.names()
    }
    fn build(
        &self,
        role: ExpertRole<'_>,
        nominal: &QuadrotorParams,
        settings: &ExpertSettings,
    ) -> Result<Box<dyn Expert>> {
        PaperExperts.build(role, nominal, settings)
    }
}

#[test]
fn an_env_hosting_the_lane_experts_equals_one_hosting_scalar_experts() {
    use std::sync::Arc;

    use quadgym_env_core::{AutoresetMode, BatchConfig, VecOutput, VecQuadEnv, options};
    for preset in ["track", "robust"] {
        for mode in ["residual", "gains", "thrust_accel"] {
            let given = serde_json::json!({ "action_mode": mode, "episode_secs": 1.0 });
            let (_, config) = options::resolve(preset, given.as_object().unwrap()).unwrap();
            let make = |source: Arc<dyn ExpertSource>| {
                let batch = BatchConfig {
                    threads: Some(2),
                    max_simd: None,
                };
                let mut env =
                    VecQuadEnv::new(&config, source, 13, batch, AutoresetMode::NextStep).unwrap();
                env.reset(Some(5), None).unwrap();
                env
            };
            let (mut lanes, mut scalar) =
                (make(Arc::new(PaperExperts)), make(Arc::new(ScalarOnly)));
            let mut rng = ChaCha8Rng::seed_from_u64(9);
            let (mut a, mut b) = (VecOutput::default(), VecOutput::default());
            let n = 13 * config.action_size();
            let mut restarts = 0;
            for step in 0..250 {
                if step % 7 == 3 {
                    let name = ["af-pd-smc", "pid", "smc", "a-pd-smc"][step % 4];
                    let (x, y) = (lanes.expert_actions(name), scalar.expert_actions(name));
                    assert_eq!(
                        format!("{x:?}"),
                        format!("{y:?}"),
                        "{preset}, {mode}, step {step}: expert_actions({name})"
                    );
                }
                let actions: Vec<f64> = (0..n).map(|_| rng.random_range(-0.3..0.3)).collect();
                lanes.step_into(&actions, &mut a).unwrap();
                scalar.step_into(&actions, &mut b).unwrap();
                assert_eq!(
                    a.observations, b.observations,
                    "{preset}, {mode}, step {step}"
                );
                assert_eq!(a.rewards, b.rewards, "{preset}, {mode}, step {step}");
                assert_eq!(a.terminated, b.terminated);
                assert_eq!(a.autoreset, b.autoreset);
                restarts += a.autoreset.iter().filter(|r| **r).count();
            }
            assert!(
                restarts >= 13,
                "{preset}, {mode}: {restarts} episodes restarted"
            );
        }
    }
}
