//! The simulator state and the plant input, with their documented orders.
//!
//! **State order** (the one place it is defined; `STATE_DIM` = 12 rigid-body components):
//!
//! | index | symbol | field | unit |
//! |---|---|---|---|
//! | 0, 1, 2 | x, y, z | `position_in_world_m` | m |
//! | 3, 4, 5 | θ (pitch), φ (roll), ψ (yaw) | `attitude_rad` | rad |
//! | 6, 7, 8 | ẋ, ẏ, ż | `velocity_in_world_mps` | m/s |
//! | 9, 10, 11 | θ̇, φ̇, ψ̇ | `attitude_rate_radps` | rad/s |
//!
//! The full model with motor lag also integrates the four rotor speeds `rotor_speeds_radps` (Ω1..Ω4, rad/s),
//! which follow the 12 components when a full state vector is needed (`FULL_STATE_DIM` = 16). The world frame
//! is x forward, y left, z up; z = 0 is the ground.
//!
//! **Plant input order** (u3..u6 in the paper's numbering): collective thrust u3 in N, then the angular
//! accelerations u4 = θ̈, u5 = φ̈, u6 = ψ̈ in rad/s².

use serde::{Deserialize, Serialize};

use crate::integrator::OdeState;

/// Number of rigid-body state components.
pub const STATE_DIM: usize = 12;
/// Number of components including the rotor speeds.
pub const FULL_STATE_DIM: usize = 16;

/// The quadrotor state. See the module docs for the order.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct State {
    /// x, y, z of the centre of mass in the world frame, m.
    pub position_in_world_m: [f64; 3],
    /// θ (pitch), φ (roll), ψ (yaw), rad.
    pub attitude_rad: [f64; 3],
    /// ẋ, ẏ, ż in the world frame, m/s.
    pub velocity_in_world_mps: [f64; 3],
    /// θ̇, φ̇, ψ̇, rad/s.
    pub attitude_rate_radps: [f64; 3],
    /// Ω1..Ω4, rad/s (full model only; constant zero in the reduced model).
    pub rotor_speeds_radps: [f64; 4],
}

impl State {
    /// At rest at `position_in_world_m`, level, yaw 0.
    pub fn at_rest(position_in_world_m: [f64; 3]) -> Self {
        Self {
            position_in_world_m,
            ..Self::default()
        }
    }

    /// The 12 rigid-body components in the documented order.
    pub fn to_array(&self) -> [f64; STATE_DIM] {
        let [x, y, z] = self.position_in_world_m;
        let [th, ph, ps] = self.attitude_rad;
        let [vx, vy, vz] = self.velocity_in_world_mps;
        let [wt, wp, ws] = self.attitude_rate_radps;
        [x, y, z, th, ph, ps, vx, vy, vz, wt, wp, ws]
    }

    /// All 16 components: the 12 rigid-body ones followed by the rotor speeds.
    pub fn to_full_array(&self) -> [f64; FULL_STATE_DIM] {
        let mut out = [0.0; FULL_STATE_DIM];
        out[..STATE_DIM].copy_from_slice(&self.to_array());
        out[STATE_DIM..].copy_from_slice(&self.rotor_speeds_radps);
        out
    }

    /// From the 12 rigid-body components; rotor speeds zero.
    pub fn from_array(a: &[f64; STATE_DIM]) -> Self {
        Self {
            position_in_world_m: [a[0], a[1], a[2]],
            attitude_rad: [a[3], a[4], a[5]],
            velocity_in_world_mps: [a[6], a[7], a[8]],
            attitude_rate_radps: [a[9], a[10], a[11]],
            rotor_speeds_radps: [0.0; 4],
        }
    }

    /// From all 16 components.
    pub fn from_full_array(a: &[f64; FULL_STATE_DIM]) -> Self {
        let mut rigid = [0.0; STATE_DIM];
        rigid.copy_from_slice(&a[..STATE_DIM]);
        let mut s = Self::from_array(&rigid);
        s.rotor_speeds_radps = [a[12], a[13], a[14], a[15]];
        s
    }

    /// True when every component is finite.
    pub fn is_finite(&self) -> bool {
        self.to_full_array().iter().all(|v| v.is_finite())
    }
}

impl OdeState for State {
    #[inline]
    fn add_scaled(&self, k: &Self, h: f64) -> Self {
        let a = self.to_full_array();
        let b = k.to_full_array();
        let mut out = [0.0; FULL_STATE_DIM];
        for i in 0..FULL_STATE_DIM {
            out[i] = a[i] + h * b[i];
        }
        Self::from_full_array(&out)
    }
}

/// The paper's virtual plant input: u3 thrust and u4..u6 angular accelerations.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct PlantInput {
    /// Collective thrust u3 along the body z axis, N.
    pub thrust_n: f64,
    /// u4 = θ̈, u5 = φ̈, u6 = ψ̈, rad/s².
    pub angular_accel_radps2: [f64; 3],
}

impl PlantInput {
    /// Hover thrust, no angular acceleration.
    pub fn hover(thrust_n: f64) -> Self {
        Self {
            thrust_n,
            angular_accel_radps2: [0.0; 3],
        }
    }

    /// `[u3, u4, u5, u6]`.
    pub fn to_array(&self) -> [f64; 4] {
        let [a, b, c] = self.angular_accel_radps2;
        [self.thrust_n, a, b, c]
    }

    /// From `[u3, u4, u5, u6]`.
    pub fn from_array(u: [f64; 4]) -> Self {
        Self {
            thrust_n: u[0],
            angular_accel_radps2: [u[1], u[2], u[3]],
        }
    }
}

/// What a step is driven by: the paper's virtual input, or rotor-speed commands (full model only).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(tag = "type", rename_all = "kebab-case")]
pub enum Command {
    /// u3..u6. The full model turns it into rotor commands with `τ = J u + C η̇` and the mixer.
    Virtual(PlantInput),
    /// Commanded rotor speeds Ω1..Ω4 in rad/s (full model only).
    RotorSpeeds {
        /// Ω1..Ω4 in rad/s.
        rotor_speeds_radps: [f64; 4],
    },
    /// Collective thrust and body-rate setpoints, tracked by a rate loop that keeps state between steps: only
    /// the env hosts it (the `body_rates` action mode), so the stateless steps refuse this command.
    BodyRates {
        /// u3, N.
        thrust_n: f64,
        /// ω setpoint in body axes (x forward, y left, z up), rad/s.
        body_rate_radps: [f64; 3],
    },
}

impl Command {
    /// The command's components, for finiteness checks.
    pub fn to_array(&self) -> [f64; 4] {
        match self {
            Self::Virtual(u) => u.to_array(),
            Self::RotorSpeeds { rotor_speeds_radps } => *rotor_speeds_radps,
            Self::BodyRates {
                thrust_n,
                body_rate_radps: [x, y, z],
            } => [*thrust_n, *x, *y, *z],
        }
    }
}
