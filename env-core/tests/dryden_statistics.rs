//! Dryden turbulence statistics. The shaping filters of MIL-F-8785C give each gust component a variance σ²
//! and a known autocorrelation: ρ_u(τ) = e^{−τ/T} (first order) and ρ_{v,w}(τ) = (1 − τ/(2T)) e^{−τ/T}
//! (second order), T = L / V. Over a long run (≥ 4000 T) the sample variance and the lag at which the sample
//! autocorrelation first falls below 1/e must both be within 10 % of these.

// Test code: panics are the failure signal, exact float equality is the determinism check.
#![allow(
    clippy::unwrap_used,
    clippy::float_cmp,
    clippy::cast_possible_truncation,
    clippy::cast_sign_loss
)]

use quadgym_env_core::DrydenConfig;
use quadgym_env_core::wind::DrydenTurbulence;

fn theory_rho(axis: usize, tau: f64, t: f64) -> f64 {
    if axis == 0 {
        (-tau / t).exp()
    } else {
        (1.0 - tau / (2.0 * t)) * (-tau / t).exp()
    }
}

#[test]
fn variance_and_correlation_time_match_the_specification() {
    let config = DrydenConfig {
        altitude_m: 10.0,
        wind_speed_at_6m_mps: 10.0,
        airspeed_mps: 20.0,
        ..DrydenConfig::default()
    };
    let sigma = config.intensities_mps();
    let t_c = config.time_constants_secs();
    let dt = 0.02;
    let n = 600_000; // 12 000 s: > 4000 T for the slowest axis (T_u ≈ 2.5 s)
    let mut d = DrydenTurbulence::new(config, 42);
    let mut samples = [
        Vec::with_capacity(n),
        Vec::with_capacity(n),
        Vec::with_capacity(n),
    ];
    for _ in 0..n {
        let v = d.gust_velocity_mps();
        for a in 0..3 {
            samples[a].push(v[a]);
        }
        d.advance(dt);
    }
    for axis in 0..3 {
        let x = &samples[axis];
        let mean = x.iter().sum::<f64>() / n as f64;
        let var = x.iter().map(|v| (v - mean).powi(2)).sum::<f64>() / (n - 1) as f64;
        let expected = sigma[axis] * sigma[axis];
        assert!(
            (var / expected - 1.0).abs() < 0.1,
            "axis {axis}: variance {var} vs {expected}"
        );

        // Lag of the first 1/e crossing, measured and predicted.
        let target = (-1.0_f64).exp();
        let rho = |lag: usize| {
            let m = n - lag;
            x[..m]
                .iter()
                .zip(&x[lag..])
                .map(|(a, b)| (a - mean) * (b - mean))
                .sum::<f64>()
                / (m as f64 * var)
        };
        let measured = (1..n / 10).find(|&lag| rho(lag) < target).unwrap() as f64 * dt;
        let mut predicted = 0.0;
        while theory_rho(axis, predicted, t_c[axis]) >= target {
            predicted += dt / 10.0;
        }
        assert!(
            (measured / predicted - 1.0).abs() < 0.1,
            "axis {axis}: 1/e lag {measured} s vs {predicted} s"
        );
    }
}

#[test]
fn intensities_and_scale_lengths_follow_the_low_altitude_formulas() {
    // h = 100 ft = 30.48 m: L_w = 100 ft, L_u = 100 / (0.177 + 0.0823)^1.2 ft, σ_w = 0.1 W20.
    let c = DrydenConfig {
        altitude_m: 30.48,
        wind_speed_at_6m_mps: 15.0,
        ..DrydenConfig::default()
    };
    let l = c.scale_lengths_m();
    let s = c.intensities_mps();
    let base: f64 = 0.177 + 0.000_823 * 100.0;
    assert!((l[2] - 30.48).abs() < 1e-9);
    assert!((l[0] - 30.48 / base.powf(1.2)).abs() < 1e-9);
    assert!((s[2] - 1.5).abs() < 1e-12);
    assert!((s[0] - 1.5 / base.powf(0.4)).abs() < 1e-12);
}
