//! The env hosts the paper's experts through env-core's `ExpertSource`: a zero residual is AF-PD-SMC itself,
//! which tracks the paper's arc; an expert registered at the start follows the episode exactly like the
//! residual's base; the `gains` mode runs PD-SMC; and `expert_action` in that mode needs an expert with PD-SMC
//! gains.
// Test code: panics are the failure signal.
#![allow(clippy::unwrap_used)]

use std::sync::Arc;

use quadgym_baselines::PaperExperts;
use quadgym_env_core::{ActionMode, EnvConfig, Error, QuadEnv, Scenario};

fn config(mode: ActionMode) -> EnvConfig {
    let mut c = EnvConfig::new(Scenario {
        control_decimation: 10,
        ..Scenario::paper_a()
    });
    c.action_mode = mode;
    c
}

#[test]
fn a_zero_residual_is_af_pd_smc_and_tracks_the_paper_arc() {
    let mut env = QuadEnv::new(config(ActionMode::Residual), Arc::new(PaperExperts)).unwrap();
    env.reset(Some(0)).unwrap();
    let zero = |env: &mut QuadEnv| {
        env.expert_action("af-pd-smc")
            .unwrap()
            .iter()
            .all(|a| a.abs() < 1e-12)
    };
    assert!(zero(&mut env));
    let mut last = None;
    for _ in 0..600 {
        let r = env.step(&[0.0; 4]).unwrap();
        assert!(!r.terminated, "{:?}", r.reason);
        last = Some(r);
    }
    let obs = last.unwrap().observation;
    let e = (obs[0] * obs[0] + obs[1] * obs[1] + obs[2] * obs[2]).sqrt();
    assert!(e < 0.05, "AF-PD-SMC alone tracks: |e| = {e}");
    assert!(zero(&mut env), "the registered expert followed the episode");
    assert!(env.internals().is_some());
}

#[test]
fn the_gains_mode_runs_pd_smc_and_needs_pd_smc_experts() {
    let mut env = QuadEnv::new(config(ActionMode::Gains), Arc::new(PaperExperts)).unwrap();
    env.reset(Some(0)).unwrap();
    for _ in 0..300 {
        let r = env.step(&[0.0; 12]).unwrap();
        assert!(!r.terminated, "{:?}", r.reason);
    }
    assert_eq!(env.expert_action("a-pd-smc").unwrap().len(), 12);
    let e = env.expert_action("pid").unwrap_err();
    assert!(matches!(e, Error::InvalidMode { .. }), "{e:?}");
    let e = env.expert_action("lqr").unwrap_err();
    assert!(e.to_string().contains("af-pd-smc"), "{e}");
}
