//! The expert controllers behind one [`Controller`] trait.
//!
//! All four share one cascade ([`Cascade`], docs/paper.md §2), in this order inside every control call:
//!
//! 1. altitude: ν_z from the channel law, then `u3 = m (ν_z + g + a3 ż) / max(cosθ cosφ, 0.5)`, clamped to the
//!    thrust limits (a_i = K_i / m is the *known* drag; the wind stays unknown);
//! 2. position: ν_x, ν_y from the channel law plus the drag terms a1 ẋ, a2 ẏ, then
//!    `θ_d = −asin(clamp(m ν_x / u3, ±sin 0.5))` and `φ_d = asin(clamp(m ν_y / (u3 cos θ_d), ±sin 0.5))`
//!    (with [`NominalModel::yaw_aware_tilt`], (ν_x, ν_y) is first rotated by −ψ into the yaw frame);
//! 3. attitude: θ̇_d, φ̇_d by a low-passed finite difference (τ = 0.02 s, starting at 0), then
//!    u4 = ν_θ, u5 = ν_φ, u6 = ν_ψ (the yaw error is wrapped to (−π, π]).
//!
//! Only the channel law differs: [`smc::SmcLaw`], [`pd_smc::PdSmcLaw`] (hard switching, A-PD-SMC; or fuzzy,
//! AF-PD-SMC) and [`pid::PidLaw`].

pub mod pd_smc;
pub mod pid;
pub mod smc;

use std::f64::consts::PI;

use quadgym_env_core::{PlantInput, QuadrotorParams, RefSample, State};
use serde::{Deserialize, Serialize};

use crate::error::{Error, Result};

pub use pd_smc::{ChannelGains, FuzzyScaling, PdSmcConfig, PdSmcGains, PdSmcLaw};
pub use pid::{PidConfig, PidGains, PidLaw};
pub use smc::{SmcConfig, SmcLaw};

pub use quadgym_env_core::expert::{CHANNEL_NAMES, Channel, ChannelInternals, Internals};

/// A controller: `reset`, a control call, and its internals.
pub trait Controller {
    /// Short name (`smc`, `a-pd-smc`, `af-pd-smc`, `pid`).
    fn name(&self) -> &'static str;
    /// Forgets all internal state (filters, integrators).
    fn reset(&mut self);
    /// The plant input for `state` and `reference` at `t_secs`.
    ///
    /// # Errors
    /// [`Error::NonFiniteInput`] for a non-finite state or reference, [`Error::NonFiniteCommand`] if the result
    /// would not be finite. A failed call leaves the controller's state unchanged.
    fn control(&mut self, t_secs: f64, state: &State, reference: &RefSample) -> Result<PlantInput>;
    /// The internals of the last successful control call.
    fn internals(&self) -> &Internals;
}

/// What a controller assumes about the plant (it never sees the true parameters or the wind).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct NominalModel {
    /// Assumed mass m, kg. Default 1.5.
    pub mass_kg: f64,
    /// g, m/s². Default 9.81.
    pub gravity_mps2: f64,
    /// Known drag K (N·s/m) for the a_i = K_i / m terms. Default the paper preset's.
    pub translational_drag_n_s_per_m: [f64; 3],
    /// Thrust limits for u3, N. Default [0, 3 m g].
    pub thrust_limits_n: [f64; 2],
    /// Limit on θ_d, φ_d, rad. Default 0.5.
    pub max_tilt_rad: f64,
    /// Floor on cosθ cosφ in the u3 law. Default 0.5.
    pub min_tilt_cosine: f64,
    /// Time constant of the θ̇_d, φ̇_d derivative filter, s. Default 0.02.
    pub derivative_filter_secs: f64,
    /// Rotate the horizontal demand (ν_x, ν_y) by −ψ into the yaw frame before the tilt law. The paper's law
    /// ignores the yaw, as its model does; a rigid body's thrust turns with the yaw (`R = Rz(ψ) Rx(−φ) Ry(−θ)`),
    /// so away from ψ = 0 it needs this. Default false (the paper).
    #[serde(default)]
    pub yaw_aware_tilt: bool,
}

impl Default for NominalModel {
    fn default() -> Self {
        Self::from_params(&QuadrotorParams::paper())
    }
}

