//! Wind and disturbance forces in the world frame, composable and seeded per environment.
//!
//! A scenario lists any number of [`WindConfig`] components; their forces add. The force is sampled once per
//! physics step and held over it (like the plant input).
//!
//! **Dryden turbulence** follows the MIL-F-8785C / MIL-HDBK-1797 low-altitude forms (altitude h in feet inside
//! the formulas, 10 ft ≤ h ≤ 1000 ft):
//!
//! ```text
//! L_w = h,            L_u = L_v = h / (0.177 + 0.000823 h)^1.2
//! σ_w = 0.1 W20,      σ_u = σ_v = σ_w / (0.177 + 0.000823 h)^0.4
//! H_u(s) = σ_u √(2 T_u) / (1 + T_u s)                    T = L / V
//! H_v(s) = σ_v √T_v (1 + √3 T_v s) / (1 + T_v s)²  (same for w)
//! ```
//!
//! driven by unit-intensity white noise; u is along world x (the mean wind is assumed along +x), v along y,
//! w along z. The filters are discretised **exactly** (matrix exponential and the exact noise covariance), so
//! the variance and correlation are right for any step size, and the filter starts in its stationary
//! distribution. The gust velocity becomes a force by quadratic drag, `F = c |v_g| v_g` with
//! `c = ½ ρ C_d A` ([`DrydenConfig::force_coefficient_n_s2_per_m2`]).

use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, StandardNormal};
use serde::{Deserialize, Serialize};

use crate::error::{Error, Result};

const FEET_PER_METRE: f64 = 1.0 / 0.3048;

/// A force switched on at `start_secs`.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ForceStep {
    /// Time at which the force starts, s.
    pub start_secs: f64,
    /// The force in the world frame, N.
    pub force_in_world_n: [f64; 3],
}

/// Dryden turbulence settings.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct DrydenConfig {
    /// Altitude used for the scale lengths and intensities, m; 3.048 ≤ h ≤ 304.8 (10 to 1000 ft). Default 5.
    pub altitude_m: f64,
    /// Wind speed at 20 ft (6.1 m), W20, m/s; sets the intensities. Default 7.7 (15 kt, "light").
    pub wind_speed_at_6m_mps: f64,
    /// Airspeed V through the turbulence field, m/s (sets T = L/V). Default 5.
    pub airspeed_mps: f64,
    /// Quadratic drag coefficient c = ½ ρ C_d A turning gust velocity into force, N·s²/m². Default 0.07.
    pub force_coefficient_n_s2_per_m2: f64,
}

impl Default for DrydenConfig {
    fn default() -> Self {
        Self {
            altitude_m: 5.0,
            wind_speed_at_6m_mps: 7.7,
            airspeed_mps: 5.0,
            force_coefficient_n_s2_per_m2: 0.07,
        }
    }
}

impl DrydenConfig {
    /// Intensities (σ_u, σ_v, σ_w), m/s.
    pub fn intensities_mps(&self) -> [f64; 3] {
        let h_ft = self.altitude_m * FEET_PER_METRE;
        let sigma_w = 0.1 * self.wind_speed_at_6m_mps;
        let sigma_u = sigma_w / (0.177 + 0.000_823 * h_ft).powf(0.4);
        [sigma_u, sigma_u, sigma_w]
    }

    /// Scale lengths (L_u, L_v, L_w), m.
    pub fn scale_lengths_m(&self) -> [f64; 3] {
        let h_ft = self.altitude_m * FEET_PER_METRE;
        let l_u_ft = h_ft / (0.177 + 0.000_823 * h_ft).powf(1.2);
        [
            l_u_ft / FEET_PER_METRE,
            l_u_ft / FEET_PER_METRE,
            self.altitude_m,
        ]
    }

    /// Filter time constants T = L / V, s.
    pub fn time_constants_secs(&self) -> [f64; 3] {
        self.scale_lengths_m().map(|l| l / self.airspeed_mps)
    }

