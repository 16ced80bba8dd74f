//! Physical parameters of the quadrotor, with the paper and OS4 presets.
//!
//! Conventions (see `../shared/paper/NOTES.md` §1): θ is **pitch** (rotation that drives x), φ is **roll** (drives
//! y), ψ is yaw. The rigid-body inertia is given about the body axes x (roll), y (pitch), z (yaw).

use nalgebra::{Matrix4, Vector3};
use serde::{Deserialize, Serialize};

use crate::error::{Error, Result};

/// Physical parameters. All SI: kg, m, s, N, rad.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct QuadrotorParams {
    /// Mass in kg. Default 1.5 (NOTES §1, \[E\]: the paper's Table 2 omits it).
    pub mass_kg: f64,
    /// Gravitational acceleration in m/s². Default 9.81.
    pub gravity_mps2: f64,
    /// Distance from the centre of mass to each rotor axis in m. Default 0.23 (paper Table 2).
    pub arm_length_m: f64,
    /// Principal inertia about body x (roll), y (pitch), z (yaw) in kg·m².
    /// Default (0.022 249 3, 0.022 261 1, 0.032 513 0), the paper's Table 2 decoded (NOTES §1).
    pub inertia_kg_m2: [f64; 3],
    /// Rotor thrust factor b in N·s²: thrust of rotor i is `b Ω_i²`. Default 1e-5 (paper Table 2).
    pub thrust_factor_n_s2: f64,
    /// Rotor drag-torque factor d in N·m·s²: reaction torque `d Ω_i²`. Default 9e-8 (NOTES §1: the printed
    /// 9e-6 gives d/b = 0.9 m, which is implausible).
    pub drag_torque_factor_n_m_s2: f64,
    /// Rotor inertia Jr in kg·m², for the rotor gyroscopic torque of the full model. Default 0 (not in the paper).
    pub rotor_inertia_kg_m2: f64,
    /// Translational drag coefficients Kx, Ky, Kz in N·s/m. Default (5.567e-4, 5.567e-4, 6.354e-4) \[S\].
    pub translational_drag_n_s_per_m: [f64; 3],
    /// Lower limit of the collective thrust u3 in N. Default 0.
    pub min_thrust_n: f64,
    /// Upper limit of the collective thrust u3 in N, or `None` for 3 m g. Default `None`.
    pub max_thrust_n: Option<f64>,
    /// Limit on the commanded tilt θ_d, φ_d in rad. Default 0.5 \[E\].
    pub max_tilt_rad: f64,
    /// Lowest rotor speed in rad/s (full model). Default 0.
    pub min_rotor_speed_radps: f64,
    /// Highest rotor speed in rad/s (full model). Default 1500, which with b = 1e-5 allows 4 · 22.5 N = 6.1 m g.
    pub max_rotor_speed_radps: f64,
}

impl Default for QuadrotorParams {
    fn default() -> Self {
        Self::paper()
    }
}

impl QuadrotorParams {
    /// The paper's quadrotor (NOTES §1), m = 1.5 kg.
    pub fn paper() -> Self {
        Self {
            mass_kg: 1.5,
            gravity_mps2: 9.81,
            arm_length_m: 0.23,
            inertia_kg_m2: [0.022_249_3, 0.022_261_1, 0.032_513_0],
            thrust_factor_n_s2: 1.0e-5,
            drag_torque_factor_n_m_s2: 9.0e-8,
            rotor_inertia_kg_m2: 0.0,
            translational_drag_n_s_per_m: [5.567e-4, 5.567e-4, 6.354e-4],
            min_thrust_n: 0.0,
            max_thrust_n: None,
            max_tilt_rad: 0.5,
            min_rotor_speed_radps: 0.0,
            max_rotor_speed_radps: 1500.0,
        }
    }