impl NominalModel {
    /// The nominal model of a parameter set.
    pub fn from_params(p: &QuadrotorParams) -> Self {
        Self {
            mass_kg: p.mass_kg,
            gravity_mps2: p.gravity_mps2,
            translational_drag_n_s_per_m: p.translational_drag_n_s_per_m,
            thrust_limits_n: [p.min_thrust_n, p.max_thrust_limit_n()],
            max_tilt_rad: p.max_tilt_rad,
            min_tilt_cosine: 0.5,
            derivative_filter_secs: 0.02,
            yaw_aware_tilt: false,
        }
    }

    /// Checks the values.
    ///
    /// # Errors
    /// [`Error::InvalidConfig`] naming the field.
    pub fn validate(&self) -> Result<()> {
        let checks = [
            ("nominal.mass_kg", self.mass_kg, self.mass_kg > 0.0),
            (
                "nominal.gravity_mps2",
                self.gravity_mps2,
                self.gravity_mps2 > 0.0,
            ),
            (
                "nominal.max_tilt_rad",
                self.max_tilt_rad,
                self.max_tilt_rad > 0.0 && self.max_tilt_rad < PI / 2.0,
            ),
            (
                "nominal.min_tilt_cosine",
                self.min_tilt_cosine,
                self.min_tilt_cosine > 0.0 && self.min_tilt_cosine <= 1.0,
            ),
            (
                "nominal.derivative_filter_secs",
                self.derivative_filter_secs,
                self.derivative_filter_secs >= 0.0,
            ),
            (
                "nominal.thrust_limits_n[0]",
                self.thrust_limits_n[0],
                self.thrust_limits_n[0] >= 0.0,
            ),
            (
                "nominal.thrust_limits_n[1]",
                self.thrust_limits_n[1],
                self.thrust_limits_n[1] > self.thrust_limits_n[0],
            ),
        ];
        for (field, value, ok) in checks {
            if !(value.is_finite() && ok) {
                return Err(Error::InvalidConfig {
                    field: field.into(),
                    value,
                    reason: "out of range",
                });
            }
        }
        for (i, k) in self.translational_drag_n_s_per_m.iter().enumerate() {
            if !(k.is_finite() && *k >= 0.0) {
                return Err(Error::InvalidConfig {
                    field: format!("nominal.translational_drag_n_s_per_m[{i}]"),
                    value: *k,
                    reason: "must be finite and >= 0",
                });
            }
        }
        Ok(())
    }
}

/// A per-channel control law plugged into the [`Cascade`].
pub trait ChannelLaw {
    /// Controller name.
    fn name(&self) -> &'static str;
    /// Forgets internal state.
    fn reset(&mut self);
    /// ν and internals for `channel`, from e, ė and the reference's second derivative (0 where unknown).
    fn channel(
        &mut self,
        channel: Channel,
        error: f64,
        error_rate: f64,
        feedforward: f64,
        dt_secs: f64,
    ) -> ChannelInternals;
    /// The law's mutable state (e.g. PID integrators), saved before a call so a failed call can be undone.
    type Memory: Copy;
    /// Returns the mutable state.
    fn memory(&self) -> Self::Memory;
    /// Restores a state returned by [`Self::memory`].
    fn restore(&mut self, memory: Self::Memory);
}

/// The shared cascade: altitude → tilt commands → attitude. See the module docs.
#[derive(Clone, Debug)]
pub struct Cascade<L: ChannelLaw> {
    nominal: NominalModel,
    law: L,
    /// (t, θ_d, φ_d) of the previous call.
    previous: Option<(f64, f64, f64)>,
    pitch_rate_desired_radps: f64,
    roll_rate_desired_radps: f64,
    internals: Internals,
}

impl<L: ChannelLaw> Cascade<L> {
    /// A cascade with the given nominal model and law.
    ///
    /// # Errors
    /// [`Error::InvalidConfig`] for a bad nominal model.
    pub fn new(nominal: NominalModel, law: L) -> Result<Self> {
        nominal.validate()?;
        Ok(Self {
            nominal,
            law,
            previous: None,
            pitch_rate_desired_radps: 0.0,
            roll_rate_desired_radps: 0.0,
            internals: Internals::default(),
        })
    }

    /// The channel law.
    pub fn law(&self) -> &L {
        &self.law
    }

    /// The channel law, mutably (e.g. to set external gains).
    pub fn law_mut(&mut self) -> &mut L {
        &mut self.law
    }

    /// The nominal model.
    pub fn nominal(&self) -> &NominalModel {
        &self.nominal
    }

