//! The options of an environment as users write them (Python keyword arguments, or a JSON/TOML table), their
//! defaults, the presets of the registered ids, and their resolution into an [`EnvConfig`].
//!
//! This is the only place where an option, its default or a preset is defined: the Python package passes its
//! keyword arguments through [`resolve`] and builds nothing but the spaces and the arrays.
//!
//! **Resolution.** [`resolve`] starts from the preset's [`EnvOptions`], lays the given keys over it (an unknown
//! key is an error that lists the allowed ones), builds the [`EnvConfig`] and validates it. Every error names
//! the option the user wrote (`max_tilt`, `params.mass_kg`), never only an internal config path. An option that
//! would have no effect in the chosen configuration is an error too (a motor time constant with the reduced
//! model, Dryden settings without Dryden wind, `scenario` outside `paper-arc`, both `episode_secs` and
//! `max_episode_steps`).
//!
//! | preset | registered id | over the defaults |
//! |---|---|---|
//! | `custom` | – (`QuadgymEnv`) | nothing |
//! | `hover` | `quadgym/Hover-v0` | start spread 0.2 m, 0.2 m/s, 0.1 rad |
//! | `track` | `quadgym/Track-v0` | random reference, Dryden wind, 20 s, mass in [1.2, 1.8] kg, drag ×[0.5, 2], start spread 0.05 m |
//! | `paper-arc` | `quadgym/PaperArc-v0` | the paper's arc, 60 s, wind `paper-a` (`scenario = "b"`: `paper-b`), start at rest at the origin |
//! | `robust` | `quadgym/Robust-v0` | rigid body, `rotor_speeds`, vehicles from the Crazyflie to the paper's, their inertia, thrust and torque factors, motor lag and drag perturbed, delays 0-3, sensor noise and gyro bias, light Dryden wind, random reference, 4 past actions and the hover thrust fraction observed (see [`EnvOptions::preset`]) |

use serde::{Deserialize, Serialize};
use serde_json::{Map, Value};

use crate::env::{
    ActionMode, ActionScaling, DelaySteps, Delays, EnvConfig, Randomisation, SensorModel,
};
use crate::error::{Error, Result};
use crate::expert::ExpertSettings;
use crate::reference::RandomSmoothConfig;
use crate::task::{RewardWeights, TaskConfig};
use crate::{
    DrydenConfig, Integrator, ModelConfig, QuadrotorParams, ReferenceConfig, Scenario, State,
    WindConfig,
};

/// The presets, by name.
pub const PRESETS: [&str; 5] = ["custom", "hover", "track", "paper-arc", "robust"];

/// Options that were renamed, with their new names: an old name is an error that says what to write instead.
pub const RENAMED: [(&str, &str); 3] = [
    ("position_noise", "start_position_spread"),
    ("velocity_noise", "start_velocity_spread"),
    ("attitude_noise", "start_attitude_spread"),
];

/// Keys taken by [`resolve`] besides the fields of [`EnvOptions`].
pub const EXTRA_KEYS: [&str; 2] = ["max_episode_steps", "scenario"];

/// The plant model.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum ModelName {
    /// The paper's model (Eq. 2-3): u3..u6 act directly.
    Reduced,
    /// The paper's full model with rotors (Eq. 1; Euler angles with η̇ ≈ ω).
    Full,
    /// The true rigid-body model (quaternion attitude, body rates) on the same rotors.
    RigidBody,
}

/// The action modes by their option names.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum ActionModeName {
    /// See [`ActionMode::ThrustAccel`].
    ThrustAccel,
    /// See [`ActionMode::RotorSpeeds`].
    RotorSpeeds,
    /// See [`ActionMode::Residual`].
    Residual,
    /// See [`ActionMode::Gains`].
    Gains,
}

impl From<ActionModeName> for ActionMode {
    fn from(m: ActionModeName) -> Self {
        match m {
            ActionModeName::ThrustAccel => Self::ThrustAccel,
            ActionModeName::RotorSpeeds => Self::RotorSpeeds,
            ActionModeName::Residual => Self::Residual,
            ActionModeName::Gains => Self::Gains,
        }
    }
}

