//! The full rigid-body model (paper Eq. 1, docs/paper.md §1).
//!
//! Translation is the same as the reduced model with `u3 = b Σ Ω_i²`. Rotation is
//! `J η̈ = τ − C(η, η̇) η̇` with η = (θ, φ, ψ), a constant diagonal J and the gyroscopic term written as
//! [`FullModel::coriolis_torque`] (the common Bouabdallah form, body rates ≈ Euler rates).
//!
//! **Rotor layout** (plus configuration, looking down): rotor 1 at +x (front), 2 at +y (left), 3 at −x (rear),
//! 4 at −y (right); 1 and 3 spin clockwise, 2 and 4 counter-clockwise (paper Fig. 1). In the paper's angle
//! convention, positive pitch θ tilts the thrust towards −x and positive roll φ towards +y, so
//!
//! ```text
//! u3  = b (Ω1² + Ω2² + Ω3² + Ω4²)
//! τ_θ = l b (Ω1² − Ω3²)        (front up: nose up, thrust tilts back)
//! τ_φ = l b (Ω4² − Ω2²)        (right up: thrust tilts left)
//! τ_ψ = d (Ω1² − Ω2² + Ω3² − Ω4²)
//! ```
//!
//! The inertia in η order is `J_η = diag(Iyy, Ixx, Izz)`: θ (pitch) turns about body y, φ (roll) about body x.
//! The motors optionally follow their commands with a first-order lag; rotor speeds are clamped to their limits.

use crate::integrator::{Integrator, OdeState};
use crate::math::sin_cos;
use crate::model::{Dynamics, integrate};
use crate::params::QuadrotorParams;
use crate::state::{PlantInput, State};

/// The full rigid-body model.
#[derive(Clone, Debug, PartialEq)]
pub struct FullModel {
    /// Plant parameters (validated by [`crate::model::Model::new`]).
    pub params: QuadrotorParams,
    /// Motor time constant in s; 0 = no lag.
    pub motor_time_constant_secs: f64,
}

/// The held drive of one full-model step.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct FullDrive {
    /// Rotor-speed commands Ω1..Ω4 after clamping, rad/s.
    pub rotor_command_radps: [f64; 4],
    /// External force in the world frame, N.
    pub force_in_world_n: [f64; 3],
}

impl FullModel {
    /// A full model (parameters not validated here).
    pub fn new(params: QuadrotorParams, motor_time_constant_secs: f64) -> Self {
        Self {
            params,
            motor_time_constant_secs,
        }
    }

    /// Inertia in η = (θ, φ, ψ) order: (Iyy, Ixx, Izz), kg·m².
    pub fn inertia_eta_kg_m2(&self) -> [f64; 3] {
        let [ix, iy, iz] = self.params.inertia_kg_m2;
        [iy, ix, iz]
    }

    /// The gyroscopic term `C(η, η̇) η̇` in η order, N·m, including the rotor gyroscopic torque when Jr > 0.
    ///
    /// From Euler's equations with body rates p = −φ̇, q = −θ̇, r = ψ̇ (the paper's sign convention):
    /// `C η̇ = (−(Izz − Ixx) φ̇ ψ̇ − φ̇ h_r,  −(Iyy − Izz) θ̇ ψ̇ + θ̇ h_r,  −(Ixx − Iyy) φ̇ θ̇)`,
    /// with the rotor angular momentum `h_r = Jr (−Ω1 + Ω2 − Ω3 + Ω4)` along body z.
    pub fn coriolis_torque(
        &self,
        attitude_rate_radps: [f64; 3],
        rotor_speeds_radps: &[f64; 4],
    ) -> [f64; 3] {
        let [ix, iy, iz] = self.params.inertia_kg_m2;
        let [dth, dph, dps] = attitude_rate_radps;
        let [w1, w2, w3, w4] = *rotor_speeds_radps;
        let h_r = self.params.rotor_inertia_kg_m2 * (-w1 + w2 - w3 + w4);
        [
            -(iz - ix) * dph * dps - dph * h_r,
            -(iy - iz) * dth * dps + dth * h_r,
            -(ix - iy) * dph * dth,
        ]
    }

