//! What defines an environment: [`EnvConfig`] (scenario, task, action mode and scales, randomisation, expert
//! settings) and its validation, which names the offending field.

use serde::{Deserialize, Serialize};

use crate::env::render::RenderConfig;
use crate::env::world::WorldConfig;
use crate::error::{Error, Result};
use crate::expert::ExpertSettings;
use crate::model::ModelConfig;
use crate::params::QuadrotorParams;
use crate::rate_loop::RateLoopGains;
use crate::scenario::Scenario;
use crate::task::{self, TaskConfig};

/// How actions drive the plant.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum ActionMode {
    /// Normalised thrust and angular accelerations (default).
    #[default]
    #[serde(alias = "thrust-accel")]
    ThrustAccel,
    /// Normalised rotor speeds (models with rotors only).
    #[serde(alias = "rotor-speeds")]
    RotorSpeeds,
    /// Each motor's thrust as a fraction of its maximum, the Crazyflie firmware's `controlModeForce`
    /// (`normalizedForces[i]` in 0..1; models with rotors only).
    MotorForces,
    /// Collective thrust and body-rate setpoints (CTBR), tracked by the rate loop of
    /// [`ActionScaling::rate_loop`] at the physics rate (models with rotors only).
    BodyRates,
    /// A correction on top of AF-PD-SMC.
    Residual,
    /// The PD-SMC gains, per channel.
    Gains,
}

impl ActionMode {
    /// Action dimension.
    pub fn size(self) -> usize {
        match self {
            Self::Gains => 12,
            _ => 4,
        }
    }

    /// What an action `a` in [−1, 1]^n does in this mode with the scales `s` (for the docs of the envs).
    pub fn describe(self, s: &ActionScaling) -> String {
        match self {
            Self::ThrustAccel => format!(
                "u3 = m g (1 + a0), clamped to the thrust limits; u4..u6 = {} rad/s² · a1..a3",
                s.max_angular_accel_radps2
            ),
            Self::RotorSpeeds => format!(
                "models with rotors only (model = full or rigid_body): Ω_i = Ω_hover (1 + {} a_i), Ω_hover of the \
                 vehicle as designed",
                s.rotor_speed_range
            ),
            Self::BodyRates => format!(
                "models with rotors only: u3 = m g (1 + a0), clamped to the thrust limits; body-rate setpoints \
                 (ω_x, ω_y, ω_z) = {} rad/s · a1..a3 (body axes x forward, y left, z up), tracked by the \
                 Crazyflie firmware's rate PID at the physics rate",
                s.max_body_rate_radps
            ),
            Self::MotorForces => "models with rotors only: rotor i's thrust b Ω_i² = f_i b Ω_max² with \
                 f_i = (1 + a_i) / 2 in [0, 1] (the Crazyflie firmware's controlModeForce normalizedForces), \
                 Ω_max of the vehicle as designed"
                .to_string(),
            Self::Residual => format!(
                "AF-PD-SMC's command + ({} m g · a0, {} rad/s² · a1..a3)",
                s.residual_thrust_fraction, s.residual_angular_accel_radps2
            ),
            Self::Gains => format!(
                "PD-SMC gains k_p = M (1 + {r} a_c), k_d = M (1 + {r} a_(6+c)) for x, y, z, θ, φ, ψ (M the nominal gain)",
                r = s.gain_range
            ),
        }
    }

    /// Whether an action sets each rotor (`rotor_speeds`, `motor_forces`): models with rotors only.
    pub fn commands_rotors(self) -> bool {
        matches!(
            self,
            Self::RotorSpeeds | Self::MotorForces | Self::BodyRates
        )
    }

    /// The snake_case name, as the `action_mode` option spells it.
    pub fn name(self) -> &'static str {
        match self {
            Self::ThrustAccel => "thrust_accel",
            Self::RotorSpeeds => "rotor_speeds",
            Self::MotorForces => "motor_forces",
            Self::BodyRates => "body_rates",
            Self::Residual => "residual",
            Self::Gains => "gains",
        }
    }

    /// Whether the mode runs an expert inside every step (`residual`, `gains`).
    pub fn hosts_expert(self) -> bool {
        matches!(self, Self::Residual | Self::Gains)
    }
}