/// Every option of an environment, with its default. The field names are the keyword arguments of the Python
/// envs; [`OPTION_DOCS`] documents each for `help()`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct EnvOptions {
    /// `"reduced"` (default), `"full"` or `"rigid_body"`.
    pub model: ModelName,
    /// Motor time constant of the full model, s. Default 0 (no lag).
    pub motor_time_constant: f64,
    /// `"paper"` (default), `"os4"`, `"crazyflie"`, or a table of `QuadrotorParams` fields over the paper preset.
    pub params: Value,
    /// Physics step, s, in (0, 0.1]. Default 0.001.
    pub physics_dt: f64,
    /// Physics steps per control step. Default 10 (100 Hz control).
    pub control_decimation: u32,
    /// Episode length, s. Default 10.
    pub episode_secs: f64,
    /// `"hover"` (default), `"paper-arc"`, `"random"`, `"circle"`, `"helix"`, `"lemniscate"`, or a
    /// `ReferenceConfig` table.
    pub reference: Value,
    /// `"none"` (default), `"dryden"`, `"paper-a"`, `"paper-b"`, or a list of `WindConfig` tables.
    pub wind: Value,
    /// `DrydenConfig` fields for `wind = "dryden"`. Default none (the Dryden defaults).
    pub dryden: Option<DrydenConfig>,
    /// Plant mass drawn per episode from [low, high] kg. Default none (the preset's mass).
    pub mass_range: Option<[f64; 2]>,
    /// Factor on the drag drawn per episode from [low, high]. Default none.
    pub drag_scale_range: Option<[f64; 2]>,
    /// Uniform spread of the start position, ± m per axis. Default 0.
    pub start_position_spread: f64,
    /// Uniform spread of the start velocity, ± m/s per axis. Default 0.
    pub start_velocity_spread: f64,
    /// Uniform spread of the start θ, φ, ψ, ± rad. Default 0.
    pub start_attitude_spread: f64,
    /// Start on the reference (position, velocity, yaw at t = 0) rather than at rest at the origin. Default true.
    pub start_at_reference: bool,
    /// Look-ahead points of the reference in the observation. Default 3.
    pub lookahead_steps: usize,
    /// Spacing of the look-ahead points, s. Default 0.1.
    pub lookahead_dt: f64,
    /// `"thrust_accel"` (default), `"rotor_speeds"`, `"residual"` or `"gains"`.
    pub action_mode: ActionModeName,
    /// Reward weights (`tracking`, `effort`, `smoothness`, `alive`, `crash`). Default none (1, 0.05, 0.05, 0.5, 50).
    pub reward_weights: Option<RewardWeights>,
    /// Terminate when |θ| or |φ| exceeds this, rad. Default 1.2.
    pub max_tilt: f64,
    /// Terminate when the position error exceeds this, m. Default 5.
    pub max_position_error: f64,
    /// The PD-SMC experts' a/b/c gain spread, in [0, 1). Default 0.02.
    pub gain_spread: f64,
    /// Seed of the wind and reference when they are not drawn per episode. Default 0.
    pub scenario_seed: u64,
    /// Action delay, control steps: `k`, or `[low, high]` drawn per episode. Default 0.
    pub action_delay: DelaySteps,
    /// Observation delay, control steps: `k`, or `[low, high]` drawn per episode. Default 0.
    pub observation_delay: DelaySteps,
    /// The policy's last k actions in the observation, newest first. Default 1 (the previous action).
    pub action_history: usize,
    /// `SensorModel` fields (noise, biases, the rate bias walk). Default none (a perfect sensor).
    pub sensor: SensorModel,
    /// Full model: factor on each principal inertia, drawn per axis per episode from (low, high). Default none.
    pub inertia_scale_range: Option<[f64; 2]>,
    /// Full model: factor on the arm length drawn per episode. Default none.
    pub arm_length_scale_range: Option<[f64; 2]>,
    /// Full model: factor on the rotor thrust factor drawn per episode. Default none.
    pub thrust_factor_scale_range: Option<[f64; 2]>,
    /// Full model: factor on the rotor drag-torque factor drawn per episode. Default none.
    pub torque_factor_scale_range: Option<[f64; 2]>,
    /// Full model: factor on the highest rotor speed drawn per episode. Default none.
    pub max_rotor_speed_scale_range: Option<[f64; 2]>,
    /// Full model: (low, high) s, the motor time constant drawn per episode. Default none.
    pub motor_time_constant_range: Option<[f64; 2]>,
    /// Full model: `{"toward": <params>, "fraction_range": [low, high]}`, the vehicle drawn per episode between
    /// `params` and `toward` (a preset name or a table, like `params`). Default none.
    pub vehicle_blend: Option<Value>,
    /// End the observation with the plant's hover thrust as a fraction of its full rotor thrust, m g / (4 b
    /// Ω_max²). Default false.
    pub observe_hover_thrust: bool,
    /// The experts rotate the horizontal demand into the yaw frame before the tilt law (needed on the rigid
    /// body away from ψ = 0); off reproduces the paper, whose law ignores the yaw. Default false.
    pub yaw_aware_tilt: bool,
}

impl Default for EnvOptions {
    fn default() -> Self {
        Self {
            model: ModelName::Reduced,
            motor_time_constant: 0.0,
            params: Value::from("paper"),
            physics_dt: 0.001,
            control_decimation: 10,
            episode_secs: 10.0,
            reference: Value::from("hover"),
            wind: Value::from("none"),
            dryden: None,
            mass_range: None,
            drag_scale_range: None,
            start_position_spread: 0.0,
            start_velocity_spread: 0.0,
            start_attitude_spread: 0.0,
            start_at_reference: true,
            lookahead_steps: 3,
            lookahead_dt: 0.1,
            action_mode: ActionModeName::ThrustAccel,
            reward_weights: None,
            max_tilt: 1.2,
            max_position_error: 5.0,
            gain_spread: 0.02,
            scenario_seed: 0,
            action_delay: DelaySteps::default(),
            observation_delay: DelaySteps::default(),
            action_history: 1,
            sensor: SensorModel::default(),
            inertia_scale_range: None,
            arm_length_scale_range: None,
            thrust_factor_scale_range: None,
            torque_factor_scale_range: None,
            max_rotor_speed_scale_range: None,
            motor_time_constant_range: None,
            vehicle_blend: None,
            observe_hover_thrust: false,
            yaw_aware_tilt: false,
        }
    }
}