    fn validate(&self, field: &str) -> Result<()> {
        let checks = [
            ("altitude_m", self.altitude_m, 3.048, 304.8),
            (
                "wind_speed_at_6m_mps",
                self.wind_speed_at_6m_mps,
                0.0,
                f64::MAX,
            ),
            ("airspeed_mps", self.airspeed_mps, 1e-3, f64::MAX),
            (
                "force_coefficient_n_s2_per_m2",
                self.force_coefficient_n_s2_per_m2,
                0.0,
                f64::MAX,
            ),
        ];
        for (name, value, lo, hi) in checks {
            if !(value.is_finite() && value >= lo && value <= hi) {
                return Err(Error::InvalidParameter {
                    field: format!("{field}.{name}"),
                    value,
                    reason: "out of range (altitude 3.048..304.8 m, airspeed > 0, others >= 0)",
                });
            }
        }
        Ok(())
    }
}

/// One wind component.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(tag = "type", rename_all = "kebab-case", deny_unknown_fields)]
pub enum WindConfig {
    /// Persistent steps that add up (the paper's scenario A).
    Steps {
        /// The steps.
        steps: Vec<ForceStep>,
    },
    /// Each step lasts `duration_secs` (the paper's scenario B: 2 s pulses).
    Pulses {
        /// The pulses' starts and forces.
        pulses: Vec<ForceStep>,
        /// Length of every pulse, s.
        duration_secs: f64,
    },
    /// A constant force.
    Constant {
        /// The force, N.
        force_in_world_n: [f64; 3],
    },
    /// `amplitude · sin(2π f t + phase)` per axis.
    Sinusoid {
        /// Amplitude per axis, N.
        amplitude_n: [f64; 3],
        /// Frequency, Hz.
        frequency_hz: f64,
        /// Phase, rad.
        #[serde(default)]
        phase_rad: f64,
    },
    /// Dryden turbulence.
    Dryden(DrydenConfig),
}

impl WindConfig {
    /// The paper's three disturbances: F_z = 2 N at 15 s, F_x = 1.5 N at 25 s, F_y = 2 N at 40 s.
    pub fn paper_forces() -> Vec<ForceStep> {
        vec![
            ForceStep {
                start_secs: 15.0,
                force_in_world_n: [0.0, 0.0, 2.0],
            },
            ForceStep {
                start_secs: 25.0,
                force_in_world_n: [1.5, 0.0, 0.0],
            },
            ForceStep {
                start_secs: 40.0,
                force_in_world_n: [0.0, 2.0, 0.0],
            },
        ]
    }

    /// The paper's disturbances with every force reversed (F_z = −2 N, F_x = −1.5 N, F_y = −2 N): the evidence
    /// run for how much of a result comes from the direction of the wind (the README's reading of Table 1).
    pub fn paper_forces_reversed() -> Vec<ForceStep> {
        let mut forces = Self::paper_forces();
        for f in &mut forces {
            f.force_in_world_n = f.force_in_world_n.map(|v| -v);
        }
        forces
    }

    /// Scenario A's persistent steps.
    pub fn paper_steps() -> Self {
        Self::Steps {
            steps: Self::paper_forces(),
        }
    }

    /// Scenario B's 2 s pulses.
    pub fn paper_pulses() -> Self {
        Self::Pulses {
            pulses: Self::paper_forces(),
            duration_secs: 2.0,
        }
    }

    /// Checks the settings; `field` is the path used in errors (e.g. `wind[1]`).
    ///
    /// # Errors
    /// [`Error::InvalidParameter`] naming the first non-finite or out-of-range value.
    pub fn validate(&self, field: &str) -> Result<()> {
        let finite = |name: &str, v: f64| {
            if v.is_finite() {
                Ok(())
            } else {
                Err(Error::InvalidParameter {
                    field: format!("{field}.{name}"),
                    value: v,
                    reason: "must be finite",
                })
            }
        };
        let check_steps = |steps: &[ForceStep], key: &str| -> Result<()> {
            for (i, s) in steps.iter().enumerate() {
                finite(&format!("{key}[{i}].start_secs"), s.start_secs)?;
                for (a, f) in s.force_in_world_n.iter().enumerate() {
                    finite(&format!("{key}[{i}].force_in_world_n[{a}]"), *f)?;
                }
            }
            Ok(())
        };
        match self {
            Self::Steps { steps } => check_steps(steps, "steps"),
            Self::Pulses {
                pulses,
                duration_secs,
            } => {
                check_steps(pulses, "pulses")?;
                if !(duration_secs.is_finite() && *duration_secs > 0.0) {
                    return Err(Error::InvalidParameter {
                        field: format!("{field}.duration_secs"),
                        value: *duration_secs,
                        reason: "must be finite and > 0",
                    });
                }
                Ok(())
            }
            Self::Constant { force_in_world_n } => {
                for (a, f) in force_in_world_n.iter().enumerate() {
                    finite(&format!("force_in_world_n[{a}]"), *f)?;
                }
                Ok(())
            }
            Self::Sinusoid {
                amplitude_n,
                frequency_hz,
                phase_rad,
            } => {
                for (a, f) in amplitude_n.iter().enumerate() {
                    finite(&format!("amplitude_n[{a}]"), *f)?;
                }
                finite("frequency_hz", *frequency_hz)?;
                finite("phase_rad", *phase_rad)
            }
            Self::Dryden(d) => d.validate(field),
        }
    }
}

