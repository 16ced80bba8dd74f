//! The options of an environment as users write them (Python keyword arguments, or a JSON/TOML table), their
//! defaults, the presets of the registered ids, and their resolution into an [`EnvConfig`].
//!
//! This is the only place where an option, its default or a preset is defined: the Python package passes its
//! keyword arguments through [`resolve_noting`] (as `_core.EnvSpec`) and builds nothing but the spaces and the
//! arrays.
//!
//! **Declaration.** Each option is written once, in the `declare_options!` block below: its field and type,
//! default, doc line, unit (or why it has none), the [`EnvConfig`] path it sets (and, for the one-to-one
//! options, the assignment), and its name before it carried a unit. That one entry makes the field of
//! [`EnvOptions`], its `Default`, its row of [`OPTIONS`] (which `help()`, `docs/options.md` and the tests read)
//! and the key that a validation error at its config path names.
//!
//! **Names.** An option that is a quantity ends with its unit (`_secs`, `_m`, `_mps`, `_rad`, `_kg`,
//! `_steps`); the names of 0.1 without the unit (`max_tilt`, `physics_dt`, ...) are taken for one release as
//! the new ones and reported in [`Resolved::deprecated`], which Python turns into a `DeprecationWarning`. Enum
//! values are snake_case (`rigid_body`, `rotor_speeds`) in keywords and TOML alike; the kebab-case spellings of
//! 0.1 are serde aliases. Expert names keep their own spelling (`af-pd-smc`).
//!
//! **Resolution.** [`resolve`] starts from the preset's [`EnvOptions`], lays the given keys over it (an unknown
//! key is an error that lists the allowed ones), builds the [`EnvConfig`] and validates it, once. Every error
//! names the option the user wrote (`max_tilt_rad`, `params.mass_kg`), never only an internal config path. An option that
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
//! | `crazyflie` | `quadgym/Crazyflie-v0` | the Crazyflie 2.0 on the rigid body in `body_rates` (CTBR), motor lag 20 ms, a 10 ms observation delay, Robust-v0's sensor model, wind and references: the env a policy for the exported firmware controller trains on (see [`EnvOptions::crazyflie`]) |
//! | `formation` | `quadgym/Formation-v0` (`quadgym.multi`) | `track`, with 4 drones on a 1.5 m grid around the reference, each observing the other 3 |
//! | `swap` | `quadgym/Swap-v0` (`quadgym.multi`) | `hover`, with 4 drones on a ring 2 m apart, each flying to the opposite point, each observing the other 3 |

use serde::{Deserialize, Serialize};
use serde_json::{Map, Value};

use crate::env::world::{Collisions, Layout};
use crate::env::{
    ActionMode, ActionScaling, DelaySteps, EnvConfig, RenderCamera, RenderConfig, RenderMode,
    SensorModel, ValidConfig,
};
use crate::error::{Error, Result};
use crate::reference::RandomSmoothConfig;
use crate::task::RewardWeights;
use crate::{
    DrydenConfig, GroundEffect, Integrator, ModelConfig, QuadrotorParams, ReferenceConfig,
    Scenario, State, WindConfig,
};

/// The presets, by name.
pub const PRESETS: [&str; 6] = [
    "custom",
    "hover",
    "track",
    "paper-arc",
    "robust",
    "crazyflie",
];

/// The registered gymnasium ids and the preset each one is (every preset but `custom`, which is the class
/// `QuadgymEnv` with no id).
pub const REGISTERED_IDS: [(&str, &str); 5] = [
    ("quadgym/Hover-v0", "hover"),
    ("quadgym/Track-v0", "track"),
    ("quadgym/PaperArc-v0", "paper-arc"),
    ("quadgym/Robust-v0", "robust"),
    ("quadgym/Crazyflie-v0", "crazyflie"),
];

/// The presets of worlds of several drones (`quadgym.multi`), by name: each a single-drone preset with a world.
pub const WORLD_PRESETS: [&str; 2] = ["formation", "swap"];

/// The registered ids of worlds of several drones (`quadgym.multi.parallel_env`, `quadgym.multi.make_vec`) and
/// the preset each one is.
pub const WORLD_IDS: [(&str, &str); 2] = [
    ("quadgym/Formation-v0", "formation"),
    ("quadgym/Swap-v0", "swap"),
];

/// Options removed in an earlier release, with what to write now: an old name is an error that says so. (The
/// names of 0.1 without units are still accepted: see [`OptionDecl::deprecated_key`].)
pub const RENAMED: [(&str, &str); 3] = [
    ("position_noise", "start_position_spread_m"),
    ("velocity_noise", "start_velocity_spread_mps"),
    ("attitude_noise", "start_attitude_spread_rad"),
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
    #[serde(alias = "rigid-body")]
    RigidBody,
}

/// What an option measures: a unit its name ends with, or why it has none.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum OptionUnit {
    /// A quantity in `unit`; the option's name ends with `suffix` (`_secs`, `_m`, `_mps`, `_rad`, `_kg`,
    /// `_steps`).
    Si {
        /// The unit as the docs write it (`s`, `m`, `m/s`, ...).
        unit: &'static str,
        /// The name's ending that says it.
        suffix: &'static str,
    },
    /// No unit, for the reason given (a choice, a count, a factor, a flag, a table whose own keys carry units).
    None(&'static str),
}

