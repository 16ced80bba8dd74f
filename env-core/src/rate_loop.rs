//! The body-rate loop of the `body_rates` action mode (`crate::env::ActionMode::BodyRates`): its gains, with the
//! Crazyflie firmware's defaults converted to SI, and its per-env state. The physics kernel runs it every
//! physics step; the env keeps one state per env and restarts it at every reset.

use serde::{Deserialize, Serialize};

use crate::params::QuadrotorParams;

/// The body-rate loop of the `body_rates` action mode: per body axis (x, y, z) a PID on the rate error
/// e = ω_sp − ω, run every physics step, whose output is an angular acceleration
/// α = clamp(k_p e + k_i ∫e + k_d ė, ±α_max) with ∫e clamped to ±`integral_limit_rad` and ė the difference of
/// the last two errors over the physics step (the first step after a reset takes ė = 0). The torque is then
/// J α, through the vehicle's mixer, as the virtual input of the other modes is.
///
/// This is the structure of the Crazyflie firmware's rate controller (`attitudeControllerCorrectRatePID` with the
/// PID of `src/modules/src/pid.c`: proportional, integral with a limit, derivative of the error, output clamped
/// to an int16), and [`Self::crazyflie_firmware`] converts its default gains into these SI units.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RateLoopGains {
    /// k_p per body axis, angular acceleration per rate error, 1/s.
    pub kp_per_s: [f64; 3],
    /// k_i per body axis, 1/s².
    pub ki_per_s2: [f64; 3],
    /// k_d per body axis (angular acceleration per rate-error change), dimensionless.
    pub kd: [f64; 3],
    /// Limit of |∫e| per body axis, rad.
    pub integral_limit_rad: [f64; 3],
    /// Limit of |α| per body axis, rad/s².
    pub max_angular_accel_radps2: [f64; 3],
    /// Cut-off of the first-order low-pass on the error's derivative, Hz (the firmware's rate-loop filter
    /// frequency, `ATTITUDE_ROLL_RATE_LPF_CUTOFF_FREQ` = 30 Hz).
    pub derivative_cutoff_hz: f64,
}

impl Default for RateLoopGains {
    fn default() -> Self {
        Self::crazyflie_firmware()
    }
}

/// The Crazyflie 2.x firmware's default rate-PID gains and integration limits (bitcraze/crazyflie-firmware
/// `2a18fc29`, `src/platform/interface/platform_defaults_cf2.h`: `PID_ROLL_RATE_KP` 250, `_KI` 500, `_KD` 2.5,
/// `_INTEGRATION_LIMIT` 33.3; pitch the same; yaw 120, 16.7, 0, 166.7), per (°/s) of rate error in motor
/// command counts (0..65535 per motor), roll, pitch, yaw.
pub const CRAZYFLIE_RATE_PID: [[f64; 4]; 3] = [
    [250.0, 500.0, 2.5, 33.3],
    [250.0, 500.0, 2.5, 33.3],
    [120.0, 16.7, 0.0, 166.7],
];

impl RateLoopGains {
    /// [`CRAZYFLIE_RATE_PID`] in SI units on the Crazyflie 2.0 preset ([`QuadrotorParams::crazyflie`]).
    ///
    /// The firmware's rate PID turns a rate error in °/s into motor command counts, which its legacy power
    /// distribution adds to the four motors (roll and pitch as ±r/2 per motor, yaw as ±y). Taking a count as
    /// 1/65535 of a motor's full thrust b Ω_max² (a linear map \[E\]; the firmware's is a fit in battery
    /// voltage), a roll or pitch count is a torque of √2 · k_T · l (four motors, each r/2 at a lever of l/√2) and
    /// a yaw count one of 4 · k_T · d/b, with k_T = b Ω_max² / 65535; divided by the inertia about that axis and
    /// multiplied by 180/π, the firmware's gains become angular accelerations per rad/s. The firmware's int16
    /// output limit becomes `max_angular_accel_radps2` and its integration limits (°·s of integrated error)
    /// radians. The gains are then kept as accelerations, so on another vehicle they give the same loop
    /// (the torque is J α of that vehicle).
    pub fn crazyflie_firmware() -> Self {
        let p = QuadrotorParams::crazyflie();
        let count_n = p.thrust_factor_n_s2 * p.max_rotor_speed_radps.powi(2) / 65_535.0;
        let torque_per_count = [
            std::f64::consts::SQRT_2 * count_n * p.arm_length_m,
            std::f64::consts::SQRT_2 * count_n * p.arm_length_m,
            4.0 * count_n * p.drag_torque_factor_n_m_s2 / p.thrust_factor_n_s2,
        ];
        let per_radps: [f64; 3] = std::array::from_fn(|i| {
            torque_per_count[i] / p.inertia_kg_m2[i] * 180.0 / std::f64::consts::PI
        });
        let pid = CRAZYFLIE_RATE_PID;
        Self {
            kp_per_s: std::array::from_fn(|i| pid[i][0] * per_radps[i]),
            ki_per_s2: std::array::from_fn(|i| pid[i][1] * per_radps[i]),
            kd: std::array::from_fn(|i| pid[i][2] * per_radps[i]),
            integral_limit_rad: std::array::from_fn(|i| pid[i][3].to_radians()),
            max_angular_accel_radps2: std::array::from_fn(|i| {
                f64::from(i16::MAX) * torque_per_count[i] / p.inertia_kg_m2[i]
            }),
            derivative_cutoff_hz: 30.0,
        }
    }
}