    fn compute(&mut self, t: f64, s: &State, r: &RefSample) -> PlantInput {
        let nm = &self.nominal;
        let m = nm.mass_kg;
        let a = nm.translational_drag_n_s_per_m.map(|k| k / m);
        let [x, y, z] = s.position_in_world_m;
        let [theta, phi, psi] = s.attitude_rad;
        let [vx, vy, vz] = s.velocity_in_world_mps;
        let [w_theta, w_phi, w_psi] = s.attitude_rate_radps;
        let p_d = r.position_in_world_m;
        let v_d = r.velocity_in_world_mps;
        let acc_d = r.acceleration_in_world_mps2;
        let dt = self.previous.map_or(0.0, |(t0, _, _)| (t - t0).max(0.0));

        // 1. Altitude.
        let cz = self
            .law
            .channel(Channel::Z, p_d[2] - z, v_d[2] - vz, acc_d[2], dt);
        let tilt_cos = (theta.cos() * phi.cos()).max(nm.min_tilt_cosine);
        let u3 = (m * (cz.command + nm.gravity_mps2 + a[2] * vz) / tilt_cos)
            .clamp(nm.thrust_limits_n[0], nm.thrust_limits_n[1]);

        // 2. Position → tilt commands (clamped arcsin arguments).
        let cx = self
            .law
            .channel(Channel::X, p_d[0] - x, v_d[0] - vx, acc_d[0], dt);
        let cy = self
            .law
            .channel(Channel::Y, p_d[1] - y, v_d[1] - vy, acc_d[1], dt);
        let max_sin = nm.max_tilt_rad.sin();
        let u3_safe = u3.max(1e-9);
        let (mut nu_x, mut nu_y) = (cx.command + a[0] * vx, cy.command + a[1] * vy);
        if nm.yaw_aware_tilt {
            let (sin_psi, cos_psi) = psi.sin_cos();
            (nu_x, nu_y) = (
                cos_psi * nu_x + sin_psi * nu_y,
                -sin_psi * nu_x + cos_psi * nu_y,
            );
        }
        let theta_d = -(m * nu_x / u3_safe).clamp(-max_sin, max_sin).asin();
        let phi_d = (m * nu_y / (u3_safe * theta_d.cos()))
            .clamp(-max_sin, max_sin)
            .asin();

        // 3. Filtered derivatives of the tilt commands.
        if let Some((_, theta_prev, phi_prev)) = self.previous
            && dt > 0.0
        {
            let alpha = dt / (nm.derivative_filter_secs + dt);
            self.pitch_rate_desired_radps +=
                alpha * ((theta_d - theta_prev) / dt - self.pitch_rate_desired_radps);
            self.roll_rate_desired_radps +=
                alpha * ((phi_d - phi_prev) / dt - self.roll_rate_desired_radps);
        }
        self.previous = Some((t, theta_d, phi_d));

        // 4. Attitude.
        let c_theta = self.law.channel(
            Channel::Pitch,
            theta_d - theta,
            self.pitch_rate_desired_radps - w_theta,
            0.0,
            dt,
        );
        let c_phi = self.law.channel(
            Channel::Roll,
            phi_d - phi,
            self.roll_rate_desired_radps - w_phi,
            0.0,
            dt,
        );
        let c_psi = self.law.channel(
            Channel::Yaw,
            wrap_angle(r.yaw_rad - psi),
            r.yaw_rate_radps - w_psi,
            r.yaw_accel_radps2,
            dt,
        );

        self.internals = Internals {
            channels: [cx, cy, cz, c_theta, c_phi, c_psi],
            pitch_desired_rad: theta_d,
            roll_desired_rad: phi_d,
            pitch_rate_desired_radps: self.pitch_rate_desired_radps,
            roll_rate_desired_radps: self.roll_rate_desired_radps,
        };
        PlantInput {
            thrust_n: u3,
            angular_accel_radps2: [c_theta.command, c_phi.command, c_psi.command],
        }
    }
}

/// A reference sample's components in the order the experts check them (and name the first non-finite one):
/// position, velocity, acceleration (world), yaw, yaw rate, yaw acceleration.
pub(crate) fn reference_components(r: &RefSample) -> [f64; 12] {
    let (p, v, a) = (
        r.position_in_world_m,
        r.velocity_in_world_mps,
        r.acceleration_in_world_mps2,
    );
    [
        p[0],
        p[1],
        p[2],
        v[0],
        v[1],
        v[2],
        a[0],
        a[1],
        a[2],
        r.yaw_rad,
        r.yaw_rate_radps,
        r.yaw_accel_radps2,
    ]
}