/// One line of documentation per option, in the order of [`EnvOptions`] (a test checks that every field has
/// one); `help(quadgym.QuadgymEnv)` shows them with the defaults.
pub const OPTION_DOCS: [(&str, &str); 36] = [
    (
        "model",
        "\"reduced\" (the paper's model), \"full\" (the paper's Eq. 1 with rotors) or \"rigid_body\" (quaternion rigid body with rotors)",
    ),
    (
        "motor_time_constant",
        "first-order motor lag of the full model, s; 0 = none",
    ),
    (
        "params",
        "\"paper\", \"os4\", \"crazyflie\" (Förster 2015), or a dict of QuadrotorParams fields over the paper preset",
    ),
    ("physics_dt", "physics step, s, in (0, 0.1]; RK4"),
    (
        "control_decimation",
        "physics steps per control step (the agent acts every k-th)",
    ),
    ("episode_secs", "episode length, s (truncation)"),
    (
        "reference",
        "\"hover\", \"paper-arc\", \"random\", \"circle\", \"helix\", \"lemniscate\", or a ReferenceConfig dict",
    ),
    (
        "wind",
        "\"none\", \"dryden\", \"paper-a\", \"paper-b\", or a list of WindConfig dicts",
    ),
    ("dryden", "DrydenConfig fields for wind=\"dryden\""),
    (
        "mass_range",
        "(low, high) kg: plant mass drawn per episode (the experts keep the nominal mass)",
    ),
    (
        "drag_scale_range",
        "(low, high): factor on the drag drawn per episode",
    ),
    (
        "start_position_spread",
        "uniform spread of the start position, ± m per axis (not sensor noise)",
    ),
    (
        "start_velocity_spread",
        "uniform spread of the start velocity, ± m/s per axis",
    ),
    (
        "start_attitude_spread",
        "uniform spread of the start θ, φ, ψ, ± rad",
    ),
    (
        "start_at_reference",
        "start on the reference at t = 0, else at rest at the origin",
    ),
    (
        "lookahead_steps",
        "reference look-ahead points in the observation (at most 1000)",
    ),
    ("lookahead_dt", "spacing of the look-ahead points, s"),
    (
        "action_delay",
        "control steps from the policy's action to the plant: k, or (low, high) drawn per episode",
    ),
    (
        "inertia_scale_range",
        "full model: factor on each principal inertia, drawn per axis per episode from (low, high)",
    ),
    (
        "arm_length_scale_range",
        "full model: factor on the arm length drawn per episode",
    ),
    (
        "thrust_factor_scale_range",
        "full model: factor on the rotor thrust factor drawn per episode",
    ),
    (
        "torque_factor_scale_range",
        "full model: factor on the rotor drag-torque factor drawn per episode",
    ),
    (
        "max_rotor_speed_scale_range",
        "full model: factor on the highest rotor speed drawn per episode",
    ),
    (
        "motor_time_constant_range",
        "full model: (low, high) s, the motor time constant drawn per episode",
    ),
    (
        "sensor",
        "dict of SensorModel fields: *_noise_std, *_bias_std and rate_bias_walk_radps_per_sqrt_s; all 0 (off)",
    ),
    (
        "action_history",
        "the policy's last k actions at the end of the observation, newest first (1..=64)",
    ),
    (
        "observation_delay",
        "control steps by which the observation (and the hosted expert's view) lags: k, or (low, high)",
    ),
    (
        "action_mode",
        "\"thrust_accel\", \"rotor_speeds\" (full model), \"residual\" or \"gains\"",
    ),
    (
        "reward_weights",
        "dict of tracking, effort, smoothness, alive, crash weights; None = (1, 0.05, 0.05, 0.5, 50)",
    ),
    (
        "max_tilt",
        "terminate when |θ| or |φ| exceeds this, rad, in (0, π]",
    ),
    (
        "max_position_error",
        "terminate when the position error exceeds this, m",
    ),
    (
        "gain_spread",
        "the PD-SMC experts' a/b/c gain spread, in [0, 1)",
    ),
    (
        "scenario_seed",
        "seed of the wind and reference when they are not drawn per episode",
    ),
    (
        "vehicle_blend",
        "dict(toward=<params>, fraction_range=(low, high)): the vehicle drawn per episode between params and toward (geometrically)",
    ),
    (
        "observe_hover_thrust",
        "end the observation with the plant's hover thrust over its full rotor thrust, m g / (4 b Ω_max²)",
    ),
    (
        "yaw_aware_tilt",
        "the experts' tilt law works in the yaw frame (needed on the rigid body away from ψ = 0; off = the paper)",
    ),
];

impl EnvOptions {
    /// The options of preset `name` (see [`PRESETS`]); `paper_scenario` is `"a"` or `"b"` for `paper-arc`.
    ///
    /// # Errors
    /// [`Error::InvalidOption`] for an unknown preset or scenario letter.
    pub fn preset(name: &str) -> Result<Self> {
        let base = Self::default();
        Ok(match name {
            "custom" => base,
            "hover" => Self {
                start_position_spread: 0.2,
                start_velocity_spread: 0.2,
                start_attitude_spread: 0.1,
                ..base
            },
            "track" => Self {
                reference: Value::from("random"),
                episode_secs: 20.0,
                wind: Value::from("dryden"),
                mass_range: Some([1.2, 1.8]),
                drag_scale_range: Some([0.5, 2.0]),
                start_position_spread: 0.05,
                ..base
            },
            "paper-arc" => Self {
                reference: Value::from("paper-arc"),
                episode_secs: 60.0,
                wind: Value::from("paper-a"),
                start_at_reference: false,
                ..base
            },
            "robust" => Self::robust(),
            other => {
                return Err(Error::InvalidOption {
                    key: "preset".into(),
                    message: format!("unknown preset {other:?}; allowed: {}", PRESETS.join(", ")),
                });
            }
        })
    }

