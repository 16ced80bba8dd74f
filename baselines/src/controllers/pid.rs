//! The cascaded PID reference: position PID with acceleration feed-forward on the outer loop, PD on the
//! attitude (θ̈ = u4 is a double integrator, so no integral is needed there). The outer commands go through the
//! same thrust and tilt mapping as the sliding-mode experts.
//!
//! Internals: s = 0 (no surface), switching = the integral term k_i ∫e.

use serde::{Deserialize, Serialize};

use super::{Channel, ChannelInternals, ChannelLaw, NominalModel};
use crate::error::{Error, Result};

/// Gains of one PID channel.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PidGains {
    /// Proportional gain, 1/s².
    pub kp: f64,
    /// Integral gain, 1/s³.
    pub ki: f64,
    /// Derivative gain, 1/s.
    pub kd: f64,
    /// Anti-windup bound on |∫e dt| (m·s or rad·s).
    pub integral_limit: f64,
}

/// Cascaded PID configuration. Defaults \[E\]: x, y (k_p, k_i, k_d) = (12, 8, 6), a triple closed-loop pole at
/// −2 rad/s; z (27, 27, 9), a triple pole at −3 rad/s; θ, φ (625, 0, 50), ω = 25 rad/s critically damped
/// (≥ 8× the outer loops); ψ (25, 0, 10).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct PidConfig {
    /// The controller's plant model.
    pub nominal: NominalModel,
    /// x and y.
    pub xy: PidGains,
    /// z.
    pub z: PidGains,
    /// θ and φ.
    pub tilt: PidGains,
    /// ψ.
    pub yaw: PidGains,
}

impl Default for PidConfig {
    fn default() -> Self {
        Self {
            nominal: NominalModel::default(),
            xy: PidGains {
                kp: 12.0,
                ki: 8.0,
                kd: 6.0,
                integral_limit: 2.0,
            },
            z: PidGains {
                kp: 27.0,
                ki: 27.0,
                kd: 9.0,
                integral_limit: 2.0,
            },
            tilt: PidGains {
                kp: 625.0,
                ki: 0.0,
                kd: 50.0,
                integral_limit: 0.0,
            },
            yaw: PidGains {
                kp: 25.0,
                ki: 0.0,
                kd: 10.0,
                integral_limit: 0.0,
            },
        }
    }
}

/// The PID channel law.
#[derive(Clone, Debug)]
pub struct PidLaw {
    pub(crate) gains: [PidGains; 6],
    integral: [f64; 6],
}

impl PidLaw {
    /// Builds the law.
    ///
    /// # Errors
    /// [`Error::InvalidConfig`] naming the first bad field.
    pub fn new(config: &PidConfig) -> Result<Self> {
        config.nominal.validate()?;
        for (group, g) in [
            ("xy", config.xy),
            ("z", config.z),
            ("tilt", config.tilt),
            ("yaw", config.yaw),
        ] {
            for (name, v) in [
                ("kp", g.kp),
                ("ki", g.ki),
                ("kd", g.kd),
                ("integral_limit", g.integral_limit),
            ] {
                if !(v.is_finite() && v >= 0.0) {
                    return Err(Error::InvalidConfig {
                        field: format!("{group}.{name}"),
                        value: v,
                        reason: "must be finite and >= 0",
                    });
                }
            }
        }
        Ok(Self {
            gains: [
                config.xy,
                config.xy,
                config.z,
                config.tilt,
                config.tilt,
                config.yaw,
            ],
            integral: [0.0; 6],
        })
    }
}

impl ChannelLaw for PidLaw {
    fn name(&self) -> &'static str {
        "pid"
    }

    type Memory = [f64; 6];

    fn memory(&self) -> [f64; 6] {
        self.integral
    }

    fn restore(&mut self, memory: [f64; 6]) {
        self.integral = memory;
    }

    fn reset(&mut self) {
        self.integral = [0.0; 6];
    }

    fn channel(
        &mut self,
        c: Channel,
        e: f64,
        e_dot: f64,
        feedforward: f64,
        dt: f64,
    ) -> ChannelInternals {
        let i = c as usize;
        let g = self.gains[i];
        self.integral[i] = (self.integral[i] + e * dt).clamp(-g.integral_limit, g.integral_limit);
        let integral_term = g.ki * self.integral[i];
        ChannelInternals {
            error: e,
            error_rate: e_dot,
            surface: 0.0,
            kp: g.kp,
            kd: g.kd,
            switching: integral_term,
            command: feedforward + g.kp * e + integral_term + g.kd * e_dot,
        }
    }
}
