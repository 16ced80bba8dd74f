//! What an expert controller exposes to the environment that hosts it and to the logs that record it.
//!
//! The controllers themselves live in `quadgym-baselines`; the env, the recorder and the bindings only need
//! the record of one control call, [`Internals`]: per channel (x, y, z, θ, φ, ψ, [`Channel`] order) the error,
//! its rate, the sliding surface, the gains in use, the switching term and the channel command, plus the
//! commanded tilt and its filtered rate.

use serde::{Deserialize, Serialize};

/// The six channels, in the order used by [`Internals::channels`].
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Channel {
    /// x position.
    X = 0,
    /// y position.
    Y = 1,
    /// z position (altitude).
    Z = 2,
    /// θ, pitch.
    Pitch = 3,
    /// φ, roll.
    Roll = 4,
    /// ψ, yaw.
    Yaw = 5,
}

/// Channel names in [`Channel`] order.
pub const CHANNEL_NAMES: [&str; 6] = ["x", "y", "z", "theta", "phi", "psi"];

impl Channel {
    /// All channels in order.
    pub const ALL: [Self; 6] = [
        Self::X,
        Self::Y,
        Self::Z,
        Self::Pitch,
        Self::Roll,
        Self::Yaw,
    ];

    /// True for θ, φ, ψ.
    pub fn is_angle(self) -> bool {
        matches!(self, Self::Pitch | Self::Roll | Self::Yaw)
    }
}

/// What one channel law computed in the last control call.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct ChannelInternals {
    /// e = r − y (m or rad).
    pub error: f64,
    /// ė = ṙ − ẏ (m/s or rad/s).
    pub error_rate: f64,
    /// s = e + λ ė (0 for PID, which has no surface).
    pub surface: f64,
    /// k_p in use (1/s²).
    pub kp: f64,
    /// k_d in use (1/s).
    pub kd: f64,
    /// The switching term k sat(s/ζ) (for PID: the integral term).
    pub switching: f64,
    /// The channel's output ν (m/s² or rad/s²), before drag compensation and mapping.
    pub command: f64,
}

/// A record of a controller's internals after a control call.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Internals {
    /// Per channel, in [`Channel`] order.
    pub channels: [ChannelInternals; 6],
    /// Commanded pitch θ_d, rad.
    pub pitch_desired_rad: f64,
    /// Commanded roll φ_d, rad.
    pub roll_desired_rad: f64,
    /// Filtered θ̇_d, rad/s.
    pub pitch_rate_desired_radps: f64,
    /// Filtered φ̇_d, rad/s.
    pub roll_rate_desired_radps: f64,
}
