//! The true rigid-body model: quaternion attitude, body rates, Euler's equations with the full gyroscopic term,
//! and the rotor forces and torques in the body frame.
//!
//! The paper's full model ([`super::FullModel`]) integrates the Euler angles with their rates taken as body rates
//! (η̇ ≈ ω) and a thrust direction that ignores the yaw; that holds near level flight only. This model integrates
//!
//! ```text
//! ṗ = v
//! m v̇ = R(q) e₃ u₃ − K v + F_wind − m g e₃
//! q̇ = ½ q ⊗ (0, ω)                                  (q: world ← body, ω in body axes)
//! J ω̇ = τ − ω × (J ω) − ω × (0, 0, h_r)              (h_r = Jr (−Ω1 + Ω2 − Ω3 + Ω4), the rotors' momentum)
//! ```
//!
//! with `J = diag(Ixx, Iyy, Izz)`, the rotor layout and mixer of the full model, and the body torques of its
//! η-torques: `τ = (−τ_φ, −τ_θ, τ_ψ)` (a faster front rotor pitches the nose up, which is a negative turn about
//! body y in the paper's convention). The quaternion is renormalised after every step.
//!
//! **The env's state.** The model keeps the env's [`State`]: the attitude is the paper's (θ, φ, ψ) of
//! `R = Rz(ψ) Rx(−φ) Ry(−θ)` (whose body z is the thrust direction of the paper's Eq. 3 at ψ = 0), recovered from the
//! quaternion after each step (θ through ±90° and beyond is continuous; the recovery is singular only at
//! φ = ±90°, where the rotation itself is still kept to rounding); the three "attitude rates" are the body rates
//! in η order, `(−ω_y, −ω_x, ω_z)`, which equal (θ̇, φ̇, ψ̇) to first order near level flight and are what a gyro
//! measures.

use crate::integrator::{Integrator, OdeState};
use crate::math::sin_cos;
use crate::model::full::FullModel;
use crate::params::QuadrotorParams;
use crate::state::{PlantInput, State};

/// The rigid-body model: the full model's rotors, mixer and motors on a quaternion rigid body.
#[derive(Clone, Debug, PartialEq)]
pub struct RigidBodyModel {
    /// The rotors, mixer, motor lag and limits (and the parameters).
    pub rotors: FullModel,
}

/// The integrated state: position, velocity, attitude quaternion (w, x, y, z; world ← body), body rates and
/// rotor speeds.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct RigidState {
    /// Position in world, m.
    pub position_in_world_m: [f64; 3],
    /// Velocity in world, m/s.
    pub velocity_in_world_mps: [f64; 3],
    /// Unit quaternion (w, x, y, z), world ← body.
    pub attitude_quaternion: [f64; 4],
    /// Angular velocity in body axes (x, y, z), rad/s.
    pub body_rate_radps: [f64; 3],
    /// Rotor speeds Ω1..Ω4, rad/s.
    pub rotor_speeds_radps: [f64; 4],
}

impl OdeState for RigidState {
    #[inline]
    fn add_scaled(&self, k: &Self, h: f64) -> Self {
        let add3 = |a: [f64; 3], b: [f64; 3]| std::array::from_fn(|i| a[i] + h * b[i]);
        let add4 = |a: [f64; 4], b: [f64; 4]| std::array::from_fn(|i| a[i] + h * b[i]);
        Self {
            position_in_world_m: add3(self.position_in_world_m, k.position_in_world_m),
            velocity_in_world_mps: add3(self.velocity_in_world_mps, k.velocity_in_world_mps),
            attitude_quaternion: add4(self.attitude_quaternion, k.attitude_quaternion),
            body_rate_radps: add3(self.body_rate_radps, k.body_rate_radps),
            rotor_speeds_radps: add4(self.rotor_speeds_radps, k.rotor_speeds_radps),
        }
    }
}

/// The Hamilton product a ⊗ b of (w, x, y, z) quaternions.
pub fn quaternion_product(a: [f64; 4], b: [f64; 4]) -> [f64; 4] {
    let [aw, ax, ay, az] = a;
    let [bw, bx, by, bz] = b;
    [
        aw * bw - ax * bx - ay * by - az * bz,
        aw * bx + ax * bw + ay * bz - az * by,
        aw * by - ax * bz + ay * bw + az * bx,
        aw * bz + ax * by - ay * bx + az * bw,
    ]
}