/// One declared option: everything about it but its Rust type and default, which sit in [`EnvOptions`] beside
/// it (both come from the one `declare_options!` entry).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct OptionDecl {
    /// The keyword argument (and TOML key).
    pub key: &'static str,
    /// What it does, one line, for `help()` and the README.
    pub doc: &'static str,
    /// Its unit, or why it has none.
    pub unit: OptionUnit,
    /// The [`EnvConfig`] field path it sets (as validation errors name it), `""` where it sets no one field. A
    /// validation error at this path, or below it, names this option.
    pub config_path: &'static str,
    /// The name it had before it carried its unit; accepted for one release with a deprecation notice.
    pub deprecated_key: Option<&'static str>,
}

const fn si(unit: &'static str, suffix: &'static str) -> OptionUnit {
    OptionUnit::Si { unit, suffix }
}

/// Declares every option once: the field of [`EnvOptions`] with its type and default, and its
/// [`OptionDecl`] in [`OPTIONS`] (doc line, unit, config path, old name). [`EnvOptions::apply`] sets the
/// fields that map one to one into the config; the rest (`model`, `params`, `reference`, `wind`, ...) are
/// built in [`EnvOptions::to_config`].
macro_rules! declare_options {
    ($(
        $(#[$meta:meta])*
        $key:ident: $ty:ty = $default:expr;
        doc $doc:literal; unit $unit:expr; config $path:literal $(=> |$c:ident, $v:ident| $set:expr)?;
        $(@was $old:literal;)?
    )*) => {
        /// Every option of an environment, with its default. The field names are the keyword arguments of the
        /// Python envs and the keys of an options TOML; [`OPTIONS`] documents each.
        #[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
        #[serde(deny_unknown_fields, default)]
        pub struct EnvOptions {
            $( $(#[$meta])* #[doc = ""] #[doc = $doc] pub $key: $ty, )*
        }

        impl Default for EnvOptions {
            fn default() -> Self {
                Self { $( $key: $default, )* }
            }
        }

        /// Every option, in declaration order (the order of `help()`).
        pub const OPTIONS: &[OptionDecl] = &[
            $( OptionDecl {
                key: stringify!($key),
                doc: $doc,
                unit: $unit,
                config_path: $path,
                deprecated_key: declare_options!(@old $($old)?),
            }, )*
        ];

        impl EnvOptions {
            /// Sets the config fields that the options map one to one (the `=>` entries of the declaration).
            #[allow(clippy::clone_on_copy, clippy::redundant_clone)]
            fn apply(&self, config: &mut EnvConfig) {
                $( $( {
                    let $c = &mut *config;
                    let $v = self.$key.clone();
                    $set;
                } )? )*
            }
        }
    };
    (@old) => { None };
    (@old $old:literal) => { Some($old) };
}

const CHOICE: OptionUnit = OptionUnit::None("a choice by name");
const TABLE: OptionUnit = OptionUnit::None("a name or a table whose own keys carry their units");
const FACTOR: OptionUnit = OptionUnit::None("a dimensionless factor range");
const FLAG: OptionUnit = OptionUnit::None("a flag");
const RATIO: OptionUnit = OptionUnit::None("a ratio of simulated to wall-clock time");
const TEXT: OptionUnit = OptionUnit::None("an address");

declare_options! {
    model: ModelName = ModelName::Reduced;
        doc "\"reduced\" (the paper's model), \"full\" (the paper's Eq. 1 with rotors) or \"rigid_body\" (quaternion rigid body with rotors)";
        unit CHOICE; config "model";
    motor_time_constant_secs: f64 = 0.0;
        doc "first-order motor lag of the full and rigid-body models, s; 0 = none";
        unit si("s", "_secs"); config "model.motor_time_constant_secs";
        @was "motor_time_constant";
    ground_effect: GroundEffect = GroundEffect::None;
        doc "\"none\" or \"cheeseman_bennett\": the rotors' thrust times 1/(1 − (R/4z)²) at height z (R = params.rotor_radius_m), every model";
        unit CHOICE; config "ground_effect" => |c, v| c.scenario.ground_effect = v;
    params: Value = Value::from("paper");
        doc "\"paper\", \"os4\", \"crazyflie\" (Förster 2015), or a dict of QuadrotorParams fields over the paper preset";
        unit TABLE; config "params";
    physics_dt_secs: f64 = 0.001;
        doc "physics step, s, in (0, 0.1]; RK4";
        unit si("s", "_secs"); config "physics_dt_secs" => |c, v| c.scenario.physics_dt_secs = v;
        @was "physics_dt";
    control_decimation: u32 = 10;
        doc "physics steps per control step (the agent acts every k-th)";
        unit OptionUnit::None("a count of physics steps"); config "control_decimation"
            => |c, v| c.scenario.control_decimation = v;
    episode_secs: f64 = 10.0;
        doc "episode length, s (truncation)";
        unit si("s", "_secs"); config "duration_secs" => |c, v| c.scenario.duration_secs = v;
    reference: Value = Value::from("hover");
        doc "\"hover\", \"paper-arc\", \"random\", \"circle\", \"helix\", \"lemniscate\", or a ReferenceConfig dict";
        unit TABLE; config "reference";
    wind: Value = Value::from("none");
        doc "\"none\", \"dryden\", \"paper-a\", \"paper-b\", or a list of WindConfig dicts";
        unit TABLE; config "wind";
    dryden: Option<DrydenConfig> = None;
        doc "DrydenConfig fields for wind=\"dryden\"";
        unit TABLE; config "";
    mass_range_kg: Option<[f64; 2]> = None;
        doc "(low, high) kg: plant mass drawn per episode (the experts keep the nominal mass)";
        unit si("kg", "_kg"); config "randomisation.mass_range_kg" => |c, v| c.randomisation.mass_range_kg = v;
        @was "mass_range";
    drag_scale_range: Option<[f64; 2]> = None;
        doc "(low, high): factor on the drag drawn per episode";
        unit FACTOR; config "randomisation.drag_scale_range" => |c, v| c.randomisation.drag_scale_range = v;
    start_position_spread_m: f64 = 0.0;
        doc "uniform spread of the start position, ± m per axis (not sensor noise)";
        unit si("m", "_m"); config "randomisation.start_position_spread_m"
            => |c, v| c.randomisation.start_position_spread_m = v;
        @was "start_position_spread";
    start_velocity_spread_mps: f64 = 0.0;
        doc "uniform spread of the start velocity, ± m/s per axis";
        unit si("m/s", "_mps"); config "randomisation.start_velocity_spread_mps"
            => |c, v| c.randomisation.start_velocity_spread_mps = v;
        @was "start_velocity_spread";
    start_attitude_spread_rad: f64 = 0.0;
        doc "uniform spread of the start θ, φ, ψ, ± rad";
        unit si("rad", "_rad"); config "randomisation.start_attitude_spread_rad"
            => |c, v| c.randomisation.start_attitude_spread_rad = v;
        @was "start_attitude_spread";
    start_yaw_spread_rad: f64 = 0.0;
        doc "a further uniform spread of the start yaw ψ alone, ± rad (the yaw task's start away from the reference's yaw)";
        unit si("rad", "_rad"); config "randomisation.start_yaw_spread_rad"
            => |c, v| c.randomisation.start_yaw_spread_rad = v;
    start_at_reference: bool = true;
        doc "start on the reference at t = 0, else at rest at the origin";
        unit FLAG; config "start_at_reference" => |c, v| c.start_at_reference = v;
    lookahead_steps: usize = 3;
        doc "reference look-ahead points in the observation (at most 1000)";
        unit OptionUnit::None("a count of points"); config "task.lookahead_steps"
            => |c, v| c.task.lookahead_steps = v;
    lookahead_dt_secs: f64 = 0.1;
        doc "spacing of the look-ahead points, s";
        unit si("s", "_secs"); config "task.lookahead_dt_secs" => |c, v| c.task.lookahead_dt_secs = v;
        @was "lookahead_dt";
    action_mode: ActionMode = ActionMode::ThrustAccel;
        doc "\"thrust_accel\"; \"rotor_speeds\", \"motor_forces\" or \"body_rates\" (full and rigid-body models); \"residual\" or \"gains\"";
        unit CHOICE; config "action_mode" => |c, v| c.action_mode = v;
    reward_weights: Option<RewardWeights> = None;
        doc "dict of tracking, yaw (per rad of yaw error, in the tracking term), effort, smoothness, alive, crash weights; None = (1, 0, 0.05, 0.05, 0.5, 50)";
        unit OptionUnit::None("dimensionless weights"); config "task.reward"
            => |c, v| c.task.reward = v.unwrap_or_default();
    max_tilt_rad: f64 = 1.2;
        doc "terminate when |θ| or |φ| exceeds this, rad, in (0, π]";
        unit si("rad", "_rad"); config "task.max_tilt_rad" => |c, v| c.task.max_tilt_rad = v;
        @was "max_tilt";
    max_position_error_m: f64 = 5.0;
        doc "terminate when the position error exceeds this, m";
        unit si("m", "_m"); config "task.max_position_error_m" => |c, v| c.task.max_position_error_m = v;
        @was "max_position_error";
    gain_spread: f64 = 0.02;
        doc "the PD-SMC experts' a/b/c gain spread, in [0, 1)";
        unit OptionUnit::None("a fraction of the gains"); config "expert.gain_spread"
            => |c, v| c.expert.gain_spread = v;
    scenario_seed: u64 = 0;
        doc "seed of the wind and reference when they are not drawn per episode";
        unit OptionUnit::None("a seed"); config "seed" => |c, v| c.scenario.seed = v;
    action_delay_steps: DelaySteps = DelaySteps::default();
        doc "control steps from the policy's action to the plant: k, or (low, high) drawn per episode";
        unit si("control steps", "_steps"); config "delays.action_steps" => |c, v| c.delays.action_steps = v;
        @was "action_delay";
    observation_delay_steps: DelaySteps = DelaySteps::default();
        doc "control steps by which the observation (and the hosted expert's view) lags: k, or (low, high)";
        unit si("control steps", "_steps"); config "delays.observation_steps"
            => |c, v| c.delays.observation_steps = v;
        @was "observation_delay";
    action_history: usize = 1;
        doc "the policy's last k actions at the end of the observation, newest first (1..=64)";
        unit OptionUnit::None("a count of actions"); config "task.action_history"
            => |c, v| c.task.action_history = v;
    sensor: SensorModel = SensorModel::default();
        doc "dict of SensorModel fields: *_noise_std, *_bias_std and rate_bias_walk_radps_per_sqrt_s; all 0 (off)";
        unit TABLE; config "sensor" => |c, v| c.sensor = v;
    inertia_scale_range: Option<[f64; 2]> = None;
        doc "rotor models: factor on each principal inertia, drawn per axis per episode from (low, high)";
        unit FACTOR; config "randomisation.inertia_scale_range"
            => |c, v| c.randomisation.inertia_scale_range = v;
    arm_length_scale_range: Option<[f64; 2]> = None;
        doc "rotor models: factor on the arm length drawn per episode";
        unit FACTOR; config "randomisation.arm_length_scale_range"
            => |c, v| c.randomisation.arm_length_scale_range = v;
    thrust_factor_scale_range: Option<[f64; 2]> = None;
        doc "rotor models: factor on the rotor thrust factor drawn per episode";
        unit FACTOR; config "randomisation.thrust_factor_scale_range"
            => |c, v| c.randomisation.thrust_factor_scale_range = v;
    torque_factor_scale_range: Option<[f64; 2]> = None;
        doc "rotor models: factor on the rotor drag-torque factor drawn per episode";
        unit FACTOR; config "randomisation.torque_factor_scale_range"
            => |c, v| c.randomisation.torque_factor_scale_range = v;
    max_rotor_speed_scale_range: Option<[f64; 2]> = None;
        doc "rotor models: factor on the highest rotor speed drawn per episode";
        unit FACTOR; config "randomisation.max_rotor_speed_scale_range"
            => |c, v| c.randomisation.max_rotor_speed_scale_range = v;
    motor_time_constant_range_secs: Option<[f64; 2]> = None;
        doc "rotor models: (low, high) s, the motor time constant drawn per episode";
        unit si("s", "_secs"); config "randomisation.motor_time_constant_range_secs"
            => |c, v| c.randomisation.motor_time_constant_range_secs = v;
        @was "motor_time_constant_range";
    vehicle_blend: Option<Value> = None;
        doc "dict(toward=P, fraction_range=(low, high)), P a params preset name or dict: the vehicle drawn per episode between params and P (geometrically)";
        unit TABLE; config "randomisation.vehicle_blend";
    observe_hover_thrust: bool = false;
        doc "end the observation with the plant's hover thrust over its full rotor thrust, m g / (4 b Ω_max²)";
        unit FLAG; config "task.observe_hover_thrust" => |c, v| c.task.observe_hover_thrust = v;
    observe_yaw_error: bool = false;
        doc "add the yaw error ψ_d − ψ (rad, wrapped to [−π, π)) to the observation, before the hover thrust: what a policy needs to follow the reference's yaw (weigh it with reward_weights.yaw)";
        unit FLAG; config "task.observe_yaw_error" => |c, v| c.task.observe_yaw_error = v;
    yaw_aware_tilt: bool = false;
        doc "the experts' tilt law works in the yaw frame (needed on the rigid body away from ψ = 0; off = the paper)";
        unit FLAG; config "expert.yaw_aware_tilt" => |c, v| c.expert.yaw_aware_tilt = v;
    render_mode: Option<RenderMode> = RenderConfig::default().mode;
        doc "\"rgb_array\" (render() returns an (H, W, 3) uint8 frame of the true state), \"human\" (the episode live in a rerun viewer) or None (no rendering)";
        unit CHOICE; config "render.mode" => |c, v| c.render.mode = v;
    render_width_px: u32 = RenderConfig::default().width_px;
        doc "width of a frame (at most 4096)";
        unit si("px", "_px"); config "render.width_px" => |c, v| c.render.width_px = v;
    render_height_px: u32 = RenderConfig::default().height_px;
        doc "height of a frame (at most 4096)";
        unit si("px", "_px"); config "render.height_px" => |c, v| c.render.height_px = v;
    render_camera: RenderCamera = RenderConfig::default().camera;
        doc "\"follow\" (behind and above the vehicle, moving with it) or \"fixed\" (the same view of the episode's start point)";
        unit CHOICE; config "render.camera" => |c, v| c.render.camera = v;
    render_camera_distance_m: f64 = RenderConfig::default().camera_distance_m;
        doc "distance of the camera from what it looks at";
        unit si("m", "_m"); config "render.camera_distance_m" => |c, v| c.render.camera_distance_m = v;
    render_overlay: bool = RenderConfig::default().overlay;
        doc "draw the time and the position error in the frame's corner";
        unit FLAG; config "render.overlay" => |c, v| c.render.overlay = v;
    render_trail_secs: f64 = RenderConfig::default().trail_secs;
        doc "length of the drawn trail of the recent path (0: none)";
        unit si("s", "_secs"); config "render.trail_secs" => |c, v| c.render.trail_secs = v;
    render_observed_position: bool = RenderConfig::default().observed_position;
        doc "draw a ring where the observation puts the vehicle (noisy and delayed on Robust-v0)";
        unit FLAG; config "render.observed_position" => |c, v| c.render.observed_position = v;
    render_realtime_factor: f64 = RenderConfig::default().realtime_factor;
        doc "\"human\": simulated seconds per wall-clock second a step is held to (1: wall-clock pace; 0: as fast as stepped)";
        unit RATIO; config "render.realtime_factor" => |c, v| c.render.realtime_factor = v;
    render_viewer_url: Option<String> = RenderConfig::default().viewer_url;
        doc "\"human\": gRPC URL of a running rerun viewer (rerun+http://HOST:9876/proxy); None spawns one";
        unit TEXT; config "render.viewer_url" => |c, v| c.render.viewer_url = v;
    drones: usize = 1;
        doc "drones per world, 1..=64 (quadgym.multi; the single-drone envs fly one)";
        unit OptionUnit::None("a count of drones"); config "world.drones" => |c, v| c.world.drones = v;
    layout: Layout = Layout::Line;
        doc "where a world's drones fly around the reference: \"line\", \"grid\", \"ring\" (each at its place) or \"ring_swap\" (each to the opposite point of the ring)";
        unit CHOICE; config "world.reference_offsets_in_world_m";
    layout_spacing_m: f64 = 1.5;
        doc "distance between neighbouring drones of the layout";
        unit si("m", "_m"); config "world.start_offsets_in_world_m";
    neighbours: usize = 0;
        doc "nearest other drones of the world in each drone's observation (relative position, velocity, a present flag), at most drones − 1";
        unit OptionUnit::None("a count of drones"); config "world.neighbours" => |c, v| c.world.neighbours = v;
    sensing_radius_m: f64 = 5.0;
        doc "drones farther away are not observed";
        unit si("m", "_m"); config "world.sensing_radius_m" => |c, v| c.world.sensing_radius_m = v;
    collisions: Collisions = Collisions::Terminate;
        doc "\"terminate\" (two drones whose spheres touch both leave the episode) or \"none\" (they pass through each other)";
        unit CHOICE; config "world.collisions" => |c, v| c.world.collisions = v;
    collision_radius_m: Option<f64> = None;
        doc "every drone's sphere; None: each vehicle's arm length plus rotor radius";
        unit si("m", "_m"); config "world.collision_radius_m" => |c, v| c.world.collision_radius_m = v;
    separation_factor: f64 = 2.0;
        doc "the separation penalty starts at this times the two spheres' radii (and is 1 at contact)";
        unit OptionUnit::None("a ratio of distances"); config "world.separation_factor"
            => |c, v| c.world.separation_factor = v;
    separation_weight: f64 = 1.0;
        doc "weight of the separation penalty, per neighbour";
        unit OptionUnit::None("a reward weight"); config "world.separation_weight"
            => |c, v| c.world.separation_weight = v;
    transit_secs: f64 = 0.0;
        doc "time each drone's reference takes from the drone's start to its place (a quintic, rest to rest; layouts whose drones start elsewhere, ring_swap); 0: at its place from the start";
        unit si("s", "_secs"); config "world.transit_secs" => |c, v| c.world.transit_secs = v;
}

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
                start_position_spread_m: 0.2,
                start_velocity_spread_mps: 0.2,
                start_attitude_spread_rad: 0.1,
                ..base
            },
            "track" => Self {
                reference: Value::from("random"),
                episode_secs: 20.0,
                wind: Value::from("dryden"),
                mass_range_kg: Some([1.2, 1.8]),
                drag_scale_range: Some([0.5, 2.0]),
                start_position_spread_m: 0.05,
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
            "crazyflie" => Self::crazyflie(),
            "formation" => Self {
                drones: 4,
                layout: Layout::Grid,
                neighbours: 3,
                ..Self::preset("track")?
            },
            "swap" => Self {
                drones: 4,
                layout: Layout::RingSwap,
                layout_spacing_m: 2.0,
                neighbours: 3,
                transit_secs: 4.0,
                ..Self::preset("hover")?
            },
            other => {
                return Err(Error::InvalidOption {
                    key: "preset".into(),
                    message: format!(
                        "unknown preset {other:?}; allowed: {}, {}",
                        PRESETS.join(", "),
                        WORLD_PRESETS.join(", ")
                    ),
                });
            }
        })
    }

    /// The `robust` preset (`quadgym/Robust-v0`), for policies meant to fly real vehicles. Over the defaults:
    ///
    /// - the rigid-body model in `rotor_speeds` mode (each rotor's speed around its vehicle's hover speed);
    /// - the vehicle drawn per episode from the Crazyflie 2.0 (`params = "crazyflie"`, `×` layout) to the paper's
    ///   1.5 kg vehicle in the `×` layout (`vehicle_blend`, fraction in [0, 1]), then perturbed without the experts being told: inertia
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
            action_mode: ActionMode::RotorSpeeds,
            params: Value::from("crazyflie"),
            vehicle_blend: Some(
                serde_json::json!({"toward": {"rotor_layout": "cross"}, "fraction_range": [0.0, 1.0]}),
            ),
            inertia_scale_range: Some([0.8, 1.2]),
            thrust_factor_scale_range: Some([0.9, 1.1]),
            torque_factor_scale_range: Some([0.8, 1.2]),
            drag_scale_range: Some([0.5, 2.0]),
            motor_time_constant_range_secs: Some([0.01, 0.04]),
            action_delay_steps: DelaySteps::Range([0, 3]),
            observation_delay_steps: DelaySteps::Range([0, 3]),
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
            start_position_spread_m: 0.05,
            action_history: 4,
            observe_hover_thrust: true,
            yaw_aware_tilt: true,
            ..Self::default()
        }
    }

    /// The `crazyflie` preset (`quadgym/Crazyflie-v0`): the env of a policy that flies the Crazyflie 2.0 through
    /// the firmware's out-of-tree controller (`quadgym-export --target crazyflie`). Over [`Self::robust`]:
    ///
    /// - the Crazyflie 2.0 only (`params = "crazyflie"`, no vehicle draw, no perturbation) with a 20 ms motor lag
    ///   \[E\];
    /// - collective thrust and body rates (`body_rates`), the firmware's rate loop run every physics step, as
    ///   the exported controller runs it every 1 kHz tick;
    /// - no action delay (the policy runs on the vehicle's own MCU, next to its motors) and an observation
    ///   delay of one control step, 10 ms (the state estimate's latency) \[E\];
    /// - Robust-v0's sensor model, Dryden wind and random references, and 4 past actions in the observation;
    ///   no hover thrust fraction (one vehicle: it would be a constant).
    pub fn crazyflie() -> Self {
        Self {
            action_mode: ActionMode::BodyRates,
            vehicle_blend: None,
            inertia_scale_range: None,
            thrust_factor_scale_range: None,
            torque_factor_scale_range: None,
            drag_scale_range: None,
            motor_time_constant_range_secs: None,
            motor_time_constant_secs: 0.02,
            action_delay_steps: DelaySteps::Fixed(0),
            observation_delay_steps: DelaySteps::Fixed(1),
            observe_hover_thrust: false,
            ..Self::robust()
        }
    }

    /// The config these options describe, validated; `name` is the scenario's name.
    ///
    /// # Errors
    /// [`Error::InvalidOption`] naming the option.
    pub fn to_config(&self, name: &str) -> Result<EnvConfig> {
        self.to_valid_config(name).map(ValidConfig::into_inner)
    }

    /// [`Self::to_config`], marked as validated (so that an env built from it does not check it again).
    ///
    /// # Errors
    /// [`Error::InvalidOption`] naming the option.
    pub fn to_valid_config(&self, name: &str) -> Result<ValidConfig> {
        let tau = self.motor_time_constant_secs;
        let model = match self.model {
            ModelName::Full => ModelConfig::Full {
                motor_time_constant_secs: tau,
            },
            ModelName::RigidBody => ModelConfig::RigidBody {
                motor_time_constant_secs: tau,
            },
            ModelName::Reduced => {
                if tau != 0.0 {
                    return Err(Error::InvalidOption {
                        key: "motor_time_constant_secs".into(),
                        message: format!(
                            "motor_time_constant_secs={tau} has no effect with model='reduced' (the paper's model \
                             takes u3..u6 directly and has no motors); use model='full' or 'rigid_body', or leave \
                             it at 0"
                        ),
                    });
                }
                ModelConfig::Reduced
            }
        };
        if self.action_mode.commands_rotors() && self.model == ModelName::Reduced {
            let mode = self.action_mode.name();
            return Err(Error::InvalidOption {
                key: "action_mode".into(),
                message: format!(
                    "invalid action_mode='{mode}' with model='reduced' (the paper's model has no rotors); \
                     allowed with model='reduced': 'thrust_accel', 'residual', 'gains'; or set model='full' or \
                     model='rigid_body' to keep '{mode}'"
                ),
            });
        }
        let params = resolve_params(&self.params)?;
        let reference = resolve_reference(&self.reference, self.episode_secs)?;
        let wind = resolve_wind(&self.wind, self.dryden)?;
        let resample_seeds = matches!(reference, ReferenceConfig::RandomSmooth(_))
            || wind.iter().any(|w| matches!(w, WindConfig::Dryden(_)));
        let vehicle_blend = self
            .vehicle_blend
            .as_ref()
            .filter(|v| !v.is_null())
            .map(resolve_vehicle_blend)
            .transpose()?;
        let mut config = EnvConfig::new(Scenario {
            name: name.into(),
            integrator: Integrator::Rk4,
            params,
            model,
            reference,
            wind,
            initial_state: State::default(),
            ..Scenario::default()
        });
        self.apply(&mut config);
        if self.drones > 1 {
            let (reference, start) = self.layout.offsets(self.drones, self.layout_spacing_m);
            config.world.reference_offsets_in_world_m = reference;
            config.world.start_offsets_in_world_m = start;
        }
        config.randomisation.resample_seeds = resample_seeds;
        config.randomisation.vehicle_blend = vehicle_blend;
        config.validated().map_err(|e| relabel(&e))
    }
}