    /// The `robust` preset (`quadgym/Robust-v0`), for policies meant to fly real vehicles. Over the defaults:
    ///
    /// - the rigid-body model in `rotor_speeds` mode (each rotor's speed around its vehicle's hover speed);
    /// - the vehicle drawn per episode from the Crazyflie 2.0 (`params = "crazyflie"`) to the paper's 1.5 kg
    ///   vehicle (`vehicle_blend`, fraction in [0, 1]), then perturbed without the experts being told: inertia
    ///   ×[0.8, 1.2] per axis, thrust factor ×[0.9, 1.1], torque factor ×[0.8, 1.2], drag ×[0.5, 2], motor time
    ///   constant in [0.01, 0.04] s \[E\];
    /// - action and observation delays each drawn from 0..=3 control steps (0-30 ms at 100 Hz);
    /// - sensor noise 5 mm, 0.02 m/s, 0.01 rad, 0.02 rad/s (white), biases 1 cm, 0.01 rad, 0.01 rad/s per
    ///   episode, a rate bias walk of 0.005 rad/s/√s \[E\] (a motion-capture position and an IMU attitude);
    /// - Dryden wind at W20 = 3 m/s with a force coefficient of 0.006 N·s²/m² (½ρ C_d A for a Crazyflie-sized
    ///   frontal area of 0.01 m², so the heavier vehicles feel relatively less) \[E\];
    /// - the random smooth reference, 10 s episodes, start spread 0.05 m;
    /// - the last 4 actions and the hover thrust fraction in the observation; the experts' tilt law in the yaw
    ///   frame (`yaw_aware_tilt`), since the rigid body couples yaw into translation.
    pub fn robust() -> Self {
        Self {
            model: ModelName::RigidBody,
            action_mode: ActionModeName::RotorSpeeds,
            params: Value::from("crazyflie"),
            vehicle_blend: Some(
                serde_json::json!({"toward": "paper", "fraction_range": [0.0, 1.0]}),
            ),
            inertia_scale_range: Some([0.8, 1.2]),
            thrust_factor_scale_range: Some([0.9, 1.1]),
            torque_factor_scale_range: Some([0.8, 1.2]),
            drag_scale_range: Some([0.5, 2.0]),
            motor_time_constant_range: Some([0.01, 0.04]),
            action_delay: DelaySteps::Range([0, 3]),
            observation_delay: DelaySteps::Range([0, 3]),
            sensor: SensorModel {
                position_noise_std_m: 0.005,
                velocity_noise_std_mps: 0.02,
                attitude_noise_std_rad: 0.01,
                rate_noise_std_radps: 0.02,
                position_bias_std_m: 0.01,
                attitude_bias_std_rad: 0.01,
                rate_bias_std_radps: 0.01,
                rate_bias_walk_radps_per_sqrt_s: 0.005,
            },
            wind: Value::from("dryden"),
            dryden: Some(DrydenConfig {
                wind_speed_at_6m_mps: 3.0,
                force_coefficient_n_s2_per_m2: 0.006,
                ..DrydenConfig::default()
            }),
            reference: Value::from("random"),
            start_position_spread: 0.05,
            action_history: 4,
            observe_hover_thrust: true,
            yaw_aware_tilt: true,
            ..Self::default()
        }
    }

