//! Action and observation delays: an impulse in the action reaches the plant exactly k control steps later, an
//! observation shows the env exactly k control steps late, for every k in 0..=5, in the scalar env and in the
//! batch; drawn delays stay in their range, are reproducible per seed, differ between envs, and batch env i
//! equals the scalar env seeded `seed + i`; bad delays are named errors at construction.
// Test code: panics are the failure signal; exact float equality is the point.
#![allow(clippy::unwrap_used, clippy::float_cmp)]

mod common;

use std::sync::Arc;

use quadgym_env_core::{DelaySteps, EnvConfig, Error, NoExperts, QuadEnv, Scenario, options};

fn config(action: DelaySteps, observation: DelaySteps) -> EnvConfig {
    let mut c = EnvConfig::new(Scenario {
        duration_secs: 1.0,
        control_decimation: 10,
        ..Scenario::hover()
    });
    c.start_at_reference = true;
    c.randomisation.start_position_spread_m = 0.05;
    c.delays.action_steps = action;
    c.delays.observation_steps = observation;
    c
}

fn env(c: EnvConfig) -> QuadEnv {
    QuadEnv::new(c, Arc::new(NoExperts)).unwrap()
}

/// A thrust impulse at step 5, then the neutral action.
fn impulse(step: usize) -> [f64; 4] {
    if step == 5 {
        [0.5, 0.0, 0.0, 0.0]
    } else {
        [0.0; 4]
    }
}

#[test]
fn an_action_impulse_reaches_the_plant_exactly_k_steps_later() {
    for k in 0..=5 {
        let mut e = env(config(DelaySteps::Fixed(k), DelaySteps::Fixed(0)));
        e.reset(Some(3)).unwrap();
        let thrust: Vec<f64> = (0..20)
            .map(|step| {
                e.step(&impulse(step)).unwrap();
                e.probe().unwrap().last_input.thrust_n
            })
            .collect();
        let hover = thrust[0];
        let arrived: Vec<usize> = (0..20).filter(|&s| thrust[s] != hover).collect();
        assert_eq!(arrived, vec![5 + k as usize], "k = {k}: {thrust:?}");
        assert_eq!(e.probe().unwrap().action_delay_steps, k as usize);
    }
}

#[test]
fn a_delayed_action_is_the_undelayed_env_fed_the_shifted_actions() {
    let actions: Vec<[f64; 4]> = (0..40_i32)
        .map(|s| {
            let x = f64::from(s);
            [0.1 * (0.3 * x).sin(), 0.05 * (0.2 * x).cos(), -0.04, 0.02]
        })
        .collect();
    for k in [1_u32, 3] {
        let mut delayed = env(config(DelaySteps::Fixed(k), DelaySteps::Fixed(0)));
        let mut plain = env(config(DelaySteps::Fixed(0), DelaySteps::Fixed(0)));
        delayed.reset(Some(9)).unwrap();
        plain.reset(Some(9)).unwrap();
        for (s, a) in actions.iter().enumerate() {
            delayed.step(a).unwrap();
            let k = k as usize;
            let shifted = if s >= k { actions[s - k] } else { [0.0; 4] };
            plain.step(&shifted).unwrap();
            assert_eq!(delayed.state(), plain.state(), "k = {k}, step {s}");
        }
    }
}

#[test]
fn an_observation_is_exactly_k_steps_old() {
    let actions: Vec<[f64; 4]> = (0..30).map(impulse).collect();
    let mut plain = env(config(DelaySteps::Fixed(0), DelaySteps::Fixed(0)));
    let mut reference = vec![plain.reset(Some(4)).unwrap()];
    for a in &actions {
        reference.push(plain.step(a).unwrap().observation);
    }
    for k in 0..=5_u32 {
        let mut e = env(config(DelaySteps::Fixed(0), DelaySteps::Fixed(k)));
        let k = k as usize;
        let mut seen = vec![e.reset(Some(4)).unwrap()];
        for a in &actions {
            seen.push(e.step(a).unwrap().observation);
        }
        for (t, obs) in seen.iter().enumerate() {
            // The first k observations repeat the reset observation.
            assert_eq!(obs, &reference[t.saturating_sub(k)], "k = {k}, step {t}");
        }
        assert_eq!(e.probe().unwrap().observation_delay_steps, k);
        assert_eq!(e.state(), plain.state(), "the plant itself is not delayed");
    }
}