/// The state of one env's rate loop: the integrated rate error and the last error.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct RateLoopState {
    /// ∫e per body axis, rad.
    pub integral_rad: [f64; 3],
    /// The last rate error, rad/s; `None` right after a reset.
    pub previous_error_radps: Option<[f64; 3]>,
    /// The low-passed derivative of the error, rad/s².
    pub derivative_radps2: [f64; 3],
}

impl RateLoopState {
    /// One update over `dt_secs` at body rates `rate_radps` towards `setpoint_radps`: the angular acceleration
    /// per body axis, rad/s².
    pub fn update(
        &mut self,
        gains: &RateLoopGains,
        setpoint_radps: [f64; 3],
        rate_radps: [f64; 3],
        dt_secs: f64,
    ) -> [f64; 3] {
        let e: [f64; 3] = std::array::from_fn(|i| setpoint_radps[i] - rate_radps[i]);
        let previous = self.previous_error_radps.unwrap_or(e);
        self.previous_error_radps = Some(e);
        let blend = 1.0 - (-std::f64::consts::TAU * gains.derivative_cutoff_hz * dt_secs).exp();
        std::array::from_fn(|i| {
            let limit = gains.integral_limit_rad[i];
            self.integral_rad[i] = (self.integral_rad[i] + e[i] * dt_secs).clamp(-limit, limit);
            let de = (e[i] - previous[i]) / dt_secs;
            self.derivative_radps2[i] += blend * (de - self.derivative_radps2[i]);
            let top = gains.max_angular_accel_radps2[i];
            (gains.kp_per_s[i] * e[i]
                + gains.ki_per_s2[i] * self.integral_rad[i]
                + gains.kd[i] * self.derivative_radps2[i])
                .clamp(-top, top)
        })
    }
}

#[cfg(test)]
mod rate_loop_tests {
    use super::*;
    use crate::model::FullModel;

    /// A firmware rate-PID output of one count, spread as the firmware's legacy distribution spreads it (roll
    /// and pitch ±1/2 count per motor, yaw ±1), signed as its force-torque distribution (a positive roll raises
    /// M3 and M4, pitch M2 and M3, yaw M2 and M4), through the Crazyflie's `×` maps, is the torque the converted
    /// gains ask for per °/s of error: J α = that torque.
    #[test]
    fn the_converted_gains_give_the_firmwares_torque_per_count() {
        let p = QuadrotorParams::crazyflie();
        let m = FullModel::new(p.clone(), 0.0);
        let g = RateLoopGains::crazyflie_firmware();
        println!("the Crazyflie firmware's rate PID in SI: {g:?}");
        let hover = m.mix([p.hover_thrust_n(), 0.0, 0.0, 0.0]);
        let count_sq = p.max_rotor_speed_radps.powi(2) / 65_535.0; // Ω² of one count of thrust
        let kp_counts = CRAZYFLIE_RATE_PID.map(|row| row[0]);
        // (per-motor count changes of one count of output, the body axis it turns about)
        let cases = [
            ([-0.5, -0.5, 0.5, 0.5], 0),
            ([-0.5, 0.5, 0.5, -0.5], 1),
            ([-1.0, 1.0, -1.0, 1.0], 2),
        ];
        for (per_motor, axis) in cases {
            let speeds: [f64; 4] =
                std::array::from_fn(|i| (hover[i] + per_motor[i] * count_sq).sqrt());
            let [_, t_th, t_ph, t_ps] = m.thrust_and_torques(&speeds);
            let body = [-t_ph, -t_th, t_ps][axis];
            // kp per rad/s is kp per °/s times 180/π: one °/s of error gives kp_counts counts.
            let alpha_per_degps = g.kp_per_s[axis] * std::f64::consts::PI / 180.0;
            let want = p.inertia_kg_m2[axis] * alpha_per_degps / kp_counts[axis];
            assert!(
                (body - want).abs() < 1e-9 * want.abs(),
                "axis {axis}: {body} against {want}"
            );
        }
    }

    #[test]
    fn the_loop_clamps_its_integral_and_output_and_starts_without_a_derivative_kick() {
        let g = RateLoopGains::crazyflie_firmware();
        let mut s = RateLoopState::default();
        let first = s.update(&g, [0.1, 0.0, 0.0], [0.0; 3], 0.001);
        assert!((first[0] - (g.kp_per_s[0] * 0.1 + g.ki_per_s2[0] * 0.1 * 0.001)).abs() < 1e-9);
        for _ in 0..100_000 {
            s.update(&g, [100.0, 0.0, 0.0], [0.0; 3], 0.001);
        }
        assert_eq!(s.integral_rad[0], g.integral_limit_rad[0]);
        let out = s.update(&g, [100.0, 0.0, 0.0], [0.0; 3], 0.001);
        assert_eq!(out[0], g.max_angular_accel_radps2[0]);
    }
}