/// The rotation matrix (world ← body) of a unit quaternion, row-major.
pub fn rotation_matrix(q: [f64; 4]) -> [[f64; 3]; 3] {
    let [w, x, y, z] = q;
    [
        [
            1.0 - 2.0 * (y * y + z * z),
            2.0 * (x * y - w * z),
            2.0 * (x * z + w * y),
        ],
        [
            2.0 * (x * y + w * z),
            1.0 - 2.0 * (x * x + z * z),
            2.0 * (y * z - w * x),
        ],
        [
            2.0 * (x * z - w * y),
            2.0 * (y * z + w * x),
            1.0 - 2.0 * (x * x + y * y),
        ],
    ]
}

/// The quaternion of the paper's attitude (θ, φ, ψ): R = Rz(ψ) Rx(−φ) Ry(−θ).
pub fn quaternion_from_attitude([theta, phi, psi]: [f64; 3]) -> [f64; 4] {
    let (sz, cz) = sin_cos(0.5 * psi);
    let (sx, cx) = sin_cos(-0.5 * phi);
    let (sy, cy) = sin_cos(-0.5 * theta);
    quaternion_product(
        quaternion_product([cz, 0.0, 0.0, sz], [cx, sx, 0.0, 0.0]),
        [cy, 0.0, sy, 0.0],
    )
}

/// The paper's attitude (θ, φ, ψ) of a unit quaternion (see the module notes for its one singularity).
pub fn attitude_from_quaternion(q: [f64; 4]) -> [f64; 3] {
    let r = rotation_matrix(q);
    // Row 2 of Rz(ψ) Rx(−φ) Ry(−θ) is (cos φ sin θ, −sin φ, cos φ cos θ); rows 0 and 1 give ψ through column 1.
    let phi = -r[2][1].clamp(-1.0, 1.0).asin();
    let theta = r[2][0].atan2(r[2][2]);
    let psi = (-r[0][1]).atan2(r[1][1]);
    [theta, phi, psi]
}

fn normalised(q: [f64; 4]) -> [f64; 4] {
    let n = q.iter().map(|v| v * v).sum::<f64>().sqrt();
    if n > 0.0 {
        q.map(|v| v / n)
    } else {
        [1.0, 0.0, 0.0, 0.0]
    }
}

impl RigidBodyModel {
    /// A rigid-body model (parameters not validated here).
    pub fn new(params: QuadrotorParams, motor_time_constant_secs: f64) -> Self {
        Self {
            rotors: FullModel::new(params, motor_time_constant_secs),
        }
    }

    /// The parameters.
    pub fn params(&self) -> &QuadrotorParams {
        &self.rotors.params
    }

    /// The integrated state of an env state.
    pub fn rigid_state(state: &State) -> RigidState {
        let [a, b, c] = state.attitude_rate_radps;
        RigidState {
            position_in_world_m: state.position_in_world_m,
            velocity_in_world_mps: state.velocity_in_world_mps,
            attitude_quaternion: quaternion_from_attitude(state.attitude_rad),
            body_rate_radps: [-b, -a, c],
            rotor_speeds_radps: state.rotor_speeds_radps,
        }
    }

    /// The env state of an integrated state.
    pub fn env_state(s: &RigidState) -> State {
        let [wx, wy, wz] = s.body_rate_radps;
        State {
            position_in_world_m: s.position_in_world_m,
            attitude_rad: attitude_from_quaternion(s.attitude_quaternion),
            velocity_in_world_mps: s.velocity_in_world_mps,
            attitude_rate_radps: [-wy, -wx, wz],
            rotor_speeds_radps: s.rotor_speeds_radps,
        }
    }