/// Scales of the action modes.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ActionScaling {
    /// |u4..u6| at |a| = 1 in `thrust-accel`, rad/s². Default 20.
    pub max_angular_accel_radps2: f64,
    /// Residual thrust at |a0| = 1, as a fraction of m g. Default 0.2.
    pub residual_thrust_fraction: f64,
    /// Residual angular acceleration at |a| = 1, rad/s². Default 5.
    pub residual_angular_accel_radps2: f64,
    /// Relative gain range of the `gains` mode: k ∈ M [1 − r, 1 + r]. Default 0.5.
    pub gain_range: f64,
    /// Relative rotor-speed range of `rotor-speeds` around hover. Default 0.5.
    pub rotor_speed_range: f64,
    /// |ω| setpoint at |a| = 1 in `body_rates`, rad/s, per body axis. Default 6 (about 344 °/s) \[E\].
    pub max_body_rate_radps: f64,
    /// The rate loop of `body_rates`. Default [`RateLoopGains::crazyflie_firmware`].
    pub rate_loop: RateLoopGains,
}

impl Default for ActionScaling {
    fn default() -> Self {
        Self {
            max_angular_accel_radps2: 20.0,
            residual_thrust_fraction: 0.2,
            residual_angular_accel_radps2: 5.0,
            gain_range: 0.5,
            rotor_speed_range: 0.5,
            max_body_rate_radps: 6.0,
            rate_loop: RateLoopGains::crazyflie_firmware(),
        }
    }
}

/// A vehicle drawn per episode between the scenario's (fraction 0) and `toward` (fraction 1), with
/// [`QuadrotorParams::blend`]: size-like quantities geometrically, so that a draw between a 27 g Crazyflie and a
/// 1.5 kg vehicle is as likely to land below 200 g as above. This is the vehicle as designed: the experts and the
/// action scales are told it (an operator knows the vehicle they fly), while the other randomisation (inertia,
/// thrust and torque factors, motor time constant, drag) perturbs it further without telling them.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct VehicleBlend {
    /// The vehicle at fraction 1.
    pub toward: QuadrotorParams,
    /// The fraction drawn uniformly from [low, high], within [0, 1].
    pub fraction_range: [f64; 2],
}

/// Domain randomisation and the start-state spread, drawn per episode.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Randomisation {
    /// Plant mass drawn uniformly from [lo, hi] kg; `None` keeps the scenario's. The experts and the action
    /// scaling keep assuming the scenario's mass.
    pub mass_range_kg: Option<[f64; 2]>,
    /// Factor on the drag coefficients drawn uniformly from [lo, hi]; `None` keeps them.
    pub drag_scale_range: Option<[f64; 2]>,
    /// Uniform spread of the start position, ±m per axis (a perturbed start, not sensor noise). Default 0.
    pub start_position_spread_m: f64,
    /// Uniform spread of the start velocity, ±m/s per axis. Default 0.
    pub start_velocity_spread_mps: f64,
    /// Uniform spread of the start θ, φ, ψ, ±rad. Default 0.
    pub start_attitude_spread_rad: f64,
    /// A further uniform spread of the start yaw ψ alone, ±rad (the yaw task's start away from the reference's
    /// yaw, as the paper's scenarios start at ψ = 0 under ψ_d = π/3). Default 0.
    pub start_yaw_spread_rad: f64,
    /// Draw a new reference (random family) and wind seed every episode. Default false.
    pub resample_seeds: bool,
    /// Full model: factor on each principal inertia, drawn per axis from [lo, hi], the three redrawn (up to 64
    /// times, then the episode's reset fails naming the inertia) until they satisfy the rigid-body triangle
    /// inequality. Default none.
    pub inertia_scale_range: Option<[f64; 2]>,
    /// Full model: factor on the arm length, from [lo, hi]. Default none.
    pub arm_length_scale_range: Option<[f64; 2]>,
    /// Full model: factor on the rotor thrust factor b, from [lo, hi]. Default none.
    pub thrust_factor_scale_range: Option<[f64; 2]>,
    /// Full model: factor on the rotor drag-torque factor d, from [lo, hi]. Default none.
    pub torque_factor_scale_range: Option<[f64; 2]>,
    /// Full model: factor on the highest rotor speed, from [lo, hi]. Default none.
    pub max_rotor_speed_scale_range: Option<[f64; 2]>,
    /// Full model: the motor time constant drawn from [lo, hi] s (0 <= lo <= hi) instead of the scenario's.
    /// Default none.
    pub motor_time_constant_range_secs: Option<[f64; 2]>,
    /// Full model: the vehicle itself drawn between the scenario's and another (see [`VehicleBlend`]); drawn
    /// first, from a stream of its own. Excludes `mass_range_kg` (an absolute mass). Default none.
    pub vehicle_blend: Option<VehicleBlend>,
}