    /// The config these options describe, validated; `name` is the scenario's name.
    ///
    /// # Errors
    /// [`Error::InvalidOption`] naming the option.
    pub fn to_config(&self, name: &str) -> Result<EnvConfig> {
        let bad = |key: &str, message: String| Error::InvalidOption {
            key: key.into(),
            message,
        };
        let model = match self.model {
            ModelName::Full => ModelConfig::Full {
                motor_time_constant_secs: self.motor_time_constant,
            },
            ModelName::RigidBody => ModelConfig::RigidBody {
                motor_time_constant_secs: self.motor_time_constant,
            },
            ModelName::Reduced => {
                if self.motor_time_constant != 0.0 {
                    return Err(bad(
                        "motor_time_constant",
                        format!(
                            "motor_time_constant={} has no effect with model='reduced' (the paper's model takes \
                             u3..u6 directly and has no motors); use model='full' or leave it at 0",
                            self.motor_time_constant
                        ),
                    ));
                }
                ModelConfig::Reduced
            }
        };
        if self.action_mode == ActionModeName::RotorSpeeds && self.model == ModelName::Reduced {
            // Said here, in the keyword spelling: EnvConfig's own check speaks the scenario files' kebab-case.
            return Err(bad(
                "action_mode",
                "invalid action_mode='rotor_speeds' with model='reduced' (the paper's model has no rotors); \
                 allowed with model='reduced': 'thrust_accel', 'residual', 'gains'; or set model='full' or \
                 model='rigid_body' to keep 'rotor_speeds'"
                    .into(),
            ));
        }
        let params = resolve_params(&self.params)?;
        let reference = resolve_reference(&self.reference, self.episode_secs)?;
        let wind = resolve_wind(&self.wind, self.dryden)?;
        let resample_seeds = matches!(reference, ReferenceConfig::RandomSmooth(_))
            || wind.iter().any(|w| matches!(w, WindConfig::Dryden(_)));
        let expert = ExpertSettings {
            gain_spread: self.gain_spread,
            yaw_aware_tilt: self.yaw_aware_tilt,
        };
        let vehicle_blend = self
            .vehicle_blend
            .as_ref()
            .filter(|v| !v.is_null())
            .map(resolve_vehicle_blend)
            .transpose()?;
        let config = EnvConfig {
            scenario: Scenario {
                name: name.into(),
                duration_secs: self.episode_secs,
                physics_dt_secs: self.physics_dt,
                control_decimation: self.control_decimation,
                integrator: Integrator::Rk4,
                seed: self.scenario_seed,
                params,
                model,
                reference,
                wind,
                initial_state: State::default(),
            },
            task: TaskConfig {
                lookahead_steps: self.lookahead_steps,
                lookahead_dt_secs: self.lookahead_dt,
                reward: self.reward_weights.unwrap_or_default(),
                max_tilt_rad: self.max_tilt,
                max_position_error_m: self.max_position_error,
                action_history: self.action_history,
                observe_hover_thrust: self.observe_hover_thrust,
                ..TaskConfig::default()
            },
            action_mode: self.action_mode.into(),
            action_scaling: ActionScaling::default(),
            randomisation: Randomisation {
                mass_range_kg: self.mass_range,
                drag_scale_range: self.drag_scale_range,
                start_position_spread_m: self.start_position_spread,
                start_velocity_spread_mps: self.start_velocity_spread,
                start_attitude_spread_rad: self.start_attitude_spread,
                resample_seeds,
                inertia_scale_range: self.inertia_scale_range,
                arm_length_scale_range: self.arm_length_scale_range,
                thrust_factor_scale_range: self.thrust_factor_scale_range,
                torque_factor_scale_range: self.torque_factor_scale_range,
                max_rotor_speed_scale_range: self.max_rotor_speed_scale_range,
                motor_time_constant_range_secs: self.motor_time_constant_range,
                vehicle_blend,
            },
            start_at_reference: self.start_at_reference,
            expert,
            delays: Delays {
                action_steps: self.action_delay,
                observation_steps: self.observation_delay,
            },
            sensor: self.sensor,
        };
        config.validate().map_err(|e| relabel(&e))?;
        Ok(config)
    }
}

/// The option key behind a config field path, for errors.
fn option_key(field: &str) -> String {
    // Fields whose option has another name; any other field is its own option name.
    const RENAMED_FIELDS: [(&str, &str); 24] = [
        ("task.observe_hover_thrust", "observe_hover_thrust"),
        ("expert.yaw_aware_tilt", "yaw_aware_tilt"),
        ("randomisation.inertia_scale_range", "inertia_scale_range"),
        (
            "randomisation.arm_length_scale_range",
            "arm_length_scale_range",
        ),
        (
            "randomisation.thrust_factor_scale_range",
            "thrust_factor_scale_range",
        ),
        (
            "randomisation.torque_factor_scale_range",
            "torque_factor_scale_range",
        ),
        (
            "randomisation.max_rotor_speed_scale_range",
            "max_rotor_speed_scale_range",
        ),
        (
            "randomisation.motor_time_constant_range_secs",
            "motor_time_constant_range",
        ),
        ("task.action_history", "action_history"),
        ("delays.action_steps", "action_delay"),
        ("delays.observation_steps", "observation_delay"),
        ("expert.gain_spread", "gain_spread"),
        ("physics_dt_secs", "physics_dt"),
        ("duration_secs", "episode_secs"),
        ("model.motor_time_constant_secs", "motor_time_constant"),
        ("randomisation.mass_range_kg", "mass_range"),
        ("randomisation.drag_scale_range", "drag_scale_range"),
        (
            "randomisation.start_position_spread_m",
            "start_position_spread",
        ),
        (
            "randomisation.start_velocity_spread_mps",
            "start_velocity_spread",
        ),
        (
            "randomisation.start_attitude_spread_rad",
            "start_attitude_spread",
        ),
        ("task.lookahead_dt_secs", "lookahead_dt"),
        ("task.lookahead_steps", "lookahead_steps"),
        ("task.max_tilt_rad", "max_tilt"),
        ("task.max_position_error_m", "max_position_error"),
    ];
    if let Some((_, key)) = RENAMED_FIELDS.iter().find(|(f, _)| *f == field) {
        return (*key).into();
    }
    if let Some(rest) = field.strip_prefix("task.reward.") {
        return format!("reward_weights.{rest}");
    }
    if field.starts_with("params.") {
        return field.into();
    }
    if let Some(rest) = field.strip_prefix("randomisation.")
        && rest.starts_with("vehicle_blend")
    {
        return rest.into();
    }
    if field.starts_with("wind") {
        return "wind".into();
    }
    if field.starts_with("reference") {
        return "reference".into();
    }
    field.into()
}

/// A config validation error, told in terms of the option that caused it.
fn relabel(e: &Error) -> Error {
    let field = match e {
        Error::InvalidConfig { field, .. }
        | Error::InvalidMode { field, .. }
        | Error::InvalidParameter { field, .. } => Some(field.clone()),
        _ => None,
    };
    let message = e.to_string();
    let key = field.map_or_else(|| "options".into(), |f| option_key(&f));
    let message = if message.contains(&key) {
        message
    } else {
        format!("{key}: {message}")
    };
    Error::InvalidOption { key, message }
}

