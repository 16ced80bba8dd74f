//! The full rigid-body model (paper Eq. 1, docs/paper.md §1).
//!
//! Translation is the same as the reduced model with `u3 = b Σ Ω_i²`. Rotation is
//! `J η̈ = τ − C(η, η̇) η̇` with η = (θ, φ, ψ), a constant diagonal J and the gyroscopic term written as
//! [`FullModel::coriolis_torque`] (the common Bouabdallah form, body rates ≈ Euler rates).
//!
//! **Rotor layouts** ([`RotorLayout`], a parameter of the vehicle). In the paper's angle convention positive
//! pitch θ tilts the thrust towards −x and positive roll φ towards +y; a clockwise rotor (seen from above)
//! pushes the body counter-clockwise, +ψ.
//!
//! `+` (the paper's Fig. 1): rotor 1 at +x (front), 2 at +y (left), 3 at −x (rear), 4 at −y (right); 1 and 3
//! spin clockwise, 2 and 4 counter-clockwise:
//!
//! ```text
//! u3  = b (Ω1² + Ω2² + Ω3² + Ω4²)
//! τ_θ = l b (Ω1² − Ω3²)        (front up: nose up, thrust tilts back)
//! τ_φ = l b (Ω4² − Ω2²)        (right up: thrust tilts left)
//! τ_ψ = d (Ω1² − Ω2² + Ω3² − Ω4²)
//! ```
//!
//! `×` (the Crazyflie's, its firmware's motor order M1..M4): 1 front-right, 2 rear-right, 3 rear-left,
//! 4 front-left, each `a = l/√2` along both body axes; 1 and 3 spin counter-clockwise, 2 and 4 clockwise:
//!
//! ```text
//! u3  = b (Ω1² + Ω2² + Ω3² + Ω4²)
//! τ_θ = a b (Ω1² + Ω4² − Ω2² − Ω3²)     (front pair up)
//! τ_φ = a b (Ω1² + Ω2² − Ω3² − Ω4²)     (right pair up)
//! τ_ψ = d (Ω2² + Ω4² − Ω1² − Ω3²)
//! ```
//!
//! The firmware's body frame is the same (x forward, y left, z up) with its roll and pitch torques about +x and
//! +y, so `torqueX = −τ_φ`, `torqueY = −τ_θ` and `torqueZ = τ_ψ`.
//!
//! The inertia in η order is `J_η = diag(Iyy, Ixx, Izz)`: θ (pitch) turns about body y, φ (roll) about body x.
//! The motors optionally follow their commands with a first-order lag; rotor speeds are clamped to their limits.