impl Randomisation {
    /// The actuator and inertia ranges with their config paths (the factors; the time constant is separate).
    pub fn actuator_factors(&self) -> [(&'static str, Option<[f64; 2]>); 5] {
        [
            (
                "randomisation.inertia_scale_range",
                self.inertia_scale_range,
            ),
            (
                "randomisation.arm_length_scale_range",
                self.arm_length_scale_range,
            ),
            (
                "randomisation.thrust_factor_scale_range",
                self.thrust_factor_scale_range,
            ),
            (
                "randomisation.torque_factor_scale_range",
                self.torque_factor_scale_range,
            ),
            (
                "randomisation.max_rotor_speed_scale_range",
                self.max_rotor_speed_scale_range,
            ),
        ]
    }

    /// Whether any actuator or inertia parameter is drawn.
    pub fn any_actuator(&self) -> bool {
        self.actuator_factors().iter().any(|(_, r)| r.is_some())
            || self.motor_time_constant_range_secs.is_some()
    }
}

/// A delay in control steps: fixed (`2`), or drawn uniformly per episode from `[low, high]` (`[0, 3]`).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
#[serde(untagged)]
pub enum DelaySteps {
    /// The same delay every episode.
    Fixed(u32),
    /// Drawn per episode, uniformly over the integers low..=high.
    Range([u32; 2]),
}

/// The message of every malformed delay.
const DELAY_EXPECTED: &str = "a number of control steps (an integer >= 0) or [low, high] of them";

impl<'de> Deserialize<'de> for DelaySteps {
    fn deserialize<D: serde::Deserializer<'de>>(d: D) -> std::result::Result<Self, D::Error> {
        struct Visitor;
        impl<'de> serde::de::Visitor<'de> for Visitor {
            type Value = DelaySteps;
            fn expecting(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
                f.write_str(DELAY_EXPECTED)
            }
            fn visit_u64<E: serde::de::Error>(self, v: u64) -> std::result::Result<DelaySteps, E> {
                u32::try_from(v)
                    .map(DelaySteps::Fixed)
                    .map_err(|_| E::custom(format!("{v} is too large; expected {DELAY_EXPECTED}")))
            }
            fn visit_i64<E: serde::de::Error>(self, v: i64) -> std::result::Result<DelaySteps, E> {
                u64::try_from(v)
                    .map_err(|_| E::custom(format!("{v} is negative; expected {DELAY_EXPECTED}")))
                    .and_then(|v| self.visit_u64(v))
            }
            fn visit_seq<A: serde::de::SeqAccess<'de>>(
                self,
                mut seq: A,
            ) -> std::result::Result<DelaySteps, A::Error> {
                let mut bound = |which: &str| -> std::result::Result<u32, A::Error> {
                    let v: Option<i64> = seq.next_element()?;
                    let v = v.ok_or_else(|| {
                        serde::de::Error::custom(format!(
                            "no {which} bound; expected {DELAY_EXPECTED}"
                        ))
                    })?;
                    u32::try_from(v).map_err(|_| {
                        serde::de::Error::custom(format!(
                            "{which} bound {v} is negative or too large"
                        ))
                    })
                };
                let lo = bound("low")?;
                let hi = bound("high")?;
                if seq.next_element::<serde::de::IgnoredAny>()?.is_some() {
                    return Err(serde::de::Error::custom(format!(
                        "more than two bounds; expected {DELAY_EXPECTED}"
                    )));
                }
                Ok(DelaySteps::Range([lo, hi]))
            }
        }
        d.deserialize_any(Visitor)
    }
}