    /// Thrust and η-torques `(u3, τ_θ, τ_φ, τ_ψ)` produced by rotor speeds.
    pub fn thrust_and_torques(&self, rotor_speeds_radps: &[f64; 4]) -> [f64; 4] {
        let p = &self.params;
        let sq = rotor_speeds_radps.map(|w| w * w);
        let lb = p.arm_length_m * p.thrust_factor_n_s2;
        [
            p.thrust_factor_n_s2 * (sq[0] + sq[1] + sq[2] + sq[3]),
            lb * (sq[0] - sq[2]),
            lb * (sq[3] - sq[1]),
            p.drag_torque_factor_n_m_s2 * (sq[0] - sq[1] + sq[2] - sq[3]),
        ]
    }

    /// The mixer: squared rotor speeds Ω_i² (rad²/s², possibly negative) that produce `(u3, τ_θ, τ_φ, τ_ψ)`
    /// exactly; the inverse of [`Self::thrust_and_torques`] in Ω².
    pub fn mix(&self, thrust_and_torques: [f64; 4]) -> [f64; 4] {
        let p = &self.params;
        let [u3, t_th, t_ph, t_ps] = thrust_and_torques;
        let c = u3 / (4.0 * p.thrust_factor_n_s2);
        let pitch = t_th / (2.0 * p.arm_length_m * p.thrust_factor_n_s2);
        let roll = t_ph / (2.0 * p.arm_length_m * p.thrust_factor_n_s2);
        let yaw = t_ps / (4.0 * p.drag_torque_factor_n_m_s2);
        [
            c + pitch + yaw,
            c - roll - yaw,
            c - pitch + yaw,
            c + roll - yaw,
        ]
    }

    /// Rotor speeds from squared speeds: negative squares floor at 0, then the speed limits apply.
    pub fn clamp_rotor_speeds(&self, squared_radps2: [f64; 4]) -> [f64; 4] {
        squared_radps2.map(|w2| {
            w2.max(0.0).sqrt().clamp(
                self.params.min_rotor_speed_radps,
                self.params.max_rotor_speed_radps,
            )
        })
    }

    /// The flight controller's inner map from the paper's virtual input to rotor commands:
    /// `τ = J_η u + C(η, η̇) η̇`, then the mixer and the speed limits. With Jr > 0 the gyroscopic term uses the
    /// rotor speeds of a first mix without it (one fixed-point pass).
    pub fn rotor_command_from_virtual(&self, state: &State, input: &PlantInput) -> [f64; 4] {
        let j = self.inertia_eta_kg_m2();
        let u = input.angular_accel_radps2;
        let rates = state.attitude_rate_radps;
        let estimate = if self.params.rotor_inertia_kg_m2 > 0.0 {
            let c0 = self.coriolis_torque(rates, &[0.0; 4]);
            self.clamp_rotor_speeds(self.mix([
                input.thrust_n,
                j[0] * u[0] + c0[0],
                j[1] * u[1] + c0[1],
                j[2] * u[2] + c0[2],
            ]))
        } else {
            [0.0; 4]
        };
        let c = self.coriolis_torque(rates, &estimate);
        self.clamp_rotor_speeds(self.mix([
            input.thrust_n,
            j[0] * u[0] + c[0],
            j[1] * u[1] + c[1],
            j[2] * u[2] + c[2],
        ]))
    }

    /// The rotor speeds acting during a step: the state's with motor lag, else the clamped command.
    pub fn effective_rotor_speeds(&self, state: &State, rotor_command_radps: [f64; 4]) -> [f64; 4] {
        if self.motor_time_constant_secs > 0.0 {
            state.rotor_speeds_radps
        } else {
            self.clamp_rotor_speeds(rotor_command_radps.map(|w| w * w))
        }
    }

    /// The virtual input `(u3, θ̈, φ̈, ψ̈)` that rotor speeds produce at `state` (without wind).
    pub fn virtual_from_rotor_speeds(
        &self,
        state: &State,
        rotor_speeds_radps: &[f64; 4],
    ) -> [f64; 4] {
        let [u3, t_th, t_ph, t_ps] = self.thrust_and_torques(rotor_speeds_radps);
        let c = self.coriolis_torque(state.attitude_rate_radps, rotor_speeds_radps);
        let j = self.inertia_eta_kg_m2();
        [
            u3,
            (t_th - c[0]) / j[0],
            (t_ph - c[1]) / j[1],
            (t_ps - c[2]) / j[2],
        ]
    }