    /// Bouabdallah's OS4 (public parameter table \[S\]): m = 0.65 kg, l = 0.23 m, Ix = Iy = 7.5e-3,
    /// Iz = 1.3e-2 kg·m², b = 3.13e-5 N·s², d = 7.5e-7 N·m·s², Jr = 6e-5 kg·m².
    pub fn os4() -> Self {
        Self {
            mass_kg: 0.65,
            inertia_kg_m2: [7.5e-3, 7.5e-3, 1.3e-2],
            thrust_factor_n_s2: 3.13e-5,
            drag_torque_factor_n_m_s2: 7.5e-7,
            rotor_inertia_kg_m2: 6.0e-5,
            max_rotor_speed_radps: 700.0,
            ..Self::paper()
        }
    }

    /// The paper preset with another mass (for the 1.0 / 2.0 kg robustness runs).
    #[must_use]
    pub fn with_mass(mut self, mass_kg: f64) -> Self {
        self.mass_kg = mass_kg;
        self
    }

    /// Weight m g in N, the hover thrust.
    pub fn hover_thrust_n(&self) -> f64 {
        self.mass_kg * self.gravity_mps2
    }

    /// Upper thrust limit in N: `max_thrust_n`, or 3 m g when unset.
    pub fn max_thrust_limit_n(&self) -> f64 {
        self.max_thrust_n.unwrap_or(3.0 * self.hover_thrust_n())
    }

    /// Inverse inertia (1/Ixx, 1/Iyy, 1/Izz) in 1/(kg·m²).
    pub fn inverse_inertia(&self) -> Vector3<f64> {
        Vector3::from(self.inertia_kg_m2).map(f64::recip)
    }

    /// Per-rotor hover speed in rad/s: `sqrt(m g / (4 b))`.
    pub fn hover_rotor_speed_radps(&self) -> f64 {
        (self.hover_thrust_n() / (4.0 * self.thrust_factor_n_s2)).sqrt()
    }

    /// The allocation matrix A with `[u3, τ_θ, τ_φ, τ_ψ]ᵀ = A [Ω1², Ω2², Ω3², Ω4²]ᵀ` (see [`crate::model::full`]).
    pub fn allocation_matrix(&self) -> Matrix4<f64> {
        let b = self.thrust_factor_n_s2;
        let lb = self.arm_length_m * b;
        let d = self.drag_torque_factor_n_m_s2;
        #[rustfmt::skip]
        let a = Matrix4::new(
            b,   b,   b,   b,
            lb,  0.0, -lb, 0.0,
            0.0, -lb, 0.0, lb,
            d,   -d,  d,   -d,
        );
        a
    }