/// Exact discretisation of one Dryden axis for a fixed step.
#[derive(Clone, Copy, Debug, PartialEq)]
struct AxisDiscretisation {
    dt_secs: f64,
    /// Transition: first-order uses `phi[0][0]` only.
    phi: [[f64; 2]; 2],
    /// Lower Cholesky factor of the step noise covariance.
    chol: [[f64; 2]; 2],
}

/// Stateful Dryden filter (three axes).
#[derive(Clone, Debug, PartialEq)]
pub struct DrydenTurbulence {
    config: DrydenConfig,
    sigma_mps: [f64; 3],
    time_constant_secs: [f64; 3],
    /// Filter states: axis 0 uses `x[0][0]`; axes 1, 2 use both.
    x: [[f64; 2]; 3],
    disc: Option<[AxisDiscretisation; 3]>,
    rng: ChaCha8Rng,
}

impl DrydenTurbulence {
    /// A filter started in its stationary distribution, seeded by `seed`.
    pub fn new(config: DrydenConfig, seed: u64) -> Self {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let sigma_mps = config.intensities_mps();
        let time_constant_secs = config.time_constants_secs();
        let mut x = [[0.0; 2]; 3];
        // Stationary covariances: first order 1/(2T); second order [[1/(2T), 1/(4T)], [1/(4T), 1/(4T)]].
        let t0 = time_constant_secs[0];
        x[0][0] = (1.0 / (2.0 * t0)).sqrt() * normal(&mut rng);
        for axis in 1..3 {
            let t = time_constant_secs[axis];
            let chol = cholesky2([
                [1.0 / (2.0 * t), 1.0 / (4.0 * t)],
                [1.0 / (4.0 * t), 1.0 / (4.0 * t)],
            ]);
            let (w0, w1) = (normal(&mut rng), normal(&mut rng));
            x[axis] = [chol[0][0] * w0, chol[1][0] * w0 + chol[1][1] * w1];
        }
        Self {
            config,
            sigma_mps,
            time_constant_secs,
            x,
            disc: None,
            rng,
        }
    }

    /// The current gust velocity (u, v, w) in the world frame, m/s.
    pub fn gust_velocity_mps(&self) -> [f64; 3] {
        let s3 = 3.0_f64.sqrt();
        let k0 = self.sigma_mps[0] * (2.0 * self.time_constant_secs[0]).sqrt();
        let mut out = [k0 * self.x[0][0], 0.0, 0.0];
        for axis in 1..3 {
            let k = self.sigma_mps[axis] * self.time_constant_secs[axis].sqrt();
            out[axis] = k * (s3 * self.x[axis][0] + (1.0 - s3) * self.x[axis][1]);
        }
        out
    }

    /// The drag force of the current gust, N.
    pub fn force_in_world_n(&self) -> [f64; 3] {
        let v = self.gust_velocity_mps();
        let speed = (v[0] * v[0] + v[1] * v[1] + v[2] * v[2]).sqrt();
        v.map(|c| self.config.force_coefficient_n_s2_per_m2 * speed * c)
    }