/// `value` as a `T`; an error names `key` and the path inside it. An empty `key` is the keyword arguments
/// themselves, whose paths are option names.
fn typed<T: for<'de> Deserialize<'de>>(key: &str, value: &Value) -> Result<T> {
    serde_path_to_error::deserialize(value).map_err(|e| {
        let path = e.path().to_string();
        let key = match (key.is_empty(), path == ".") {
            (true, _) => path,
            (false, true) => key.to_string(),
            (false, false) => format!("{key}.{path}"),
        };
        Error::InvalidOption {
            message: format!("invalid {key}: {}", e.inner()),
            key,
        }
    })
}

fn choice_error(key: &str, value: &Value, allowed: &[&str], or: &str) -> Error {
    let names: Vec<String> = allowed.iter().map(|a| format!("'{a}'")).collect();
    Error::InvalidOption {
        key: key.into(),
        message: format!(
            "invalid {key}={value}; allowed values: {}{or}",
            names.join(", ")
        ),
    }
}

fn resolve_params(value: &Value) -> Result<QuadrotorParams> {
    resolve_params_at("params", value)
}

fn resolve_params_at(key: &str, value: &Value) -> Result<QuadrotorParams> {
    match value {
        Value::String(s) => QuadrotorParams::preset(s).ok_or_else(|| {
            choice_error(
                key,
                value,
                &QuadrotorParams::PRESETS,
                ", or a dict of QuadrotorParams fields",
            )
        }),
        Value::Object(_) => typed(key, value),
        other => Err(choice_error(
            key,
            other,
            &QuadrotorParams::PRESETS,
            ", or a dict of QuadrotorParams fields",
        )),
    }
}

/// `{"toward": <params>, "fraction_range": [low, high]}` (both required).
fn resolve_vehicle_blend(value: &Value) -> Result<crate::env::VehicleBlend> {
    let bad = |message: String| Error::InvalidOption {
        key: "vehicle_blend".into(),
        message,
    };
    let Value::Object(map) = value else {
        return Err(bad(format!(
            "invalid vehicle_blend={value}; expected dict(toward=<params>, fraction_range=(low, high))"
        )));
    };
    if let Some(k) = map
        .keys()
        .find(|k| *k != "toward" && *k != "fraction_range")
    {
        return Err(Error::InvalidOption {
            key: format!("vehicle_blend.{k}"),
            message: format!("unknown key vehicle_blend.{k}; allowed: toward, fraction_range"),
        });
    }
    let toward = map
        .get("toward")
        .ok_or_else(|| bad("vehicle_blend needs toward (a params preset name or dict)".into()))?;
    let range = map.get("fraction_range").ok_or_else(|| {
        bad("vehicle_blend needs fraction_range = (low, high) within [0, 1]".into())
    })?;
    Ok(crate::env::VehicleBlend {
        toward: resolve_params_at("vehicle_blend.toward", toward)?,
        fraction_range: typed("vehicle_blend.fraction_range", range)?,
    })
}

fn resolve_reference(value: &Value, episode_secs: f64) -> Result<ReferenceConfig> {
    const NAMES: [&str; 6] = [
        "hover",
        "paper-arc",
        "random",
        "circle",
        "helix",
        "lemniscate",
    ];
    let name = match value {
        Value::Object(_) => return typed("reference", value),
        Value::String(s) if NAMES.contains(&s.as_str()) => s.as_str(),
        other => {
            return Err(choice_error(
                "reference",
                other,
                &NAMES,
                ", or a ReferenceConfig dict",
            ));
        }
    };
    Ok(match name {
        "hover" => ReferenceConfig::Hover {
            position_in_world_m: [0.0, 0.0, 2.0],
            yaw_rad: 0.0,
        },
        // The benchmark's own arc (the Python layer used to rebuild it with a yaw one ulp off π/3).
        "paper-arc" => ReferenceConfig::paper_arc(),
        "random" => ReferenceConfig::RandomSmooth(RandomSmoothConfig::default()),
        "circle" => ReferenceConfig::Circle {
            start_in_world_m: [0.0, 0.0, 2.0],
            radius_m: 1.0,
            angular_rate_radps: 0.5,
            yaw_rad: 0.0,
        },
        // One metre of climb over the episode (at least 1 s).
        "helix" => ReferenceConfig::Helix {
            start_in_world_m: [0.0, 0.0, 1.0],
            radius_m: 1.0,
            angular_rate_radps: 0.5,
            climb_rate_mps: 1.0 / episode_secs.max(1.0),
            yaw_rad: 0.0,
        },
        _ => ReferenceConfig::Lemniscate {
            start_in_world_m: [0.0, 0.0, 2.0],
            amplitude_m: 1.5,
            angular_rate_radps: 0.4,
            yaw_rad: 0.0,
        },
    })
}

fn resolve_wind(value: &Value, dryden: Option<DrydenConfig>) -> Result<Vec<WindConfig>> {
    const NAMES: [&str; 4] = ["none", "dryden", "paper-a", "paper-b"];
    let is_dryden = value.as_str() == Some("dryden");
    if let Some(d) = dryden
        && !is_dryden
    {
        return Err(Error::InvalidOption {
            key: "dryden".into(),
            message: format!(
                "dryden={d:?} has no effect with wind={value}; it configures wind='dryden' only"
            ),
        });
    }
    match value {
        Value::Null => Ok(Vec::new()),
        Value::Array(_) => typed("wind", value),
        Value::String(s) => match s.as_str() {
            "none" => Ok(Vec::new()),
            "dryden" => Ok(vec![WindConfig::Dryden(dryden.unwrap_or_default())]),
            "paper-a" => Ok(vec![WindConfig::paper_steps()]),
            "paper-b" => Ok(vec![WindConfig::paper_pulses()]),
            _ => Err(choice_error(
                "wind",
                value,
                &NAMES,
                ", or a list of WindConfig dicts",
            )),
        },
        other => Err(choice_error(
            "wind",
            other,
            &NAMES,
            ", or a list of WindConfig dicts",
        )),
    }
}