impl Default for DelaySteps {
    fn default() -> Self {
        Self::Fixed(0)
    }
}

impl DelaySteps {
    /// `[low, high]` (equal when fixed).
    pub fn bounds(self) -> [u32; 2] {
        match self {
            Self::Fixed(k) => [k, k],
            Self::Range(r) => r,
        }
    }

    /// The largest delay it can draw.
    pub fn max(self) -> u32 {
        self.bounds()[1]
    }
}

/// Action and observation delays, seeded per env like every other draw. A delayed action reaches the plant
/// `action_steps` control steps after the policy gave it (until then the plant gets the neutral action, all
/// zeros); a delayed observation is the one of `observation_steps` control steps before (the first ones repeat
/// the reset observation). In `residual` and `gains` mode the env's expert sees the observed state too (the
/// state, reference and time of `observation_steps` control steps before), as do the experts of
/// `expert_action`. Rewards and terminations use the true state. Default: no delay.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Delays {
    /// Action delay, control steps. Default 0.
    pub action_steps: DelaySteps,
    /// Observation delay, control steps. Default 0.
    pub observation_steps: DelaySteps,
}

impl Delays {
    /// Whether any delay can be drawn above 0.
    pub fn any(&self) -> bool {
        self.action_steps.max() > 0 || self.observation_steps.max() > 0
    }
}

/// A sensor model of what the policy observes: the observation is computed from a measured state = true state +
/// per-episode bias + white noise (Gaussian, independent per component and step), with a rate bias that also
/// walks randomly (an IMU-like gyro: b(t + dt) = b(t) + σ_walk √dt ξ per control step). Drawn from each env's
/// own noise stream, seeded by its episode seed and separate from its other draws. The hosted expert sees the
/// same measured state; rewards and terminations use the true one. Every field defaults to 0 (off).
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct SensorModel {
    /// White noise on the position, m (standard deviation per axis). Default 0.
    pub position_noise_std_m: f64,
    /// White noise on the velocity, m/s. Default 0.
    pub velocity_noise_std_mps: f64,
    /// White noise on θ, φ, ψ, rad. Default 0.
    pub attitude_noise_std_rad: f64,
    /// White noise on the attitude rates, rad/s. Default 0.
    pub rate_noise_std_radps: f64,
    /// Per-episode bias of the position, m (standard deviation of its draw). Default 0.
    pub position_bias_std_m: f64,
    /// Per-episode bias of θ, φ, ψ, rad. Default 0.
    pub attitude_bias_std_rad: f64,
    /// Per-episode bias of the rates at the episode's start, rad/s. Default 0.
    pub rate_bias_std_radps: f64,
    /// Random walk of the rate bias, rad/s per √s. Default 0.
    pub rate_bias_walk_radps_per_sqrt_s: f64,
}