    /// `d/dt` of `s` with the rotors at `rotor_command_radps` (after the limits) and the world force `force`.
    pub fn derivative(
        &self,
        s: &RigidState,
        rotor_command_radps: &[f64; 4],
        force_in_world_n: [f64; 3],
    ) -> RigidState {
        let m = &self.rotors;
        let p = &m.params;
        let lag = m.motor_time_constant_secs > 0.0;
        let omega = if lag {
            s.rotor_speeds_radps
        } else {
            *rotor_command_radps
        };
        let [u3, t_th, t_ph, t_ps] = m.thrust_and_torques(&omega);
        let torque = [-t_ph, -t_th, t_ps];
        let r = rotation_matrix(s.attitude_quaternion);
        let v = s.velocity_in_world_mps;
        let k = p.translational_drag_n_s_per_m;
        let inv_m = 1.0 / p.mass_kg;
        let velocity_rate = std::array::from_fn(|i| {
            inv_m * (r[i][2] * u3 - k[i] * v[i] + force_in_world_n[i])
                - if i == 2 { p.gravity_mps2 } else { 0.0 }
        });
        let w = s.body_rate_radps;
        let j = p.inertia_kg_m2;
        let h_r = m.rotor_momentum_z(&omega);
        // Angular momentum in body axes, body and rotors: J ω + (0, 0, h_r).
        let h = [j[0] * w[0], j[1] * w[1], j[2] * w[2] + h_r];
        let gyro = [
            w[1] * h[2] - w[2] * h[1],
            w[2] * h[0] - w[0] * h[2],
            w[0] * h[1] - w[1] * h[0],
        ];
        let half =
            quaternion_product(s.attitude_quaternion, [0.0, w[0], w[1], w[2]]).map(|v| 0.5 * v);
        let rotor_rate = if lag {
            let tau = m.motor_time_constant_secs;
            std::array::from_fn(|i| (rotor_command_radps[i] - s.rotor_speeds_radps[i]) / tau)
        } else {
            [0.0; 4]
        };
        RigidState {
            position_in_world_m: v,
            velocity_in_world_mps: velocity_rate,
            attitude_quaternion: half,
            body_rate_radps: std::array::from_fn(|i| (torque[i] - gyro[i]) / j[i]),
            rotor_speeds_radps: rotor_rate,
        }
    }

    /// One physics step of the integrated state under rotor-speed commands (clamped to the limits).
    pub fn step_rigid(
        &self,
        integrator: Integrator,
        s: &RigidState,
        rotor_command_radps: [f64; 4],
        force_in_world_n: [f64; 3],
        dt_secs: f64,
    ) -> RigidState {
        let cmd = self
            .rotors
            .clamp_rotor_speeds(rotor_command_radps.map(|w| w * w));
        let mut next = integrator.step(s, dt_secs, |y| self.derivative(y, &cmd, force_in_world_n));
        next.attitude_quaternion = normalised(next.attitude_quaternion);
        if self.rotors.motor_time_constant_secs <= 0.0 {
            next.rotor_speeds_radps = cmd;
        }
        next
    }

    /// One physics step of an env state (through the quaternion state; see the module notes).
    pub fn step(
        &self,
        integrator: Integrator,
        state: &State,
        rotor_command_radps: [f64; 4],
        force_in_world_n: [f64; 3],
        dt_secs: f64,
    ) -> State {
        Self::env_state(&self.step_rigid(
            integrator,
            &Self::rigid_state(state),
            rotor_command_radps,
            force_in_world_n,
            dt_secs,
        ))
    }

    /// The flight controller's map from the paper's virtual input to rotor commands: the full model's (the
    /// η-rates of the state are the body rates here).
    pub fn rotor_command_from_virtual(&self, state: &State, input: &PlantInput) -> [f64; 4] {
        self.rotors.rotor_command_from_virtual(state, input)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_attitude_round_trips_through_the_quaternion() {
        for att in [
            [0.3, -0.2, 1.1],
            [1.4, 0.1, -2.9],
            [2.5, -0.4, 0.2],
            [-0.1, 1.2, 3.0],
        ] {
            let back = attitude_from_quaternion(quaternion_from_attitude(att));
            for i in 0..3 {
                assert!((back[i] - att[i]).abs() < 1e-12, "{att:?} -> {back:?}");
            }
        }
    }

    #[test]
    fn body_z_is_the_papers_thrust_direction_at_zero_yaw() {
        let (th, ph) = (0.3_f64, -0.2_f64);
        let r = rotation_matrix(quaternion_from_attitude([th, ph, 0.0]));
        let z = [r[0][2], r[1][2], r[2][2]];
        let paper = [-th.sin(), th.cos() * ph.sin(), th.cos() * ph.cos()];
        for i in 0..3 {
            assert!((z[i] - paper[i]).abs() < 1e-12);
        }
    }
}