#[test]
fn the_batch_delays_like_the_scalar_env_and_draws_per_env() {
    let c = config(DelaySteps::Range([0, 3]), DelaySteps::Range([0, 4]));
    let n = 24;
    let (mut v, mut scalars) = common::batch_and_scalars(&c, n, 11);
    // Reseeding with the same seed starts the same episodes (the scalar envs stay in step).
    let first = v.reset(Some(11), None).unwrap();
    let drawn: Vec<(usize, usize)> = (0..n)
        .map(|i| {
            let p = v.probe(i).unwrap();
            let q = scalars[i].probe().unwrap();
            assert_eq!(
                (p.action_delay_steps, p.observation_delay_steps),
                (q.action_delay_steps, q.observation_delay_steps)
            );
            (p.action_delay_steps, p.observation_delay_steps)
        })
        .collect();
    assert!(drawn.iter().all(|&(a, b)| a <= 3 && b <= 4), "{drawn:?}");
    let kinds: std::collections::BTreeSet<_> = drawn.iter().collect();
    assert!(
        kinds.len() > 4,
        "the envs of a batch draw different delays: {drawn:?}"
    );
    // The same seed draws the same delays.
    let again = v.reset(Some(11), None).unwrap();
    assert_eq!(again.observations, first.observations);
    let redrawn: Vec<(usize, usize)> = (0..n)
        .map(|i| {
            let p = v.probe(i).unwrap();
            (p.action_delay_steps, p.observation_delay_steps)
        })
        .collect();
    assert_eq!(redrawn, drawn);
    common::step_in_lockstep(&mut v, &mut scalars, 40, |step| {
        (0..n).flat_map(|i| impulse((step + i) % 20)).collect()
    });
}