/// `(option value, action size, what an action does)` of every action mode with the default scales, in the
/// spelling of the `action_mode` option (for the docs of the envs).
pub fn action_mode_docs() -> Vec<(String, usize, String)> {
    [
        ActionModeName::ThrustAccel,
        ActionModeName::RotorSpeeds,
        ActionModeName::Residual,
        ActionModeName::Gains,
    ]
    .into_iter()
    .map(|name| {
        let mode = ActionMode::from(name);
        let spelled = serde_json::to_value(name)
            .ok()
            .and_then(|v| v.as_str().map(str::to_owned))
            .unwrap_or_default();
        (
            spelled,
            mode.size(),
            mode.describe(&ActionScaling::default()),
        )
    })
    .collect()
}

/// The options of `preset` with `given` laid over them, and the config they describe.
///
/// `given` may also hold `max_episode_steps` (the episode length in control steps, instead of `episode_secs`)
/// and, for `paper-arc`, `scenario` (`"a"` or `"b"`).
///
/// # Errors
/// [`Error::InvalidOption`] naming the key: unknown, renamed, of the wrong type, out of range, or without
/// effect.
pub fn resolve(preset: &str, given: &Map<String, Value>) -> Result<(EnvOptions, EnvConfig)> {
    let mut options = EnvOptions::preset(preset)?;
    let mut name = preset.to_string();
    let mut given = given.clone();
    if let Some(letter) = given.remove("scenario") {
        if preset != "paper-arc" {
            return Err(Error::InvalidOption {
                key: "scenario".into(),
                message: format!(
                    "scenario={letter} has no effect: it selects paper scenario a or b of quadgym/PaperArc-v0 only"
                ),
            });
        }
        let wind = match letter.as_str() {
            Some("a") => "paper-a",
            Some("b") => "paper-b",
            _ => return Err(choice_error("scenario", &letter, &["a", "b"], "")),
        };
        options.wind = Value::from(wind);
        name = wind.into();
    } else if preset == "paper-arc" {
        name = "paper-a".into();
    }
    let steps = given.remove("max_episode_steps").filter(|v| !v.is_null());
    for (old, new) in RENAMED {
        if given.contains_key(old) {
            return Err(Error::InvalidOption {
                key: old.into(),
                message: format!(
                    "option {old} was renamed {new}: it spreads the start state, it is not sensor noise"
                ),
            });
        }
    }
    let mut merged = match serde_json::to_value(&options) {
        Ok(Value::Object(m)) => m,
        _ => Map::new(),
    };
    let unknown: Vec<&String> = given.keys().filter(|k| !merged.contains_key(*k)).collect();
    if !unknown.is_empty() {
        let mut allowed: Vec<&str> = merged.keys().map(String::as_str).collect();
        allowed.extend(EXTRA_KEYS);
        allowed.sort_unstable();
        return Err(Error::InvalidOption {
            key: unknown[0].clone(),
            message: format!(
                "unknown keyword argument(s) {unknown:?}; allowed: {}",
                allowed.join(", ")
            ),
        });
    }
    for (k, v) in &given {
        merged.insert(k.clone(), v.clone());
    }
    options = typed("", &Value::Object(merged))?;
    if let Some(steps) = steps {
        if given.contains_key("episode_secs") {
            return Err(Error::InvalidOption {
                key: "max_episode_steps".into(),
                message: "give episode_secs or max_episode_steps, not both".into(),
            });
        }
        let n = steps
            .as_u64()
            .filter(|n| *n >= 1)
            .ok_or_else(|| Error::InvalidOption {
                key: "max_episode_steps".into(),
                message: format!("invalid max_episode_steps={steps}; expected a positive integer"),
            })?;
        options.episode_secs =
            n as f64 * options.physics_dt * f64::from(options.control_decimation);
    }
    let config = options.to_config(&name)?;
    Ok((options, config))
}