impl SensorModel {
    /// The fields with their config paths.
    pub fn fields(&self) -> [(&'static str, f64); 8] {
        [
            ("sensor.position_noise_std_m", self.position_noise_std_m),
            ("sensor.velocity_noise_std_mps", self.velocity_noise_std_mps),
            ("sensor.attitude_noise_std_rad", self.attitude_noise_std_rad),
            ("sensor.rate_noise_std_radps", self.rate_noise_std_radps),
            ("sensor.position_bias_std_m", self.position_bias_std_m),
            ("sensor.attitude_bias_std_rad", self.attitude_bias_std_rad),
            ("sensor.rate_bias_std_radps", self.rate_bias_std_radps),
            (
                "sensor.rate_bias_walk_radps_per_sqrt_s",
                self.rate_bias_walk_radps_per_sqrt_s,
            ),
        ]
    }

    /// Whether any part is on.
    pub fn any(&self) -> bool {
        self.fields().iter().any(|(_, v)| *v != 0.0)
    }
}

/// Everything that defines an environment.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct EnvConfig {
    /// Plant, rates, reference, wind; `duration_secs` is the episode length.
    pub scenario: Scenario,
    /// Observation, reward and termination settings.
    #[serde(default)]
    pub task: TaskConfig,
    /// Action mode. Default `thrust_accel`.
    #[serde(default)]
    pub action_mode: ActionMode,
    /// Action scales.
    #[serde(default)]
    pub action_scaling: ActionScaling,
    /// Per-episode randomisation. Default none.
    #[serde(default)]
    pub randomisation: Randomisation,
    /// Start on the reference (its position, velocity and yaw at t = 0) instead of the scenario's initial
    /// state. Default false.
    #[serde(default)]
    pub start_at_reference: bool,
    /// What the expert source is told (the PD-SMC gain spread).
    #[serde(default)]
    pub expert: ExpertSettings,
    /// Action and observation delays. Default none.
    #[serde(default)]
    pub delays: Delays,
    /// The sensor model of the observation. Default off.
    #[serde(default)]
    pub sensor: SensorModel,
    /// How frames are drawn (`render()`); no effect on the episode. Default: no rendering.
    #[serde(default)]
    pub render: RenderConfig,
    /// The world of several drones around this drone ([`crate::env::world`]); one drone alone by default.
    #[serde(default, skip_serializing_if = "WorldConfig::is_single")]
    pub world: WorldConfig,
}

/// An [`EnvConfig`] that has passed [`EnvConfig::validate`]. Only [`EnvConfig::validated`] makes one, so an env
/// built from it ([`QuadEnv::from_valid`](crate::QuadEnv::from_valid),
/// [`VecQuadEnv::from_valid`](crate::VecQuadEnv::from_valid)) does not check it again: the options layer
/// validates once, with its errors in the user's option names, and hands this on.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct ValidConfig(EnvConfig);

impl ValidConfig {
    /// The config.
    pub fn config(&self) -> &EnvConfig {
        &self.0
    }

    /// The config, given back.
    pub fn into_inner(self) -> EnvConfig {
        self.0
    }

    /// The config of one drone of the world, and the world: what a world's batch of single-drone envs is built
    /// from (the drone's config stays valid: the world was checked with it).
    pub fn split_world(mut self) -> (ValidConfig, WorldConfig) {
        let world = std::mem::take(&mut self.0.world);
        (self, world)
    }
}

impl std::ops::Deref for ValidConfig {
    type Target = EnvConfig;

    fn deref(&self) -> &EnvConfig {
        &self.0
    }
}

pub(crate) fn check(field: &str, value: f64, ok: bool, reason: &str) -> Result<()> {
    if value.is_finite() && ok {
        Ok(())
    } else {
        Err(Error::InvalidConfig {
            field: field.into(),
            reason: format!("{value} {reason}"),
        })
    }
}

impl EnvConfig {
    /// A config of `scenario` with every other setting at its default.
    pub fn new(scenario: Scenario) -> Self {
        Self {
            scenario,
            task: TaskConfig::default(),
            action_mode: ActionMode::default(),
            action_scaling: ActionScaling::default(),
            randomisation: Randomisation::default(),
            start_at_reference: false,
            expert: ExpertSettings::default(),
            delays: Delays::default(),
            sensor: SensorModel::default(),
            render: RenderConfig::default(),
            world: WorldConfig::default(),
        }
    }

    /// Action dimension.
    pub fn action_size(&self) -> usize {
        self.action_mode.size()
    }

    /// Observation dimension.
    pub fn observation_size(&self) -> usize {
        self.task.observation_size(self.action_size())
    }

    /// This config, checked ([`Self::validate`]) and marked as such.
    ///
    /// # Errors
    /// As [`Self::validate`].
    pub fn validated(self) -> Result<ValidConfig> {
        self.validate()?;
        Ok(ValidConfig(self))
    }