/// The option key behind a config field path, for errors: the declared option whose config path is the
/// field or lies above it (the longest such), with the rest of the path after it; else the path itself.
fn option_key(field: &str) -> String {
    let owner = OPTIONS
        .iter()
        .filter(|o| !o.config_path.is_empty())
        .filter(|o| {
            field == o.config_path
                || field
                    .strip_prefix(o.config_path)
                    .is_some_and(|rest| rest.starts_with(['.', '[']))
        })
        .max_by_key(|o| o.config_path.len());
    match owner {
        Some(o) => format!("{}{}", o.key, &field[o.config_path.len()..]),
        None => field.into(),
    }
}

/// A config validation error, told in terms of the option that caused it.
fn relabel(e: &Error) -> Error {
    let field = match e {
        Error::InvalidConfig { field, .. }
        | Error::InvalidMode { field, .. }
        | Error::InvalidParameter { field, .. } => Some(field.clone()),
        _ => None,
    };
    let mut message = e.to_string();
    let key = field
        .as_deref()
        .map_or_else(|| "options".into(), option_key);
    // The config's path is the user's option: say the option (`config `task.max_tilt_rad`` → `max_tilt_rad`).
    if let Some(field) = field.as_deref()
        && field != key
    {
        message = message.replace(&format!("config `{field}`"), &format!("`{key}`"));
    }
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
            message: format!("invalid {key}: {}", without_aliases(&e.inner().to_string())),
            key,
        }
    })
}