/// [`resolve`] for options written as a TOML table (`preset = "track"` picks the preset, default `custom`;
/// every other key is an option, as in Python).
///
/// # Errors
/// [`Error::Toml`] with the line and column for text that is not TOML; otherwise [`resolve`]'s errors, which
/// name the same key for the same mistake as from Python.
pub fn resolve_toml(text: &str) -> Result<(EnvOptions, EnvConfig)> {
    let table: toml::Table = toml::from_str(text).map_err(|e| {
        let (line, column) = e.span().map_or((0, 0), |span| {
            let before = &text[..span.start.min(text.len())];
            (
                before.lines().count().max(1),
                before.rsplit('\n').next().map_or(0, str::len) + 1,
            )
        });
        Error::Toml {
            line,
            column,
            key: ".".into(),
            message: e.message().to_string(),
        }
    })?;
    let mut given = match serde_json::to_value(table) {
        Ok(Value::Object(m)) => m,
        _ => Map::new(),
    };
    let preset = match given.remove("preset") {
        None => "custom".to_string(),
        Some(Value::String(p)) => p,
        Some(other) => return Err(choice_error("preset", &other, &PRESETS, "")),
    };
    resolve(&preset, &given)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn given(json: &str) -> Map<String, Value> {
        serde_json::from_str(json).unwrap()
    }

    #[test]
    fn toml_and_json_options_resolve_alike_and_fail_alike() {
        let (_, from_toml) =
            resolve_toml("preset = \"track\"\nmax_tilt = 0.8\nmass_range = [1.0, 2.0]\n").unwrap();
        let (_, from_json) = resolve(
            "track",
            &given(r#"{"max_tilt": 0.8, "mass_range": [1.0, 2.0]}"#),
        )
        .unwrap();
        assert_eq!(from_toml, from_json);
        for (toml_text, json) in [
            ("max_tilt = -1.0", r#"{"max_tilt": -1.0}"#),
            ("bogus = 1", r#"{"bogus": 1}"#),
            ("mass_range = [2.0, 1.0]", r#"{"mass_range": [2.0, 1.0]}"#),
            ("action_mode = \"fly\"", r#"{"action_mode": "fly"}"#),
        ] {
            let a = resolve_toml(toml_text).unwrap_err();
            let b = resolve("custom", &given(json)).unwrap_err();
            assert_eq!(a, b, "{toml_text}");
            assert!(matches!(a, Error::InvalidOption { .. }), "{a:?}");
        }
        let e = resolve_toml("max_tilt = \n").unwrap_err();
        assert!(matches!(e, Error::Toml { line: 1, .. }), "{e:?}");
        let e = resolve_toml("preset = \"fast\"").unwrap_err();
        assert!(e.to_string().contains("hover"), "{e}");
    }

    #[test]
    fn every_preset_round_trips_through_serde_and_resolves() {
        for p in PRESETS {
            let o = EnvOptions::preset(p).unwrap();
            let text = serde_json::to_string(&o).unwrap();
            assert_eq!(serde_json::from_str::<EnvOptions>(&text).unwrap(), o, "{p}");
            let (_, config) = resolve(p, &Map::new()).unwrap();
            let text = serde_json::to_string(&config).unwrap();
            assert_eq!(
                serde_json::from_str::<EnvConfig>(&text).unwrap(),
                config,
                "{p}"
            );
        }
    }

    #[test]
    fn every_option_is_documented_in_order() {
        let Value::Object(fields) = serde_json::to_value(EnvOptions::default()).unwrap() else {
            panic!("options serialise to a table")
        };
        let documented: Vec<&str> = OPTION_DOCS.iter().map(|(k, _)| *k).collect();
        let mut keys: Vec<&str> = fields.keys().map(String::as_str).collect();
        let mut sorted_docs = documented.clone();
        keys.sort_unstable();
        sorted_docs.sort_unstable();
        assert_eq!(keys, sorted_docs);
    }

    #[test]
    fn errors_name_the_option_the_user_wrote() {
        let cases = [
            (
                r#"{"bogus": 1}"#,
                "allowed: action_delay, action_history, action_mode",
            ),
            (
                r#"{"position_noise": 0.1}"#,
                "renamed start_position_spread",
            ),
            (r#"{"physics_dt": 0.5}"#, "physics_dt"),
            (r#"{"control_decimation": 2.5}"#, "control_decimation"),
            (r#"{"max_tilt": 4.0}"#, "max_tilt"),
            (r#"{"mass_range": [2.0, 1.0]}"#, "mass_range"),
            (r#"{"params": {"mass_kg": -1.0}}"#, "params.mass_kg"),
            (r#"{"params": {"mas_kg": 1.0}}"#, "mas_kg"),
            (
                r#"{"reference": {"type": "circle", "radius_m": 1.0}}"#,
                "reference",
            ),
            (
                r#"{"wind": "hurricane"}"#,
                "'none', 'dryden', 'paper-a', 'paper-b'",
            ),
            (r#"{"motor_time_constant": 0.02}"#, "has no effect"),
            (r#"{"dryden": {"altitude_m": 50.0}}"#, "has no effect"),
            (r#"{"scenario": "b"}"#, "PaperArc-v0 only"),
            (
                r#"{"action_mode": "rotor_speeds"}"#,
                "allowed with model='reduced': 'thrust_accel', 'residual', 'gains'; or set model='full' or \
                 model='rigid_body'",
            ),
            (
                r#"{"episode_secs": 2.0, "max_episode_steps": 5}"#,
                "not both",
            ),
        ];
        for (json, needle) in cases {
            let e = resolve("hover", &given(json)).unwrap_err();
            assert!(matches!(e, Error::InvalidOption { .. }), "{json}: {e:?}");
            assert!(e.to_string().contains(needle), "{json}: {e}");
        }
    }

    #[test]
    fn max_episode_steps_sets_the_length_in_control_steps() {
        let (o, c) = resolve("track", &given(r#"{"max_episode_steps": 20}"#)).unwrap();
        assert!((o.episode_secs - 0.2).abs() < 1e-12);
        assert_eq!(c.scenario.control_steps(), 20);
        let (_, b) = resolve("paper-arc", &given(r#"{"scenario": "b"}"#)).unwrap();
        assert_eq!(b.scenario.name, "paper-b");
        assert_eq!(b.scenario.wind, vec![WindConfig::paper_pulses()]);
    }
}