/// The experts' input check: the first non-finite component of the state, then of the reference
/// ([`reference_components`] order), then the time, as [`Error::NonFiniteInput`].
pub(crate) fn non_finite_input(
    controller: &'static str,
    t_secs: f64,
    state: &State,
    reference: &RefSample,
) -> Option<Error> {
    let bad_input = |what: &'static str, values: &[f64]| {
        values
            .iter()
            .position(|v| !v.is_finite())
            .map(|component| Error::NonFiniteInput {
                what,
                controller,
                component,
                value: values[component],
            })
    };
    bad_input("state", &state.to_array())
        .or_else(|| bad_input("reference", &reference_components(reference)))
        .or_else(|| bad_input("time", &[t_secs]))
}

/// Wraps an angle to (−π, π].
pub fn wrap_angle(a: f64) -> f64 {
    let w = (a + PI).rem_euclid(2.0 * PI) - PI;
    if w <= -PI { w + 2.0 * PI } else { w }
}

impl<L: ChannelLaw> Controller for Cascade<L> {
    fn name(&self) -> &'static str {
        self.law.name()
    }

    fn reset(&mut self) {
        self.law.reset();
        self.previous = None;
        self.pitch_rate_desired_radps = 0.0;
        self.roll_rate_desired_radps = 0.0;
        self.internals = Internals::default();
    }

    fn control(&mut self, t_secs: f64, state: &State, reference: &RefSample) -> Result<PlantInput> {
        let controller = self.law.name();
        if let Some(e) = non_finite_input(controller, t_secs, state, reference) {
            return Err(e);
        }
        let saved = (
            self.law.memory(),
            self.previous,
            self.pitch_rate_desired_radps,
            self.roll_rate_desired_radps,
            self.internals,
        );
        let u = self.compute(t_secs, state, reference);
        if let Some(index) = u.to_array().iter().position(|v| !v.is_finite()) {
            let memory;
            (
                memory,
                self.previous,
                self.pitch_rate_desired_radps,
                self.roll_rate_desired_radps,
                self.internals,
            ) = saved;
            self.law.restore(memory);
            return Err(Error::NonFiniteCommand {
                controller,
                index: index + 3,
                value: u.to_array()[index],
            });
        }
        Ok(u)
    }

    fn internals(&self) -> &Internals {
        &self.internals
    }
}

/// `sat(x)` = x clamped to [−1, 1].
#[inline]
pub fn sat(x: f64) -> f64 {
    x.clamp(-1.0, 1.0)
}

/// Names accepted by [`ControllerConfig::by_name`].
pub const CONTROLLER_NAMES: [&str; 4] = ["smc", "a-pd-smc", "af-pd-smc", "pid"];

/// Any expert's configuration (serde tag `type`), for TOML files and sweeps.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(tag = "type", rename_all = "kebab-case")]
pub enum ControllerConfig {
    /// Classical sliding mode (docs/paper.md §2).
    Smc(SmcConfig),
    /// Adaptive PD-SMC with hard switching (Eq. 18-19).
    APdSmc(PdSmcConfig),
    /// Adaptive fuzzy PD-SMC (section 3.3, Table 1).
    AfPdSmc(PdSmcConfig),
    /// Cascaded PID reference.
    Pid(PidConfig),
}

impl ControllerConfig {
    /// The default config of a controller by name, with the given gain spread (PD-SMC family only).
    ///
    /// # Errors
    /// [`Error::UnknownController`] listing the valid names.
    pub fn by_name(name: &str, gain_spread: f64) -> Result<Self> {
        let pd = PdSmcConfig {
            gain_spread,
            ..PdSmcConfig::default()
        };
        match name {
            "smc" => Ok(Self::Smc(SmcConfig::default())),
            "a-pd-smc" => Ok(Self::APdSmc(pd)),
            "af-pd-smc" => Ok(Self::AfPdSmc(pd)),
            "pid" => Ok(Self::Pid(PidConfig::default())),
            _ => Err(Error::UnknownController {
                name: name.into(),
                known: CONTROLLER_NAMES.join(", "),
            }),
        }
    }