/// serde's "expected one of `a`, `b`" with the kebab-case aliases of 0.1 left out where their snake_case form is
/// listed: the error lists what the user should write.
fn without_aliases(message: &str) -> String {
    const MARK: &str = "expected one of ";
    let Some(at) = message.find(MARK) else {
        return message.to_string();
    };
    let (head, list) = message.split_at(at + MARK.len());
    let items: Vec<&str> = list.split(", ").collect();
    let kept: Vec<&str> = items
        .iter()
        .copied()
        .filter(|item| !(item.contains('-') && items.contains(&item.replace('-', "_").as_str())))
        .collect();
    format!("{head}{}", kept.join(", "))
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
        ActionMode::ThrustAccel,
        ActionMode::RotorSpeeds,
        ActionMode::MotorForces,
        ActionMode::BodyRates,
        ActionMode::Residual,
        ActionMode::Gains,
    ]
    .into_iter()
    .map(|mode| {
        let spelled = serde_json::to_value(mode)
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
    resolve_noting(preset, given).map(|r| (r.options, r.config.into_inner()))
}

/// What [`resolve_noting`] made of the options.
#[derive(Clone, Debug, PartialEq)]
pub struct Resolved {
    /// The preset with the given options over it.
    pub options: EnvOptions,
    /// The validated config (validated here, once: an env built from it does not check it again).
    pub config: ValidConfig,
    /// `(old, new)` for every deprecated key that was given (the caller tells the user, once).
    pub deprecated: Vec<(&'static str, &'static str)>,
}

/// [`resolve`], telling which deprecated keys were used (they are taken as their new names).
///
/// # Errors
/// As [`resolve`]; also a key given under both its old and its new name.
pub fn resolve_noting(preset: &str, given: &Map<String, Value>) -> Result<Resolved> {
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
    let mut deprecated = Vec::new();
    for o in OPTIONS {
        let Some(old) = o.deprecated_key else {
            continue;
        };
        if let Some(v) = given.remove(old) {
            if given.contains_key(o.key) {
                return Err(Error::InvalidOption {
                    key: old.into(),
                    message: format!(
                        "give {new} or its deprecated name {old}, not both",
                        new = o.key
                    ),
                });
            }
            given.insert(o.key.into(), v);
            deprecated.push((old, o.key));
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
            n as f64 * options.physics_dt_secs * f64::from(options.control_decimation);
    }
    let config = options.to_valid_config(&name)?;
    Ok(Resolved {
        options,
        config,
        deprecated,
    })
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
            resolve_toml("preset = \"track\"\nmax_tilt_rad = 0.8\nmass_range_kg = [1.0, 2.0]\n")
                .unwrap();
        let (_, from_json) = resolve(
            "track",
            &given(r#"{"max_tilt_rad": 0.8, "mass_range_kg": [1.0, 2.0]}"#),
        )
        .unwrap();
        assert_eq!(from_toml, from_json);
        for (toml_text, json) in [
            ("max_tilt_rad = -1.0", r#"{"max_tilt_rad": -1.0}"#),
            ("bogus = 1", r#"{"bogus": 1}"#),
            (
                "mass_range_kg = [2.0, 1.0]",
                r#"{"mass_range_kg": [2.0, 1.0]}"#,
            ),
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
    fn every_field_is_declared_once_in_order_with_a_unit_or_a_reason() {
        let Value::Object(fields) = serde_json::to_value(EnvOptions::default()).unwrap() else {
            panic!("options serialise to a table")
        };
        let declared: Vec<&str> = OPTIONS.iter().map(|o| o.key).collect();
        let keys: Vec<&str> = fields.keys().map(String::as_str).collect();
        let (mut a, mut b) = (keys.clone(), declared.clone());
        a.sort_unstable();
        b.sort_unstable();
        assert_eq!(a, b);
        b.dedup();
        assert_eq!(b.len(), declared.len(), "an option declared twice");
        for o in OPTIONS {
            match o.unit {
                OptionUnit::Si { suffix, .. } => {
                    assert!(o.key.ends_with(suffix), "{} lacks {suffix}", o.key);
                }
                OptionUnit::None(why) => assert!(!why.is_empty(), "{}", o.key),
            }
            if let Some(old) = o.deprecated_key {
                assert!(!declared.contains(&old), "{old} is both old and current");
            }
        }
    }

    #[test]
    fn a_deprecated_key_is_its_new_key_and_is_reported() {
        for o in OPTIONS {
            let Some(old) = o.deprecated_key else {
                continue;
            };
            let value =
                serde_json::to_value(EnvOptions::preset("hover").unwrap()).unwrap()[o.key].clone();
            let mut g = Map::new();
            g.insert(old.into(), value.clone());
            let r = resolve_noting("hover", &g).unwrap();
            assert_eq!(r.deprecated, vec![(old, o.key)]);
            let mut h = Map::new();
            h.insert(o.key.into(), value.clone());
            let now = resolve_noting("hover", &h).unwrap();
            assert!(now.deprecated.is_empty());
            assert_eq!(r.config, now.config, "{old}");
            g.insert(o.key.into(), value);
            let e = resolve_noting("hover", &g).unwrap_err();
            assert!(e.to_string().contains("not both"), "{e}");
        }
    }

    #[test]
    fn enum_values_are_snake_case_and_the_old_kebab_case_is_an_alias() {
        let snake = resolve(
            "custom",
            &given(r#"{"model": "rigid_body", "action_mode": "rotor_speeds"}"#),
        )
        .unwrap();
        let kebab = resolve(
            "custom",
            &given(r#"{"model": "rigid-body", "action_mode": "rotor-speeds"}"#),
        )
        .unwrap();
        assert_eq!(snake, kebab);
        let text = serde_json::to_string(&snake.1).unwrap();
        assert!(
            text.contains(r#""type":"rigid_body""#)
                && text.contains(r#""action_mode":"rotor_speeds""#),
            "{text}"
        );
        let old = text
            .replace(r#""type":"rigid_body""#, r#""type":"rigid-body""#)
            .replace(
                r#""action_mode":"rotor_speeds""#,
                r#""action_mode":"rotor-speeds""#,
            );
        assert_eq!(serde_json::from_str::<EnvConfig>(&old).unwrap(), snake.1);
    }

    #[test]
    fn errors_at_a_config_path_name_the_declared_option() {
        assert_eq!(
            option_key("model.motor_time_constant_secs"),
            "motor_time_constant_secs"
        );
        assert_eq!(option_key("task.reward.crash"), "reward_weights.crash");
        assert_eq!(option_key("params.mass_kg"), "params.mass_kg");
        assert_eq!(option_key("duration_secs"), "episode_secs");
        assert_eq!(
            option_key("randomisation.vehicle_blend.fraction_range"),
            "vehicle_blend.fraction_range"
        );
        assert_eq!(option_key("randomisation.mass_range_kg"), "mass_range_kg");
        assert_eq!(
            option_key("task.max_tilt_rad_extra"),
            "task.max_tilt_rad_extra"
        );
    }

    #[test]
    fn errors_name_the_option_the_user_wrote() {
        let cases = [
            (
                r#"{"bogus": 1}"#,
                "allowed: action_delay_steps, action_history, action_mode",
            ),
            (
                r#"{"position_noise": 0.1}"#,
                "renamed start_position_spread",
            ),
            (r#"{"physics_dt_secs": 0.5}"#, "physics_dt_secs"),
            (r#"{"control_decimation": 2.5}"#, "control_decimation"),
            (r#"{"max_tilt_rad": 4.0}"#, "max_tilt_rad"),
            (r#"{"max_tilt": 4.0}"#, "max_tilt_rad"),
            (r#"{"mass_range_kg": [2.0, 1.0]}"#, "mass_range_kg"),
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
            (r#"{"motor_time_constant_secs": 0.02}"#, "has no effect"),
            (r#"{"dryden": {"altitude_m": 50.0}}"#, "has no effect"),
            (r#"{"scenario": "b"}"#, "PaperArc-v0 only"),
            (
                r#"{"model": "quantum"}"#,
                "expected one of `reduced`, `full`, `rigid_body`",
            ),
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