    /// Advances the filters by `dt_secs`.
    pub fn advance(&mut self, dt_secs: f64) {
        let disc = match self.disc {
            Some(d) if d[0].dt_secs.to_bits() == dt_secs.to_bits() => d,
            _ => {
                let d = [0, 1, 2]
                    .map(|axis| discretise(self.time_constant_secs[axis], dt_secs, axis == 0));
                self.disc = Some(d);
                d
            }
        };
        let w0 = normal(&mut self.rng);
        self.x[0][0] = disc[0].phi[0][0] * self.x[0][0] + disc[0].chol[0][0] * w0;
        for axis in 1..3 {
            let (w0, w1) = (normal(&mut self.rng), normal(&mut self.rng));
            let d = &disc[axis];
            let [x0, x1] = self.x[axis];
            self.x[axis] = [
                d.phi[0][0] * x0 + d.phi[0][1] * x1 + d.chol[0][0] * w0,
                d.phi[1][0] * x0 + d.phi[1][1] * x1 + d.chol[1][0] * w0 + d.chol[1][1] * w1,
            ];
        }
    }
}

fn normal(rng: &mut ChaCha8Rng) -> f64 {
    StandardNormal.sample(rng)
}

fn cholesky2(p: [[f64; 2]; 2]) -> [[f64; 2]; 2] {
    let l00 = p[0][0].max(0.0).sqrt();
    let l10 = if l00 > 0.0 { p[1][0] / l00 } else { 0.0 };
    let l11 = (p[1][1] - l10 * l10).max(0.0).sqrt();
    [[l00, 0.0], [l10, l11]]
}

/// Exact discretisation of `x' = A x + B n` over `h`.
/// First order: A = −1/T, B = 1/T... scaled so that x = n / (1 + T s).
/// Second order (cascade of two such lags): A = [[−1/T, 0], [1/T, −1/T]], B = [1/T, 0].
fn discretise(t: f64, h: f64, first_order: bool) -> AxisDiscretisation {
    let a = (-h / t).exp();
    let e = (-2.0 * h / t).exp();
    if first_order {
        let q = (1.0 - e) / (2.0 * t);
        return AxisDiscretisation {
            dt_secs: h,
            phi: [[a, 0.0], [0.0, 0.0]],
            chol: [[q.max(0.0).sqrt(), 0.0], [0.0, 0.0]],
        };
    }
    let r = h / t;
    let q11 = (1.0 - e) / (2.0 * t);
    let q12 = (1.0 - e * (1.0 + 2.0 * r)) / (4.0 * t);
    let q22 = (1.0 - e * (1.0 + 2.0 * r + 2.0 * r * r)) / (4.0 * t);
    AxisDiscretisation {
        dt_secs: h,
        phi: [[a, 0.0], [r * a, a]],
        chol: cholesky2([[q11, q12], [q12, q22]]),
    }
}

/// The runtime wind of one environment: the sum of its components.
#[derive(Clone, Debug, PartialEq)]
pub struct Wind {
    components: Vec<WindComponent>,
}

#[derive(Clone, Debug, PartialEq)]
enum WindComponent {
    Deterministic(WindConfig),
    Dryden(Box<DrydenTurbulence>),
}

impl Wind {
    /// Builds the wind of one env. Dryden component `i` is seeded with a stream derived from `(seed, i)`.
    ///
    /// # Errors
    /// The first invalid component.
    pub fn new(configs: &[WindConfig], seed: u64) -> Result<Self> {
        let mut components = Vec::with_capacity(configs.len());
        for (i, c) in configs.iter().enumerate() {
            c.validate(&format!("wind[{i}]"))?;
            components.push(match c {
                WindConfig::Dryden(d) => WindComponent::Dryden(Box::new(DrydenTurbulence::new(
                    *d,
                    split_seed(seed, i as u64),
                ))),
                other => WindComponent::Deterministic(other.clone()),
            });
        }
        Ok(Self { components })
    }

    /// No wind.
    pub fn calm() -> Self {
        Self {
            components: Vec::new(),
        }
    }

    /// The force to hold over `[t_secs, t_secs + dt_secs)`; advances the stochastic components by `dt_secs`.
    pub fn sample(&mut self, t_secs: f64, dt_secs: f64) -> [f64; 3] {
        let mut total = [0.0; 3];
        for c in &mut self.components {
            let f = match c {
                WindComponent::Deterministic(cfg) => deterministic_force(cfg, t_secs),
                WindComponent::Dryden(d) => {
                    let f = d.force_in_world_n();
                    d.advance(dt_secs);
                    f
                }
            };
            for a in 0..3 {
                total[a] += f[a];
            }
        }
        total
    }