    /// The controller's name.
    pub fn name(&self) -> &'static str {
        match self {
            Self::Smc(_) => "smc",
            Self::APdSmc(_) => "a-pd-smc",
            Self::AfPdSmc(_) => "af-pd-smc",
            Self::Pid(_) => "pid",
        }
    }

    /// Replaces the nominal model (e.g. to assume another mass).
    pub fn set_nominal(&mut self, nominal: NominalModel) {
        match self {
            Self::Smc(c) => c.nominal = nominal,
            Self::APdSmc(c) | Self::AfPdSmc(c) => c.nominal = nominal,
            Self::Pid(c) => c.nominal = nominal,
        }
    }

    /// Parses a TOML config.
    ///
    /// # Errors
    /// [`Error::Toml`] with the parser's line and column.
    pub fn from_toml_str(text: &str) -> Result<Self> {
        toml::from_str(text).map_err(|e| Error::Toml {
            message: e.to_string(),
        })
    }

    /// Builds the controller.
    ///
    /// # Errors
    /// [`Error::InvalidConfig`] naming the first bad field.
    pub fn build(&self) -> Result<ControllerKind> {
        Ok(match self {
            Self::Smc(c) => ControllerKind::Smc(Cascade::new(c.nominal.clone(), SmcLaw::new(c)?)?),
            Self::APdSmc(c) => ControllerKind::APdSmc(Cascade::new(
                c.nominal.clone(),
                PdSmcLaw::hard_switching(c)?,
            )?),
            Self::AfPdSmc(c) => {
                ControllerKind::AfPdSmc(Cascade::new(c.nominal.clone(), PdSmcLaw::fuzzy(c)?)?)
            }
            Self::Pid(c) => ControllerKind::Pid(Cascade::new(c.nominal.clone(), PidLaw::new(c)?)?),
        })
    }
}

/// A built expert: static dispatch over the four controllers.
#[derive(Clone, Debug)]
pub enum ControllerKind {
    /// SMC.
    Smc(Cascade<SmcLaw>),
    /// A-PD-SMC.
    APdSmc(Cascade<PdSmcLaw>),
    /// AF-PD-SMC.
    AfPdSmc(Cascade<PdSmcLaw>),
    /// Cascaded PID.
    Pid(Cascade<PidLaw>),
}

macro_rules! dispatch {
    ($self:ident, $c:ident => $e:expr) => {
        match $self {
            ControllerKind::Smc($c) => $e,
            ControllerKind::APdSmc($c) | ControllerKind::AfPdSmc($c) => $e,
            ControllerKind::Pid($c) => $e,
        }
    };
}

impl Controller for ControllerKind {
    fn name(&self) -> &'static str {
        dispatch!(self, c => c.name())
    }
    fn reset(&mut self) {
        dispatch!(self, c => c.reset());
    }
    fn control(&mut self, t_secs: f64, state: &State, reference: &RefSample) -> Result<PlantInput> {
        dispatch!(self, c => c.control(t_secs, state, reference))
    }
    fn internals(&self) -> &Internals {
        dispatch!(self, c => c.internals())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn wrap_angle_stays_in_range() {
        for k in -20..=20 {
            let a = f64::from(k) * 0.7;
            let w = wrap_angle(a);
            assert!(w > -PI && w <= PI);
            assert!(
                ((a - w) / (2.0 * PI))
                    .round()
                    .mul_add(-2.0 * PI, a - w)
                    .abs()
                    < 1e-9
            );
        }
        assert!((wrap_angle(PI) - PI).abs() < 1e-15);
        assert!((wrap_angle(-PI) - PI).abs() < 1e-15);
    }

    #[test]
    fn unknown_names_list_the_known_ones() {
        let e = ControllerConfig::by_name("lqr", 0.02).unwrap_err();
        assert!(
            e.to_string().contains("smc, a-pd-smc, af-pd-smc, pid"),
            "{e}"
        );
    }

    #[test]
    fn configs_round_trip_through_toml() {
        for name in CONTROLLER_NAMES {
            let c = ControllerConfig::by_name(name, 0.2).unwrap();
            let text = toml::to_string(&c).unwrap();
            assert_eq!(ControllerConfig::from_toml_str(&text).unwrap(), c, "{text}");
        }
        assert!(matches!(
            ControllerConfig::from_toml_str("type = \"smc\"\nbogus = 1\n"),
            Err(Error::Toml { .. })
        ));
    }
}