    /// Checks every field; the error names the first bad one.
    ///
    /// # Errors
    /// [`Error::InvalidParameter`] for a non-finite, non-positive or inconsistent value.
    pub fn validate(&self) -> Result<()> {
        let bad = |field: &str, value: f64, reason: &'static str| {
            Err(Error::InvalidParameter {
                field: format!("params.{field}"),
                value,
                reason,
            })
        };
        let positive = [
            ("mass_kg", self.mass_kg),
            ("gravity_mps2", self.gravity_mps2),
            ("arm_length_m", self.arm_length_m),
            ("inertia_kg_m2[0]", self.inertia_kg_m2[0]),
            ("inertia_kg_m2[1]", self.inertia_kg_m2[1]),
            ("inertia_kg_m2[2]", self.inertia_kg_m2[2]),
            ("thrust_factor_n_s2", self.thrust_factor_n_s2),
            ("drag_torque_factor_n_m_s2", self.drag_torque_factor_n_m_s2),
            ("max_tilt_rad", self.max_tilt_rad),
            ("max_rotor_speed_radps", self.max_rotor_speed_radps),
        ];
        for (field, value) in positive {
            if !value.is_finite() {
                return bad(field, value, "must be finite");
            }
            if value <= 0.0 {
                return bad(field, value, "must be > 0");
            }
        }
        let non_negative = [
            ("rotor_inertia_kg_m2", self.rotor_inertia_kg_m2),
            (
                "translational_drag_n_s_per_m[0]",
                self.translational_drag_n_s_per_m[0],
            ),
            (
                "translational_drag_n_s_per_m[1]",
                self.translational_drag_n_s_per_m[1],
            ),
            (
                "translational_drag_n_s_per_m[2]",
                self.translational_drag_n_s_per_m[2],
            ),
            ("min_thrust_n", self.min_thrust_n),
            ("min_rotor_speed_radps", self.min_rotor_speed_radps),
        ];
        for (field, value) in non_negative {
            if !value.is_finite() {
                return bad(field, value, "must be finite");
            }
            if value < 0.0 {
                return bad(field, value, "must be >= 0");
            }
        }
        let [ix, iy, iz] = self.inertia_kg_m2;
        if ix > iy + iz || iy > ix + iz || iz > ix + iy {
            return bad(
                "inertia_kg_m2",
                ix.max(iy).max(iz),
                "violates the triangle inequality of a rigid body",
            );
        }
        if self.max_tilt_rad >= std::f64::consts::FRAC_PI_2 {
            return bad("max_tilt_rad", self.max_tilt_rad, "must be < pi/2");
        }
        let max_thrust = self.max_thrust_limit_n();
        if !max_thrust.is_finite() || max_thrust <= self.min_thrust_n {
            return bad(
                "max_thrust_n",
                max_thrust,
                "must be finite and > min_thrust_n",
            );
        }
        if max_thrust < self.hover_thrust_n() {
            return bad(
                "max_thrust_n",
                max_thrust,
                "must be >= m g so the vehicle can hover",
            );
        }
        if self.max_rotor_speed_radps <= self.min_rotor_speed_radps {
            return bad(
                "max_rotor_speed_radps",
                self.max_rotor_speed_radps,
                "must be > min_rotor_speed_radps",
            );
        }
        if self.max_rotor_speed_radps < self.hover_rotor_speed_radps() {
            return bad(
                "max_rotor_speed_radps",
                self.max_rotor_speed_radps,
                "must be >= the hover rotor speed",
            );
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn presets_are_valid() {
        QuadrotorParams::paper().validate().unwrap();
        QuadrotorParams::os4().validate().unwrap();
    }

    #[test]
    fn derived_quantities() {
        let p = QuadrotorParams::paper();
        assert!((p.hover_thrust_n() - 14.715).abs() < 1e-12);
        assert!((p.max_thrust_limit_n() - 3.0 * 14.715).abs() < 1e-12);
        assert!((p.inverse_inertia()[2] - 1.0 / 0.032_513).abs() < 1e-9);
    }

    #[test]
    fn every_invalid_field_is_named() {
        type Edit = fn(&mut QuadrotorParams);
        let cases: [(&str, Edit); 12] = [
            ("params.mass_kg", |p| p.mass_kg = 0.0),
            ("params.mass_kg", |p| p.mass_kg = f64::NAN),
            ("params.gravity_mps2", |p| p.gravity_mps2 = -9.81),
            ("params.arm_length_m", |p| p.arm_length_m = f64::INFINITY),
            ("params.inertia_kg_m2[1]", |p| p.inertia_kg_m2[1] = 0.0),
            ("params.inertia_kg_m2", |p| {
                p.inertia_kg_m2 = [0.22, 0.02, 0.03];
            }),
            ("params.thrust_factor_n_s2", |p| p.thrust_factor_n_s2 = 0.0),
            ("params.translational_drag_n_s_per_m[2]", |p| {
                p.translational_drag_n_s_per_m[2] = -1.0;
            }),
            ("params.max_tilt_rad", |p| p.max_tilt_rad = 2.0),
            ("params.max_thrust_n", |p| p.max_thrust_n = Some(1.0)),
            ("params.max_rotor_speed_radps", |p| {
                p.max_rotor_speed_radps = 100.0;
            }),
            ("params.min_thrust_n", |p| p.min_thrust_n = -1.0),
        ];
        for (field, edit) in cases {
            let mut p = QuadrotorParams::paper();
            edit(&mut p);
            match p.validate() {
                Err(Error::InvalidParameter { field: f, .. }) => assert_eq!(f, field),
                other => panic!("{field}: expected InvalidParameter, got {other:?}"),
            }
        }
    }
}