#[test]
fn bad_delays_are_named_errors_at_construction() {
    let bad = |c: EnvConfig| QuadEnv::new(c, Arc::new(NoExperts)).unwrap_err();
    let e = bad(config(DelaySteps::Range([3, 1]), DelaySteps::Fixed(0)));
    assert!(
        matches!(&e, Error::InvalidConfig { field, .. } if field == "delays.action_steps"),
        "{e}"
    );
    // 1 s at 100 Hz is 100 control steps: a delay of 100 is not shorter than the episode.
    let e = bad(config(DelaySteps::Fixed(0), DelaySteps::Fixed(100)));
    assert!(
        matches!(&e, Error::InvalidConfig { field, reason } if field == "delays.observation_steps" && reason.contains("episode")),
        "{e}"
    );
    assert!(
        QuadEnv::new(
            config(DelaySteps::Fixed(99), DelaySteps::Fixed(0)),
            Arc::new(NoExperts)
        )
        .is_ok()
    );
    // Through the options every user sets: the key is named.
    for (given, key) in [
        (r#"{"action_delay_steps": -1}"#, "action_delay_steps"),
        (
            r#"{"observation_delay_steps": [4, 2]}"#,
            "observation_delay_steps",
        ),
        (r#"{"action_delay_steps": 1.5}"#, "action_delay_steps"),
        (
            r#"{"observation_delay_steps": 100000}"#,
            "observation_delay_steps",
        ),
    ] {
        let map = serde_json::from_str(given).unwrap();
        let e = options::resolve("hover", &map).unwrap_err();
        assert!(e.to_string().contains(key), "{given}: {e}");
    }
}

/// An expert that writes down every state it is shown and commands hover.
#[derive(Clone, Debug)]
struct Witness(Arc<std::sync::Mutex<Vec<quadgym_env_core::State>>>, f64);

impl quadgym_env_core::Expert for Witness {
    fn name(&self) -> &'static str {
        "witness"
    }
    fn reset(&mut self) {}
    fn control(
        &mut self,
        _t_secs: f64,
        state: &quadgym_env_core::State,
        _reference: &quadgym_env_core::RefSample,
    ) -> quadgym_env_core::Result<quadgym_env_core::PlantInput> {
        self.0.lock().unwrap().push(*state);
        Ok(quadgym_env_core::PlantInput::hover(self.1))
    }
    fn internals(&self) -> quadgym_env_core::expert::Internals {
        quadgym_env_core::expert::Internals::default()
    }
    fn clone_box(&self) -> Box<dyn quadgym_env_core::Expert> {
        Box::new(self.clone())
    }
}

#[derive(Debug)]
struct WitnessSource(Witness);

impl quadgym_env_core::ExpertSource for WitnessSource {
    fn names(&self) -> Vec<String> {
        vec!["witness".into()]
    }
    fn build(
        &self,
        _role: quadgym_env_core::ExpertRole<'_>,
        _nominal: &quadgym_env_core::QuadrotorParams,
        _settings: &quadgym_env_core::ExpertSettings,
    ) -> quadgym_env_core::Result<Box<dyn quadgym_env_core::Expert>> {
        Ok(Box::new(self.0.clone()))
    }
}

#[test]
fn the_hosted_expert_sees_the_delayed_observation() {
    for k in [0_u32, 2, 4] {
        let mut c = config(DelaySteps::Fixed(0), DelaySteps::Fixed(k));
        let k = k as usize;
        c.action_mode = quadgym_env_core::ActionMode::Residual;
        let seen = Arc::new(std::sync::Mutex::new(Vec::new()));
        let hover = c.scenario.params.hover_thrust_n();
        let mut e = QuadEnv::new(
            c,
            Arc::new(WitnessSource(Witness(Arc::clone(&seen), hover))),
        )
        .unwrap();
        e.reset(Some(2)).unwrap();
        let mut truth = vec![e.state().unwrap()];
        for s in 0..15 {
            e.step(&impulse(s)).unwrap();
            truth.push(e.state().unwrap());
        }
        let shown = seen.lock().unwrap().clone();
        assert_eq!(shown.len(), 15);
        for (s, state) in shown.iter().enumerate() {
            assert_eq!(state, &truth[s.saturating_sub(k)], "k = {k}, step {s}");
        }
    }
}

#[test]
fn the_hosted_expert_sees_the_measured_state() {
    let mut c = config(DelaySteps::Fixed(0), DelaySteps::Fixed(0));
    c.action_mode = quadgym_env_core::ActionMode::Residual;
    c.sensor.position_bias_std_m = 0.05;
    let seen = Arc::new(std::sync::Mutex::new(Vec::new()));
    let hover = c.scenario.params.hover_thrust_n();
    let mut e = QuadEnv::new(
        c,
        Arc::new(WitnessSource(Witness(Arc::clone(&seen), hover))),
    )
    .unwrap();
    e.reset(Some(6)).unwrap();
    let mut truth = vec![e.state().unwrap()];
    for s in 0..10 {
        e.step(&impulse(s)).unwrap();
        truth.push(e.state().unwrap());
    }
    let shown = seen.lock().unwrap().clone();
    let offset = |s: usize| shown[s].position_in_world_m[0] - truth[s].position_in_world_m[0];
    assert!(
        offset(0).abs() > 1e-6,
        "the expert is shown the biased position"
    );
    for s in 0..10 {
        assert!(
            (offset(s) - offset(0)).abs() < 1e-12,
            "the same bias at step {s}"
        );
        assert_eq!(
            shown[s].velocity_in_world_mps,
            truth[s].velocity_in_world_mps
        );
    }
}