    /// One physics step under rotor-speed commands (clamped to the limits).
    pub fn step(
        &self,
        integrator: Integrator,
        state: &State,
        rotor_command_radps: [f64; 4],
        force_in_world_n: [f64; 3],
        dt_secs: f64,
    ) -> State {
        let drive = FullDrive {
            rotor_command_radps: self.clamp_rotor_speeds(rotor_command_radps.map(|w| w * w)),
            force_in_world_n,
        };
        let mut next = integrate(self, integrator, state, &drive, dt_secs);
        if self.motor_time_constant_secs <= 0.0 {
            next.rotor_speeds_radps = drive.rotor_command_radps;
        }
        next
    }
}

impl Dynamics for FullModel {
    type State = State;
    type Drive = FullDrive;

    fn derivative(&self, s: &State, d: &FullDrive) -> State {
        let p = &self.params;
        let lag = self.motor_time_constant_secs > 0.0;
        let omega = if lag {
            s.rotor_speeds_radps
        } else {
            d.rotor_command_radps
        };
        let [u3, t_th, t_ph, t_ps] = self.thrust_and_torques(&omega);
        let c = self.coriolis_torque(s.attitude_rate_radps, &omega);
        let j = self.inertia_eta_kg_m2();
        let (sin_th, cos_th) = sin_cos(s.attitude_rad[0]);
        let (sin_ph, cos_ph) = sin_cos(s.attitude_rad[1]);
        let inv_m = 1.0 / p.mass_kg;
        let v = s.velocity_in_world_mps;
        let k = p.translational_drag_n_s_per_m;
        let f = d.force_in_world_n;
        let rotor_rate = if lag {
            let tau = self.motor_time_constant_secs;
            [0, 1, 2, 3].map(|i| (d.rotor_command_radps[i] - s.rotor_speeds_radps[i]) / tau)
        } else {
            [0.0; 4]
        };
        State {
            position_in_world_m: v,
            attitude_rad: s.attitude_rate_radps,
            velocity_in_world_mps: [
                inv_m * (f[0] - sin_th * u3 - k[0] * v[0]),
                inv_m * (f[1] + sin_ph * cos_th * u3 - k[1] * v[1]),
                inv_m * (f[2] + cos_th * cos_ph * u3 - k[2] * v[2]) - p.gravity_mps2,
            ],
            attitude_rate_radps: [
                (t_th - c[0]) / j[0],
                (t_ph - c[1]) / j[1],
                (t_ps - c[2]) / j[2],
            ],
            rotor_speeds_radps: rotor_rate,
        }
    }
}

// Keep the trait import used even when only `integrate` is called.
const _: fn(&State, &State, f64) -> State = <State as OdeState>::add_scaled;

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::Vector4;

    #[test]
    fn mixer_round_trips_and_matches_the_allocation_matrix() {
        let m = FullModel::new(QuadrotorParams::paper(), 0.0);
        let wrench = [15.0, 0.03, -0.02, 0.001];
        let sq = m.mix(wrench);
        let speeds = sq.map(f64::sqrt);
        let back = m.thrust_and_torques(&speeds);
        for i in 0..4 {
            assert!(
                (back[i] - wrench[i]).abs() < 1e-12 * (1.0 + wrench[i].abs()),
                "{i}: {back:?}"
            );
        }
        let a = m.params.allocation_matrix();
        let via_matrix = a * Vector4::from(sq);
        for i in 0..4 {
            assert!((via_matrix[i] - wrench[i]).abs() < 1e-12);
        }
        let inv = a.try_inverse().unwrap() * Vector4::from(wrench);
        for i in 0..4 {
            assert!((inv[i] - sq[i]).abs() < 1e-6 * sq[i].abs());
        }
    }

    #[test]
    fn rotor_limits_apply() {
        let m = FullModel::new(QuadrotorParams::paper(), 0.0);
        let w = m.clamp_rotor_speeds([-5.0, 1.0e12, 100.0, 0.0]);
        assert_eq!(w, [0.0, 1500.0, 10.0, 0.0]);
    }
}