    /// Checks the whole config.
    ///
    /// # Errors
    /// [`Error::InvalidConfig`], [`Error::InvalidMode`] or a scenario error, naming the field.
    pub fn validate(&self) -> Result<()> {
        self.scenario.validate()?;
        self.render.validate()?;
        self.world.validate(self)?;
        if self.action_mode.commands_rotors() && self.scenario.model == ModelConfig::Reduced {
            return Err(Error::InvalidMode {
                field: "action_mode".into(),
                value: self.action_mode.name().into(),
                allowed: format!(
                    "thrust_accel, residual, gains ({} needs model type \"full\" or \"rigid_body\")",
                    self.action_mode.name()
                ),
            });
        }
        let s = &self.action_scaling;
        for (name, v) in [
            (
                "action_scaling.max_angular_accel_radps2",
                s.max_angular_accel_radps2,
            ),
            (
                "action_scaling.residual_thrust_fraction",
                s.residual_thrust_fraction,
            ),
            (
                "action_scaling.residual_angular_accel_radps2",
                s.residual_angular_accel_radps2,
            ),
            ("action_scaling.gain_range", s.gain_range),
            ("action_scaling.rotor_speed_range", s.rotor_speed_range),
        ] {
            check(name, v, v > 0.0, "must be finite and > 0")?;
        }
        check(
            "action_scaling.gain_range",
            s.gain_range,
            s.gain_range < 1.0,
            "must be < 1 so gains stay positive",
        )?;
        let r = &self.randomisation;
        let mut ranges = vec![
            ("randomisation.mass_range_kg", r.mass_range_kg),
            ("randomisation.drag_scale_range", r.drag_scale_range),
        ];
        ranges.extend(r.actuator_factors());
        for (name, range) in ranges {
            if let Some([lo, hi]) = range {
                check(
                    name,
                    lo,
                    hi.is_finite() && lo > 0.0 && hi >= lo,
                    &format!("(low, with high {hi}) needs 0 < low <= high"),
                )?;
            }
        }
        if let Some([lo, hi]) = r.motor_time_constant_range_secs {
            check(
                "randomisation.motor_time_constant_range_secs",
                lo,
                hi.is_finite() && lo >= 0.0 && hi >= lo,
                &format!("(low, with high {hi}) needs 0 <= low <= high, s"),
            )?;
        }
        if let Some(blend) = &r.vehicle_blend {
            let [lo, hi] = blend.fraction_range;
            check(
                "randomisation.vehicle_blend.fraction_range",
                lo,
                hi.is_finite() && (0.0..=1.0).contains(&lo) && (lo..=1.0).contains(&hi),
                &format!("(low, with high {hi}) needs 0 <= low <= high <= 1"),
            )?;
            blend.toward.validate().map_err(|e| match e {
                Error::InvalidParameter {
                    field,
                    value,
                    reason,
                } => Error::InvalidParameter {
                    field: format!(
                        "randomisation.vehicle_blend.toward.{}",
                        field.trim_start_matches("params.")
                    ),
                    value,
                    reason,
                },
                other => other,
            })?;
            let (from, to) = (self.scenario.params.rotor_layout, blend.toward.rotor_layout);
            if from != to {
                return Err(Error::InvalidConfig {
                    field: "randomisation.vehicle_blend.toward.rotor_layout".into(),
                    reason: format!(
                        "is {:?} but params' is {:?}: only vehicles of one rotor layout blend (give toward \
                         rotor_layout = {:?}, as in dict(toward=dict(rotor_layout={:?}), ...))",
                        to.name(),
                        from.name(),
                        from.name(),
                        from.name()
                    ),
                });
            }
            if self.scenario.model == ModelConfig::Reduced {
                return Err(Error::InvalidConfig {
                    field: "randomisation.vehicle_blend".into(),
                    reason: "needs a model with rotors (model = \"full\" or \"rigid_body\"): the reduced model \
                             has no vehicle beyond its mass"
                        .into(),
                });
            }
            if r.mass_range_kg.is_some() {
                return Err(Error::InvalidConfig {
                    field: "randomisation.mass_range_kg".into(),
                    reason: "is an absolute mass and cannot be combined with vehicle_blend, which draws the \
                             vehicle (its mass included)"
                        .into(),
                });
            }
        }
        if self.task.observe_hover_thrust && self.scenario.model == ModelConfig::Reduced {
            return Err(Error::InvalidConfig {
                field: "task.observe_hover_thrust".into(),
                reason: "needs a model with rotors (model = \"full\" or \"rigid_body\"): the reduced model \
                         has no rotor thrust to compare the hover thrust with"
                    .into(),
            });
        }
        if self.scenario.model == ModelConfig::Reduced
            && let Some((name, _)) = r
                .actuator_factors()
                .into_iter()
                .chain([(
                    "randomisation.motor_time_constant_range_secs",
                    r.motor_time_constant_range_secs,
                )])
                .find(|(_, range)| range.is_some())
        {
            return Err(Error::InvalidConfig {
                field: name.into(),
                reason: "has no effect on the reduced model, which takes thrust and angular accelerations; \
                         use model = \"full\""
                    .into(),
            });
        }
        for (name, v) in [
            (
                "randomisation.start_position_spread_m",
                r.start_position_spread_m,
            ),
            (
                "randomisation.start_velocity_spread_mps",
                r.start_velocity_spread_mps,
            ),
            (
                "randomisation.start_attitude_spread_rad",
                r.start_attitude_spread_rad,
            ),
            ("randomisation.start_yaw_spread_rad", r.start_yaw_spread_rad),
        ] {
            check(name, v, v >= 0.0, "must be finite and >= 0")?;
        }
        let t = &self.task;
        check(
            "task.lookahead_dt_secs",
            t.lookahead_dt_secs,
            t.lookahead_dt_secs >= 0.0,
            "must be finite and >= 0 s",
        )?;
        check(
            "task.max_tilt_rad",
            t.max_tilt_rad,
            t.max_tilt_rad > 0.0 && t.max_tilt_rad <= std::f64::consts::PI,
            "must be in (0, pi] rad",
        )?;
        check(
            "task.max_position_error_m",
            t.max_position_error_m,
            t.max_position_error_m > 0.0,
            "must be finite and > 0 m",
        )?;
        check("task.ground_z_m", t.ground_z_m, true, "must be finite")?;
        if !(1..=task::MAX_ACTION_HISTORY).contains(&t.action_history) {
            return Err(Error::InvalidConfig {
                field: "task.action_history".into(),
                reason: format!(
                    "{} must be in 1..={} (the observation's last actions, newest first)",
                    t.action_history,
                    task::MAX_ACTION_HISTORY
                ),
            });
        }
        if t.lookahead_steps > task::MAX_LOOKAHEAD_STEPS {
            return Err(Error::InvalidConfig {
                field: "task.lookahead_steps".into(),
                reason: format!(
                    "{} must be at most {} (the observation holds 3 values per point)",
                    t.lookahead_steps,
                    task::MAX_LOOKAHEAD_STEPS
                ),
            });
        }
        let w = &t.reward;
        for (name, v) in [
            ("task.reward.tracking", w.tracking),
            ("task.reward.yaw", w.yaw),
            ("task.reward.effort", w.effort),
            ("task.reward.smoothness", w.smoothness),
            ("task.reward.alive", w.alive),
            ("task.reward.crash", w.crash),
        ] {
            check(name, v, true, "must be finite")?;
        }
        for (name, v) in self.sensor.fields() {
            check(name, v, v >= 0.0, "must be finite and >= 0")?;
        }
        let episode_steps = self.scenario.control_steps().max(1);
        for (name, delay) in [
            ("delays.action_steps", self.delays.action_steps),
            ("delays.observation_steps", self.delays.observation_steps),
        ] {
            let [lo, hi] = delay.bounds();
            if lo > hi {
                return Err(Error::InvalidConfig {
                    field: name.into(),
                    reason: format!("[{lo}, {hi}] needs low <= high"),
                });
            }
            if u64::from(hi) >= episode_steps {
                return Err(Error::InvalidConfig {
                    field: name.into(),
                    reason: format!(
                        "{hi} control steps is not shorter than the episode ({episode_steps} control steps)"
                    ),
                });
            }
        }
        self.expert.validate()
    }
}
