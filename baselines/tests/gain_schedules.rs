//! The gain laws. A-PD-SMC switches k_p, k_d among exactly three values a, b, c (Eq. 18-19). AF-PD-SMC
//! interpolates between the same singletons with a partition of unity, so its gains stay within [S, B] and,
//! because e, ė and s are continuous in time, change continuously: at 1 kHz no step may jump by more than a
//! small part of B − S, while the hard switch jumps by at least B − M.
// Test code: panics are the failure signal; exact float equality is intended (gains are set, not computed).
#![allow(clippy::unwrap_used, clippy::float_cmp)]

use quadgym_baselines::controllers::Channel;
use quadgym_baselines::{ControllerConfig, run::run_episode};
use quadgym_env_core::Scenario;

fn gains(name: &str) -> (quadgym_baselines::run::Trace, ControllerConfig) {
    let config = ControllerConfig::by_name(name, 0.2).unwrap();
    (
        run_episode(&Scenario::paper_b(), &config, 0).unwrap(),
        config,
    )
}

fn levels(config: &ControllerConfig, c: Channel) -> ([f64; 3], [f64; 3]) {
    let (ControllerConfig::APdSmc(p) | ControllerConfig::AfPdSmc(p)) = config else {
        unreachable!()
    };
    let g = p.gains.channel(c);
    (p.levels(g.kp), p.levels(g.kd))
}

#[test]
fn hard_switching_takes_only_three_values() {
    let (trace, config) = gains("a-pd-smc");
    for c in Channel::ALL {
        let (kp_levels, kd_levels) = levels(&config, c);
        let mut seen = [[false; 3]; 2];
        for i in &trace.internals {
            let ch = i.channels[c as usize];
            let kp = kp_levels.iter().position(|&v| v == ch.kp);
            let kd = kd_levels.iter().position(|&v| v == ch.kd);
            assert!(
                kp.is_some() && kd.is_some(),
                "{c:?}: k_p {} / k_d {} not in {kp_levels:?} / {kd_levels:?}",
                ch.kp,
                ch.kd
            );
            seen[0][kp.unwrap()] = true;
            seen[1][kd.unwrap()] = true;
        }
        // The schedule really switches: at least two levels of k_p are used on every channel.
        assert!(
            seen[0].iter().filter(|&&s| s).count() >= 2,
            "{c:?}: {seen:?}"
        );
    }
}

#[test]
fn fuzzy_gains_stay_in_range_and_change_continuously() {
    let (trace, config) = gains("af-pd-smc");
    let (hard, _) = gains("a-pd-smc");
    for c in [Channel::X, Channel::Y, Channel::Z] {
        let (kp_levels, kd_levels) = levels(&config, c);
        let k = c as usize;
        let mut max_jump: f64 = 0.0;
        for w in trace.internals.windows(2) {
            let (a, b) = (w[0].channels[k], w[1].channels[k]);
            assert!(
                b.kp >= kp_levels[0] - 1e-9 && b.kp <= kp_levels[2] + 1e-9,
                "{c:?}: k_p {}",
                b.kp
            );
            assert!(
                b.kd >= kd_levels[0] - 1e-9 && b.kd <= kd_levels[2] + 1e-9,
                "{c:?}: k_d {}",
                b.kd
            );
            max_jump = max_jump.max((b.kp - a.kp).abs() / (kp_levels[2] - kp_levels[0]));
        }
        let hard_jump = hard
            .internals
            .windows(2)
            .map(|w| {
                (w[1].channels[k].kp - w[0].channels[k].kp).abs() / (kp_levels[2] - kp_levels[0])
            })
            .fold(0.0, f64::max);
        assert!(
            hard_jump >= 0.5 - 1e-9,
            "{c:?}: the hard switch should jump by B − M at least ({hard_jump})"
        );
        assert!(
            max_jump < 0.15,
            "{c:?}: fuzzy k_p jumped by {max_jump} of its range in one step"
        );
    }
}