use crate::integrator::{Integrator, OdeState};
use crate::math::sin_cos;
use crate::model::{Dynamics, integrate};
use crate::params::{Mixer, QuadrotorParams, RotorLayout};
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
    /// with the rotor angular momentum `h_r` along body z: `Jr (−Ω1 + Ω2 − Ω3 + Ω4)` for `+`, `Jr (Ω1 − Ω2 + Ω3 − Ω4)`
    /// for `×` (the counter-clockwise rotors' momentum less the clockwise ones').
    pub fn coriolis_torque(
        &self,
        attitude_rate_radps: [f64; 3],
        rotor_speeds_radps: &[f64; 4],
    ) -> [f64; 3] {
        let [ix, iy, iz] = self.params.inertia_kg_m2;
        let [dth, dph, dps] = attitude_rate_radps;
        let h_r = self.rotor_momentum_z(rotor_speeds_radps);
        [
            -(iz - ix) * dph * dps - dph * h_r,
            -(iy - iz) * dth * dps + dth * h_r,
            -(ix - iy) * dph * dth,
        ]
    }

    /// The rotors' angular momentum along body z, kg·m²/s: `Jr` times the counter-clockwise rotors' speeds less
    /// the clockwise ones' (`−Ω1 + Ω2 − Ω3 + Ω4` for `+`, `Ω1 − Ω2 + Ω3 − Ω4` for `×`).
    pub fn rotor_momentum_z(&self, rotor_speeds_radps: &[f64; 4]) -> f64 {
        let [w1, w2, w3, w4] = *rotor_speeds_radps;
        self.params.rotor_inertia_kg_m2
            * match self.params.rotor_layout {
                RotorLayout::Plus => -w1 + w2 - w3 + w4,
                RotorLayout::Cross => w1 - w2 + w3 - w4,
            }
    }

    /// Thrust and η-torques `(u3, τ_θ, τ_φ, τ_ψ)` produced by rotor speeds.
    pub fn thrust_and_torques(&self, rotor_speeds_radps: &[f64; 4]) -> [f64; 4] {
        let p = &self.params;
        let sq = rotor_speeds_radps.map(|w| w * w);
        let thrust = p.thrust_factor_n_s2 * (sq[0] + sq[1] + sq[2] + sq[3]);
        let d = p.drag_torque_factor_n_m_s2;
        match p.rotor_layout {
            RotorLayout::Plus => {
                let lb = p.arm_length_m * p.thrust_factor_n_s2;
                [
                    thrust,
                    lb * (sq[0] - sq[2]),
                    lb * (sq[3] - sq[1]),
                    d * (sq[0] - sq[1] + sq[2] - sq[3]),
                ]
            }
            RotorLayout::Cross => {
                let ab = p.rotor_lever_m() * p.thrust_factor_n_s2;
                [
                    thrust,
                    ab * ((sq[0] + sq[3]) - (sq[1] + sq[2])),
                    ab * ((sq[0] + sq[1]) - (sq[2] + sq[3])),
                    d * ((sq[1] + sq[3]) - (sq[0] + sq[2])),
                ]
            }
        }
    }

    /// The mixer: squared rotor speeds Ω_i² (rad²/s², possibly negative) that produce `(u3, τ_θ, τ_φ, τ_ψ)`
    /// exactly; the inverse of [`Self::thrust_and_torques`] in Ω².
    pub fn mix(&self, thrust_and_torques: [f64; 4]) -> [f64; 4] {
        let p = &self.params;
        let [u3, t_th, t_ph, t_ps] = thrust_and_torques;
        let c = u3 / (4.0 * p.thrust_factor_n_s2);
        let yaw = t_ps / (4.0 * p.drag_torque_factor_n_m_s2);
        match p.rotor_layout {
            RotorLayout::Plus => {
                let pitch = t_th / (2.0 * p.arm_length_m * p.thrust_factor_n_s2);
                let roll = t_ph / (2.0 * p.arm_length_m * p.thrust_factor_n_s2);
                [
                    c + pitch + yaw,
                    c - roll - yaw,
                    c - pitch + yaw,
                    c + roll - yaw,
                ]
            }
            RotorLayout::Cross => {
                let pitch = t_th / (4.0 * p.rotor_lever_m() * p.thrust_factor_n_s2);
                let roll = t_ph / (4.0 * p.rotor_lever_m() * p.thrust_factor_n_s2);
                [
                    c + pitch + roll - yaw,
                    c - pitch + roll + yaw,
                    c - pitch - roll - yaw,
                    c + pitch - roll + yaw,
                ]
            }
        }
    }

    /// The rotor speeds the vehicle's mixer ([`QuadrotorParams::mixer`]) gives for `(u3, τ_θ, τ_φ, τ_ψ)`:
    /// [`Self::mix`] then the limits (`direct`), or thrust and tilt first and as much of the yaw torque as the
    /// limits leave room for (`yaw_last`).
    pub fn rotor_speeds_for(&self, thrust_and_torques: [f64; 4]) -> [f64; 4] {
        let full = self.mix(thrust_and_torques);
        if self.params.mixer == Mixer::Direct {
            return self.clamp_rotor_speeds(full);
        }
        let [u3, t_th, t_ph, _] = thrust_and_torques;
        let tilt = self.mix([u3, t_th, t_ph, 0.0]);
        let lo = self.params.min_rotor_speed_radps.powi(2);
        let hi = self.params.max_rotor_speed_radps.powi(2);
        if tilt.iter().any(|q| !(lo..=hi).contains(q)) {
            return self.clamp_rotor_speeds(tilt);
        }
        // The largest share k in [0, 1] of each rotor's yaw part that keeps every rotor within its limits.
        let mut k: f64 = 1.0;
        for (q, w2) in tilt.iter().zip(full) {
            let yaw = w2 - q;
            if yaw > 0.0 {
                k = k.min((hi - q) / yaw);
            } else if yaw < 0.0 {
                k = k.min((lo - q) / yaw);
            }
        }
        let k = k.max(0.0);
        self.clamp_rotor_speeds(std::array::from_fn(|i| tilt[i] + k * (full[i] - tilt[i])))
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
        self.rotor_command_from_rates(state.attitude_rate_radps, input)
    }

    /// [`Self::rotor_command_from_virtual`] at the attitude rates `rates` (η order, rad/s), the only part of
    /// the state it reads.
    pub fn rotor_command_from_rates(&self, rates: [f64; 3], input: &PlantInput) -> [f64; 4] {
        let j = self.inertia_eta_kg_m2();
        let u = input.angular_accel_radps2;
        let estimate = if self.params.rotor_inertia_kg_m2 > 0.0 {
            let c0 = self.coriolis_torque(rates, &[0.0; 4]);
            self.rotor_speeds_for([
                input.thrust_n,
                j[0] * u[0] + c0[0],
                j[1] * u[1] + c0[1],
                j[2] * u[2] + c0[2],
            ])
        } else {
            [0.0; 4]
        };
        let c = self.coriolis_torque(rates, &estimate);
        self.rotor_speeds_for([
            input.thrust_n,
            j[0] * u[0] + c[0],
            j[1] * u[1] + c[1],
            j[2] * u[2] + c[2],
        ])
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
    fn the_cross_mixer_round_trips_and_matches_the_allocation_matrix() {
        let m = FullModel::new(QuadrotorParams::crazyflie(), 0.0);
        let hover = m.params.hover_thrust_n();
        let wrench = [hover, 2.0e-5, -1.5e-5, 3.0e-7];
        let sq = m.mix(wrench);
        assert!(sq.iter().all(|&w2| w2 > 0.0), "{sq:?}");
        let back = m.thrust_and_torques(&sq.map(f64::sqrt));
        for i in 0..4 {
            assert!(
                (back[i] - wrench[i]).abs() < 1e-12 * (1.0 + wrench[i].abs()),
                "{i}: {back:?}"
            );
        }
        let via_matrix = m.params.allocation_matrix() * Vector4::from(sq);
        for i in 0..4 {
            assert!(
                (via_matrix[i] - wrench[i]).abs() < 1e-12 * (1.0 + wrench[i].abs()),
                "{i}"
            );
        }
    }

    #[test]
    fn hover_speeds_are_equal_in_both_layouts() {
        for params in [QuadrotorParams::paper(), QuadrotorParams::crazyflie()] {
            let m = FullModel::new(params, 0.0);
            let sq = m.mix([m.params.hover_thrust_n(), 0.0, 0.0, 0.0]);
            let expected = m.params.hover_rotor_speed_radps().powi(2);
            for w2 in sq {
                assert!((w2 - expected).abs() < 1e-9 * expected, "{sq:?}");
            }
        }
    }

    /// The firmware's `powerDistributionForceTorque` per motor, in signs: for a positive roll torque about +x
    /// (`torqueX`) M3 and M4 speed up and M1 and M2 slow down; pitch about +y (`torqueY`) M2 and M3; yaw about +z
    /// (`torqueZ`) M2 and M4. quadgym's τ_φ and τ_θ are the opposite torques, τ_ψ the same.
    #[test]
    fn the_cross_mixer_spins_the_motors_as_the_crazyflie_firmware_does() {
        let m = FullModel::new(QuadrotorParams::crazyflie(), 0.0);
        let hover = m.params.hover_thrust_n();
        let change = |wrench: [f64; 4]| {
            let base = m.mix([hover, 0.0, 0.0, 0.0]);
            let sq = m.mix(wrench);
            std::array::from_fn::<f64, 4, _>(|i| (sq[i] - base[i]).signum())
        };
        let torque_x = 1.0e-5;
        assert_eq!(change([hover, 0.0, -torque_x, 0.0]), [-1.0, -1.0, 1.0, 1.0]);
        assert_eq!(change([hover, -torque_x, 0.0, 0.0]), [-1.0, 1.0, 1.0, -1.0]);
        assert_eq!(change([hover, 0.0, 0.0, 1.0e-7]), [-1.0, 1.0, -1.0, 1.0]);
        // The firmware's magnitudes: each motor's force changes by torque / (4 · 0.707106781 · ARM_LENGTH).
        let sq = m.mix([hover, 0.0, -torque_x, 0.0]);
        let force = |i: usize| m.params.thrust_factor_n_s2 * sq[i];
        // The firmware's own literal and ARM_LENGTH, as it writes them.
        #[allow(clippy::approx_constant)]
        let firmware = 0.25 / (0.707_106_781 * 0.046) * torque_x;
        assert!((force(2) - hover / 4.0 - firmware).abs() < 1e-9 * hover);
        assert!((force(0) - hover / 4.0 + firmware).abs() < 1e-9 * hover);
    }

    #[test]
    fn at_saturation_the_yaw_last_mixer_cuts_only_yaw() {
        for params in [QuadrotorParams::paper(), QuadrotorParams::crazyflie()] {
            let mut m = FullModel::new(params, 0.0);
            m.params.mixer = Mixer::YawLast;
            let hover = m.params.hover_thrust_n();
            let d = m.params.drag_torque_factor_n_m_s2;
            let hi = m.params.max_rotor_speed_radps.powi(2);
            // Far more yaw than the rotors give, beside a pitch and roll torque they can give.
            let demand = [
                1.2 * hover,
                0.05 * hover * m.params.rotor_lever_m(),
                -0.03 * hover * m.params.rotor_lever_m(),
                10.0 * d * hi,
            ];
            let got = m.thrust_and_torques(&m.rotor_speeds_for(demand));
            for i in 0..3 {
                assert!(
                    (got[i] - demand[i]).abs() < 1e-9 * (1.0 + demand[i].abs()),
                    "{i}: {got:?} vs {demand:?}"
                );
            }
            assert!(got[3] > 0.0 && got[3] < demand[3], "yaw {got:?}");
            // Some rotor sits at a limit: the yaw is as large as the limits allow.
            let w = m.rotor_speeds_for(demand);
            assert!(
                w.iter()
                    .any(|&s| (s - m.params.max_rotor_speed_radps).abs() < 1e-6 || s.abs() < 1e-6),
                "{w:?}"
            );
            // The direct mixer, on the same demand, misses the tilt torques.
            m.params.mixer = Mixer::Direct;
            let direct = m.thrust_and_torques(&m.rotor_speeds_for(demand));
            assert!(
                (direct[1] - demand[1]).abs() > 1e-3 * demand[1].abs(),
                "{direct:?}"
            );
            // Within the limits the two mixers agree.
            let small = [hover, 0.0, 0.0, 0.01 * d * hi];
            let a = m.rotor_speeds_for(small);
            m.params.mixer = Mixer::YawLast;
            let b = m.rotor_speeds_for(small);
            for i in 0..4 {
                assert!((a[i] - b[i]).abs() < 1e-9 * a[i], "{a:?} {b:?}");
            }
        }
    }

    #[test]
    fn rotor_limits_apply() {
        let m = FullModel::new(QuadrotorParams::paper(), 0.0);
        let w = m.clamp_rotor_speeds([-5.0, 1.0e12, 100.0, 0.0]);
        assert_eq!(w, [0.0, 1500.0, 10.0, 0.0]);
    }
}