    /// The force at `t_secs` without advancing anything (deterministic part plus the current gusts).
    pub fn peek(&self, t_secs: f64) -> [f64; 3] {
        let mut total = [0.0; 3];
        for c in &self.components {
            let f = match c {
                WindComponent::Deterministic(cfg) => deterministic_force(cfg, t_secs),
                WindComponent::Dryden(d) => d.force_in_world_n(),
            };
            for a in 0..3 {
                total[a] += f[a];
            }
        }
        total
    }
}

fn deterministic_force(cfg: &WindConfig, t: f64) -> [f64; 3] {
    let mut f = [0.0; 3];
    let mut add = |g: &[f64; 3]| {
        for a in 0..3 {
            f[a] += g[a];
        }
    };
    match cfg {
        WindConfig::Steps { steps } => steps
            .iter()
            .filter(|s| t >= s.start_secs)
            .for_each(|s| add(&s.force_in_world_n)),
        WindConfig::Pulses {
            pulses,
            duration_secs,
        } => pulses
            .iter()
            .filter(|s| t >= s.start_secs && t < s.start_secs + duration_secs)
            .for_each(|s| add(&s.force_in_world_n)),
        WindConfig::Constant { force_in_world_n } => add(force_in_world_n),
        WindConfig::Sinusoid {
            amplitude_n,
            frequency_hz,
            phase_rad,
        } => {
            let s = (2.0 * std::f64::consts::PI * frequency_hz * t + phase_rad).sin();
            add(&amplitude_n.map(|a| a * s));
        }
        WindConfig::Dryden(_) => {}
    }
    f
}

/// SplitMix64 of `seed` and `stream`: independent-looking seeds for sub-streams.
pub fn split_seed(seed: u64, stream: u64) -> u64 {
    let mut z = seed
        ^ stream
            .wrapping_mul(0x9E37_79B9_7F4A_7C15)
            .wrapping_add(0xD1B5_4A32_D192_ED03);
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^ (z >> 31)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn paper_steps_add_up_and_pulses_end() {
        let mut a = Wind::new(&[WindConfig::paper_steps()], 0).unwrap();
        let mut b = Wind::new(&[WindConfig::paper_pulses()], 0).unwrap();
        assert_eq!(a.sample(14.999, 0.001), [0.0; 3]);
        assert_eq!(a.sample(41.0, 0.001), [1.5, 2.0, 2.0]);
        assert_eq!(b.sample(16.0, 0.001), [0.0, 0.0, 2.0]);
        assert_eq!(b.sample(17.0, 0.001), [0.0; 3]);
        assert_eq!(b.sample(41.999, 0.001), [0.0, 2.0, 0.0]);
    }

    #[test]
    fn components_compose() {
        let cfgs = [
            WindConfig::Constant {
                force_in_world_n: [0.5, 0.0, 0.0],
            },
            WindConfig::Sinusoid {
                amplitude_n: [0.0, 1.0, 0.0],
                frequency_hz: 0.25,
                phase_rad: 0.0,
            },
        ];
        let f = Wind::new(&cfgs, 0).unwrap().sample(1.0, 0.001);
        assert!((f[0] - 0.5).abs() < 1e-15 && (f[1] - 1.0).abs() < 1e-12);
    }

    #[test]
    fn invalid_components_are_named() {
        let bad = WindConfig::Pulses {
            pulses: vec![],
            duration_secs: 0.0,
        };
        let err = Wind::new(&[WindConfig::paper_steps(), bad], 0).unwrap_err();
        assert!(
            matches!(err, Error::InvalidParameter { ref field, .. } if field == "wind[1].duration_secs"),
            "{err}"
        );
        let bad = WindConfig::Dryden(DrydenConfig {
            altitude_m: 1.0,
            ..DrydenConfig::default()
        });
        let err = Wind::new(&[bad], 0).unwrap_err();
        assert!(
            matches!(err, Error::InvalidParameter { ref field, .. } if field == "wind[0].altitude_m"),
            "{err}"
        );
    }
}
