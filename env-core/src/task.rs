//! The RL task, split functionally: [`observation`], [`reward`], [`termination`], each written once over `L`
//! envs side by side ([`observation_lanes`], [`reward_lanes`], [`termination_lanes`]) for the batched env's
//! SIMD lanes; the scalar functions are the one-lane case.
//!
//! **Observation** (float32, in this order; `H` = [`TaskConfig::lookahead_steps`], `A` = action size):
//!
//! | slice | content | unit | bound |
//! |---|---|---|---|
//! | 0..3 | position error r − p, world frame | m | ±[`OBS_LIMIT`] |
//! | 3..6 | velocity error ṙ − ṗ, world frame | m/s | ±[`OBS_LIMIT`] |
//! | 6..12 | sin θ, cos θ, sin φ, cos φ, sin ψ, cos ψ | – | ±1 |
//! | 12..15 | θ̇, φ̇, ψ̇ | rad/s | ±[`OBS_LIMIT`] |
//! | 15..15+3H | r(t + k Δ) − p for k = 1..H | m | ±[`OBS_LIMIT`] |
//! | 15+3H..15+3H+kA | the last k actions, newest first (k = [`TaskConfig::action_history`]) | – | ±1 |
//! | next, if [`TaskConfig::observe_yaw_error`] | the yaw error ψ_d − ψ, wrapped to [−π, π) ([`wrap_angle_rad`]) | rad | ±π |
//! | last, if [`TaskConfig::observe_hover_thrust`] | the plant's hover thrust over its full rotor thrust | – | [0, 1] |
//!
//! [`OBSERVATION_SEGMENTS`] is this table as data: [`TaskConfig::observation_layout`] gives it for a config, and
//! [`observation_layout_doc`] writes it with symbolic sizes (for `help()` of the Python envs). Values beyond a
//! bound are clipped to it, so every observation lies in the space.
//!
//! **Reward** = tracking + effort + smoothness + alive + crash (added in that order, so the total is exactly the
//! sum of the terms):
//! tracking = −w_t (|r − p| + 0.1 |ṙ − ṗ|) − w_ψ |wrap(ψ_d − ψ)|, effort = −w_e |a|² / A,
//! smoothness = −w_s |a − a_prev|² / A, alive = +w_a, crash = −w_c on the step that terminates.
//!
//! **Termination**: below the ground, a tilt over [`TaskConfig::max_tilt_rad`], a position error over
//! [`TaskConfig::max_position_error_m`], or a non-finite state. Truncation is the episode length.
//!
//! **Success** ([`episode_success`], `info["is_success"]` at an episode's end, and `quadgym-compare`'s success
//! column): the episode was not terminated, and every state from [`METRIC_WINDOW_START_SECS`] on (before the
//! last step, as a recorded episode's rows) stayed within [`SUCCESS_MAX_ERROR_M`] of the reference.

use serde::{Deserialize, Serialize};

use crate::reference::{RefSample, Reference};
use crate::state::{STATE_DIM, State};

/// Most look-ahead points an observation may hold ([`TaskConfig::lookahead_steps`]).
pub const MAX_LOOKAHEAD_STEPS: usize = 1000;

/// Clip bound of the unbounded observation components.
pub const OBS_LIMIT: f32 = 50.0;

/// Start of the window over which an episode is scored, s: the tracking metrics of docs/paper.md §4 (after
/// the take-off) and [`episode_success`].
pub const METRIC_WINDOW_START_SECS: f64 = 5.0;

/// The largest position error |r − p| a successful episode reaches in its scored window, m (exclusive).
pub const SUCCESS_MAX_ERROR_M: f64 = 0.5;

/// Whether an episode that ended succeeded: not `terminated`, and the largest position error of its states
/// from [`METRIC_WINDOW_START_SECS`] on (0 for an episode that ended before) under [`SUCCESS_MAX_ERROR_M`].
#[must_use]
pub fn episode_success(terminated: bool, window_max_error_m: f64) -> bool {
    !terminated && window_max_error_m < SUCCESS_MAX_ERROR_M
}

/// Reward weights.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct RewardWeights {
    /// w_t, per metre of error. Default 1.
    pub tracking: f64,
    /// w_ψ, per radian of yaw error |wrap(ψ_d − ψ)|, part of the tracking term. Default 0: the position task.
    pub yaw: f64,
    /// w_e. Default 0.05.
    pub effort: f64,
    /// w_s. Default 0.05.
    pub smoothness: f64,
    /// w_a, per step. Default 0.5.
    pub alive: f64,
    /// w_c, once. Default 50.
    pub crash: f64,
}

impl Default for RewardWeights {
    fn default() -> Self {
        Self {
            tracking: 1.0,
            yaw: 0.0,
            effort: 0.05,
            smoothness: 0.05,
            alive: 0.5,
            crash: 50.0,
        }
    }
}

/// Task settings.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct TaskConfig {
    /// Look-ahead points H, at most [`MAX_LOOKAHEAD_STEPS`]. Default 3.
    pub lookahead_steps: usize,
    /// Spacing Δ of the look-ahead points, s. Default 0.1.
    pub lookahead_dt_secs: f64,
    /// Reward weights.
    pub reward: RewardWeights,
    /// Terminate below this altitude, m. Default −0.05 (a vehicle resting at z = 0 is not crashed).
    pub ground_z_m: f64,
    /// Terminate when |θ| or |φ| exceeds this, rad, in (0, π]. Default 1.2.
    pub max_tilt_rad: f64,
    /// Terminate when |r − p| exceeds this, m. Default 5.
    pub max_position_error_m: f64,
    /// The policy's last k actions at the end of the observation, newest first (zeros before the episode's
    /// first actions), in 1..=[`MAX_ACTION_HISTORY`]. Default 1: the previous action only.
    pub action_history: usize,
    /// End the observation with the plant's hover thrust as a fraction of its full rotor thrust,
    /// m g / (4 b Ω_max²) of the episode's plant as drawn, in (0, 1] (a model with rotors only). Default false.
    #[serde(default)]
    pub observe_hover_thrust: bool,
    /// Add the yaw error ψ_d − ψ (wrapped to [−π, π)) to the observation, before the hover thrust: what a
    /// policy needs to follow a reference's yaw (the random references turn it by up to
    /// `max_yaw_amplitude_rad`). Default false.
    #[serde(default)]
    pub observe_yaw_error: bool,
}

/// Most actions an observation can hold.
pub const MAX_ACTION_HISTORY: usize = 64;

impl Default for TaskConfig {
    fn default() -> Self {
        Self {
            lookahead_steps: 3,
            lookahead_dt_secs: 0.1,
            reward: RewardWeights::default(),
            ground_z_m: -0.05,
            max_tilt_rad: 1.2,
            max_position_error_m: 5.0,
            action_history: 1,
            observe_hover_thrust: false,
            observe_yaw_error: false,
        }
    }
}

/// How many components an observation segment holds.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum SegmentLen {
    /// Always this many.
    Fixed(usize),
    /// Three per look-ahead point: 3H.
    Lookahead,
    /// One action per remembered step: k A.
    ActionHistory,
    /// One, when [`TaskConfig::observe_yaw_error`] is on; else none.
    YawError,
    /// One, when [`TaskConfig::observe_hover_thrust`] is on; else none.
    HoverThrust,
}

/// What a segment of the observation is computed from: one variant per row of the module's table, so that
/// every writer of the observation (the lanes here, the C builder of [`crate::codegen`]) matches them all.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum SegmentSource {
    /// r − p.
    PositionError,
    /// ṙ − ṗ.
    VelocityError,
    /// sin and cos of θ, φ, ψ.
    AttitudeSinCos,
    /// θ̇, φ̇, ψ̇.
    AttitudeRates,
    /// r(t + kΔ) − p.
    Lookahead,
    /// The last k actions.
    ActionHistory,
    /// wrap(ψ_d − ψ).
    YawError,
    /// m g / (4 b Ω_max²).
    HoverThrust,
}

/// One segment of the observation: the rows of the module's table, in order.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ObservationSegment {
    /// What it is computed from.
    pub source: SegmentSource,
    /// What it holds.
    pub content: &'static str,
    /// Its unit (`–` for none).
    pub unit: &'static str,
    /// Its size.
    pub len: SegmentLen,
    /// The lower bound of each component.
    pub low: f32,
    /// The upper bound of each component.
    pub high: f32,
}

/// The observation, segment by segment, as [`observation`] writes it.
pub const OBSERVATION_SEGMENTS: [ObservationSegment; 8] = [
    ObservationSegment {
        source: SegmentSource::PositionError,
        content: "position error r − p, world frame",
        unit: "m",
        len: SegmentLen::Fixed(3),
        low: -OBS_LIMIT,
        high: OBS_LIMIT,
    },
    ObservationSegment {
        source: SegmentSource::VelocityError,
        content: "velocity error ṙ − ṗ, world frame",
        unit: "m/s",
        len: SegmentLen::Fixed(3),
        low: -OBS_LIMIT,
        high: OBS_LIMIT,
    },
    ObservationSegment {
        source: SegmentSource::AttitudeSinCos,
        content: "sin θ, cos θ, sin φ, cos φ, sin ψ, cos ψ",
        unit: "–",
        len: SegmentLen::Fixed(6),
        low: -1.0,
        high: 1.0,
    },
    ObservationSegment {
        source: SegmentSource::AttitudeRates,
        content: "angular rates θ̇, φ̇, ψ̇",
        unit: "rad/s",
        len: SegmentLen::Fixed(3),
        low: -OBS_LIMIT,
        high: OBS_LIMIT,
    },
    ObservationSegment {
        source: SegmentSource::Lookahead,
        content: "look-ahead r(t + kΔ) − p, k = 1..H (H = lookahead_steps, Δ = lookahead_dt_secs), world frame",
        unit: "m",
        len: SegmentLen::Lookahead,
        low: -OBS_LIMIT,
        high: OBS_LIMIT,
    },
    ObservationSegment {
        source: SegmentSource::ActionHistory,
        content: "the last k actions, newest first (k = action_history, A = action size; zeros before the first)",
        unit: "–",
        len: SegmentLen::ActionHistory,
        low: -1.0,
        high: 1.0,
    },
    ObservationSegment {
        source: SegmentSource::YawError,
        content: "yaw error ψ_d − ψ, wrapped to [−π, π) (only with observe_yaw_error)",
        unit: "rad",
        len: SegmentLen::YawError,
        low: -std::f32::consts::PI,
        high: std::f32::consts::PI,
    },
    ObservationSegment {
        source: SegmentSource::HoverThrust,
        content: "hover thrust over full rotor thrust, m g / (4 b Ω_max²) (only with observe_hover_thrust)",
        unit: "–",
        len: SegmentLen::HoverThrust,
        low: 0.0,
        high: 1.0,
    },
];

/// [`OBSERVATION_SEGMENTS`] as `(index range, content, unit, bound)` rows with symbolic sizes (H look-ahead
/// points, k past actions of size A), for documentation.
pub fn observation_layout_doc() -> Vec<(String, &'static str, &'static str, String)> {
    let mut start = String::from("0");
    let mut fixed = 0usize;
    let mut symbolic = String::new();
    let mut rows = Vec::new();
    for seg in OBSERVATION_SEGMENTS {
        let (add_fixed, add_symbol) = match seg.len {
            SegmentLen::Fixed(n) => (n, ""),
            SegmentLen::Lookahead => (0, "+3H"),
            SegmentLen::ActionHistory => (0, "+kA"),
            SegmentLen::YawError | SegmentLen::HoverThrust => (1, ""),
        };
        let end = |fixed: usize, symbolic: &str| {
            if symbolic.is_empty() {
                fixed.to_string()
            } else {
                format!("{fixed}{symbolic}")
            }
        };
        let next_fixed = fixed + add_fixed;
        let next_symbolic = format!("{symbolic}{add_symbol}");
        let range = if seg.len == SegmentLen::HoverThrust {
            "last".to_string()
        } else if seg.len == SegmentLen::YawError {
            // Optional, so the index after the action history, whatever the hover thrust does after it.
            start.clone()
        } else if next_symbolic.is_empty() {
            format!("{fixed}-{}", next_fixed - 1)
        } else {
            format!("{start} … {}−1", end(next_fixed, &next_symbolic))
        };
        // The bounds are exact constants: a symmetric pair is the same number with the sign flipped.
        let bound = if seg.low.to_bits() == (-seg.high).to_bits() {
            format!("±{}", seg.high)
        } else {
            format!("[{}, {}]", seg.low, seg.high)
        };
        rows.push((range, seg.content, seg.unit, bound));
        fixed = next_fixed;
        symbolic = next_symbolic;
        start = end(fixed, &symbolic);
    }
    rows
}

impl TaskConfig {
    /// Observation length for an action of size `action_size` (the sum of [`Self::observation_layout`]'s
    /// lengths, written out because the batch asks for it on every step).
    pub fn observation_size(&self, action_size: usize) -> usize {
        15 + 3 * self.lookahead_steps
            + self.action_history.max(1) * action_size
            + usize::from(self.observe_yaw_error)
            + usize::from(self.observe_hover_thrust)
    }

    /// [`OBSERVATION_SEGMENTS`] for this config: `(first index, length, segment)`, empty segments left out.
    pub fn observation_layout(
        &self,
        action_size: usize,
    ) -> Vec<(usize, usize, ObservationSegment)> {
        let mut start = 0;
        let mut out = Vec::with_capacity(OBSERVATION_SEGMENTS.len());
        for seg in OBSERVATION_SEGMENTS {
            let len = match seg.len {
                SegmentLen::Fixed(n) => n,
                SegmentLen::Lookahead => 3 * self.lookahead_steps,
                SegmentLen::ActionHistory => self.action_history.max(1) * action_size,
                SegmentLen::YawError => usize::from(self.observe_yaw_error),
                SegmentLen::HoverThrust => usize::from(self.observe_hover_thrust),
            };
            if len > 0 {
                out.push((start, len, seg));
            }
            start += len;
        }
        out
    }

    /// Lower and upper observation bounds, from [`Self::observation_layout`].
    pub fn observation_bounds(&self, action_size: usize) -> (Vec<f32>, Vec<f32>) {
        let mut low = Vec::with_capacity(self.observation_size(action_size));
        let mut high = Vec::with_capacity(low.capacity());
        for (_, len, seg) in self.observation_layout(action_size) {
            low.extend(std::iter::repeat_n(seg.low, len));
            high.extend(std::iter::repeat_n(seg.high, len));
        }
        (low, high)
    }
}

/// Why an episode terminated.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum TerminationReason {
    /// z below [`TaskConfig::ground_z_m`].
    BelowGround,
    /// |θ| or |φ| over [`TaskConfig::max_tilt_rad`].
    TiltLimit,
    /// Position error over [`TaskConfig::max_position_error_m`].
    OutOfBounds,
    /// A NaN or infinite state component.
    NonFiniteState,
    /// The drone touched another drone of its world ([`crate::env::world`], collisions on).
    Collision,
}

impl TerminationReason {
    /// Every reason, in the order of [`Self::code`].
    pub const ALL: [Self; 5] = [
        Self::BelowGround,
        Self::TiltLimit,
        Self::OutOfBounds,
        Self::NonFiniteState,
        Self::Collision,
    ];

    /// 1 + the reason's index in [`Self::ALL`]: a compact code for arrays of reasons, where 0 means none.
    pub fn code(self) -> u8 {
        match self {
            Self::BelowGround => 1,
            Self::TiltLimit => 2,
            Self::OutOfBounds => 3,
            Self::NonFiniteState => 4,
            Self::Collision => 5,
        }
    }

    /// Kebab-case name, as in `info["termination_reason"]`.
    pub fn name(self) -> &'static str {
        match self {
            Self::BelowGround => "below-ground",
            Self::TiltLimit => "tilt-limit",
            Self::OutOfBounds => "out-of-bounds",
            Self::NonFiniteState => "non-finite-state",
            Self::Collision => "collision",
        }
    }
}

/// The named reward terms of one step.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct RewardTerms {
    /// −w_t (|e_p| + 0.1 |e_v|) − w_ψ |wrap(ψ_d − ψ)|.
    pub tracking: f64,
    /// −w_e |a|² / A.
    pub effort: f64,
    /// −w_s |a − a_prev|² / A.
    pub smoothness: f64,
    /// +w_a.
    pub alive: f64,
    /// −w_c when the step terminates.
    pub crash: f64,
}

impl RewardTerms {
    /// The terms' names in declaration order: the order of [`Self::named`], of [`Self::from_array`], of the
    /// batch output's columns ([`crate::VecOutput::terms`]) and of the logs' reward series.
    pub const NAMES: [&'static str; 5] = ["tracking", "effort", "smoothness", "alive", "crash"];

    /// The terms from their values in [`Self::NAMES`] order.
    pub fn from_array([tracking, effort, smoothness, alive, crash]: [f64; 5]) -> Self {
        Self {
            tracking,
            effort,
            smoothness,
            alive,
            crash,
        }
    }

    /// The values in [`Self::NAMES`] order.
    pub fn to_array(&self) -> [f64; 5] {
        [
            self.tracking,
            self.effort,
            self.smoothness,
            self.alive,
            self.crash,
        ]
    }

    /// The reward: the terms added in declaration order (`0 + tracking + effort + …`).
    pub fn total(&self) -> f64 {
        0.0 + self.tracking + self.effort + self.smoothness + self.alive + self.crash
    }

    /// `(name, value)` in declaration order.
    pub fn named(&self) -> [(&'static str, f64); 5] {
        let values = self.to_array();
        std::array::from_fn(|i| (Self::NAMES[i], values[i]))
    }
}

#[inline(always)]
#[allow(clippy::inline_always)]
fn clip(v: f64) -> f32 {
    // Clipping in f64 first keeps the cast in range.
    #[allow(clippy::cast_possible_truncation)]
    let out = v.clamp(-f64::from(OBS_LIMIT), f64::from(OBS_LIMIT)) as f32;
    if out.is_nan() { 0.0 } else { out }
}

/// What the task reads of the reference for `L` envs side by side (structure of arrays: component `a` of lane
/// `l` is `[a][l]`): the sample now and the look-ahead positions.
#[derive(Clone, Debug, PartialEq)]
pub struct LaneReferences<const L: usize> {
    /// r, world frame, m.
    pub position_in_world_m: [[f64; L]; 3],
    /// ṙ, world frame, m/s.
    pub velocity_in_world_mps: [[f64; L]; 3],
    /// ψ_d, rad (the lane sampler of the random references writes it only when [`TaskConfig::reads_yaw`]).
    pub yaw_rad: [f64; L],
    /// r(t + k Δ) for k = 1..H, world frame, m.
    pub ahead_in_world_m: Vec<[[f64; L]; 3]>,
    /// The look-ahead points of one lane, as [`Reference::positions_ahead`] writes them.
    scratch: Vec<[f64; 3]>,
}

impl<const L: usize> LaneReferences<L> {
    /// Zeros for `lookahead_steps` points.
    pub fn new(lookahead_steps: usize) -> Self {
        Self {
            position_in_world_m: [[0.0; L]; 3],
            velocity_in_world_mps: [[0.0; L]; 3],
            yaw_rad: [0.0; L],
            ahead_in_world_m: vec![[[0.0; L]; 3]; lookahead_steps],
            scratch: vec![[0.0; 3]; lookahead_steps],
        }
    }

    /// Writes lane `l` for a reference that is `r` at all times.
    pub fn set_constant_lane(&mut self, l: usize, r: &RefSample) {
        self.yaw_rad[l] = r.yaw_rad;
        for a in 0..3 {
            self.position_in_world_m[a][l] = r.position_in_world_m[a];
            self.velocity_in_world_mps[a][l] = r.velocity_in_world_mps[a];
            for ahead in &mut self.ahead_in_world_m {
                ahead[a][l] = r.position_in_world_m[a];
            }
        }
    }

    /// Writes lane `l`: `current` is the sample at `t_secs`; the look-ahead points are sampled here.
    #[inline(always)]
    #[allow(clippy::inline_always)] // inlined into the env step's target-feature copies
    pub fn set_lane(
        &mut self,
        l: usize,
        config: &TaskConfig,
        t_secs: f64,
        current: &RefSample,
        reference: &Reference,
    ) {
        self.yaw_rad[l] = current.yaw_rad;
        for a in 0..3 {
            self.position_in_world_m[a][l] = current.position_in_world_m[a];
            self.velocity_in_world_mps[a][l] = current.velocity_in_world_mps[a];
        }
        reference.positions_ahead(t_secs, config.lookahead_dt_secs, &mut self.scratch);
        for (ahead, p) in self.ahead_in_world_m.iter_mut().zip(&self.scratch) {
            for a in 0..3 {
                ahead[a][l] = p[a];
            }
        }
    }
}

/// The observations of `L` envs (state `y` in the [`crate::state`] order, component-major), written as rows of
/// `out` (`L × observation_size`, row-major) for the lanes where `write[l]`. The one implementation of the
/// observation: the scalar [`observation`] is its one-lane case.
#[inline(always)]
#[allow(clippy::inline_always)] // inlined into the env's SIMD step copies
pub fn observation_lanes<const L: usize>(
    config: &TaskConfig,
    y: &[[f64; L]; STATE_DIM],
    references: &LaneReferences<L>,
    previous_action: &[[f64; L]],
    write: &[bool; L],
    out: &mut [f32],
) {
    let n = config.observation_size(previous_action.len());
    let h = config.lookahead_steps;
    // Each component is computed over all lanes at once (vectorised), then scattered into the rows; when every
    // lane is written (every step of a full block), without a branch per store.
    let every = write.iter().all(|w| *w);
    let scatter = |out: &mut [f32], c: usize, v: &[f32; L]| {
        if every {
            for l in 0..L {
                out[l * n + c] = v[l];
            }
        } else {
            for l in 0..L {
                if write[l] {
                    out[l * n + c] = v[l];
                }
            }
        }
    };
    for a in 0..3 {
        scatter(
            out,
            a,
            &clip_lanes(&std::array::from_fn(|l| {
                references.position_in_world_m[a][l] - y[a][l]
            })),
        );
        scatter(
            out,
            3 + a,
            &clip_lanes(&std::array::from_fn(|l| {
                references.velocity_in_world_mps[a][l] - y[6 + a][l]
            })),
        );
        let (sin, cos) = crate::math::sin_cos_lanes(&y[3 + a]);
        scatter(out, 6 + 2 * a, &clip_lanes(&sin));
        scatter(out, 7 + 2 * a, &clip_lanes(&cos));
        scatter(out, 12 + a, &clip_lanes(&y[9 + a]));
    }
    for (k, ahead) in references.ahead_in_world_m.iter().enumerate() {
        for a in 0..3 {
            let v = clip_lanes(&std::array::from_fn(|l| ahead[a][l] - y[a][l]));
            scatter(out, 15 + 3 * k + a, &v);
        }
    }
    for (k, p) in previous_action.iter().enumerate() {
        #[allow(clippy::cast_possible_truncation)]
        let v: [f32; L] = std::array::from_fn(|l| p[l].clamp(-1.0, 1.0) as f32);
        scatter(out, 15 + 3 * h + k, &v);
    }
    if config.observe_yaw_error {
        let at = 15 + 3 * h + config.action_history.max(1) * previous_action.len();
        let v = clip_lanes(&std::array::from_fn(|l| {
            wrap_angle_rad(references.yaw_rad[l] - y[5][l])
        }));
        scatter(out, at, &v);
    }
}

/// `angle_rad` wrapped to [−π, π): `angle − 2π ⌊(angle + π) / 2π⌋`, the same IEEE operations in the exported C.
#[inline(always)]
#[allow(clippy::inline_always)]
#[must_use]
pub fn wrap_angle_rad(angle_rad: f64) -> f64 {
    use std::f64::consts::{PI, TAU};
    angle_rad - TAU * ((angle_rad + PI) / TAU).floor()
}

impl TaskConfig {
    /// Whether the task reads the reference's yaw (the yaw error observed, or a yaw weight in the reward).
    #[must_use]
    pub fn reads_yaw(&self) -> bool {
        self.observe_yaw_error || self.reward.yaw != 0.0
    }
}

/// [`clip`] over lanes.
#[inline(always)]
#[allow(clippy::inline_always)]
fn clip_lanes<const L: usize>(v: &[f64; L]) -> [f32; L] {
    std::array::from_fn(|l| clip(v[l]))
}

fn lanes_of(state: &State) -> [[f64; 1]; STATE_DIM] {
    state.to_array().map(|v| [v])
}

/// The observation of `state` at `t_secs` (see the module docs for the layout), written into `out`.
pub fn observation(
    config: &TaskConfig,
    state: &State,
    t_secs: f64,
    reference: &Reference,
    previous_action: &[f64],
    out: &mut Vec<f32>,
) {
    let mut refs = LaneReferences::<1>::new(config.lookahead_steps);
    refs.set_lane(0, config, t_secs, &reference.sample(t_secs), reference);
    let previous: Vec<[f64; 1]> = previous_action.iter().map(|a| [*a]).collect();
    out.clear();
    out.resize(config.observation_size(previous_action.len()), 0.0);
    observation_lanes(config, &lanes_of(state), &refs, &previous, &[true], out);
}

/// Why each of `L` envs ends its episode, if it does, for the lanes where `check[l]` (the others are `None`).
/// A lane whose state is not finite is [`TerminationReason::NonFiniteState`].
#[inline(always)]
#[allow(clippy::inline_always)]
pub fn termination_lanes<const L: usize>(
    config: &TaskConfig,
    y: &[[f64; L]; STATE_DIM],
    references: &LaneReferences<L>,
    check: &[bool; L],
) -> [Option<TerminationReason>; L] {
    let mut e2 = [0.0; L];
    for a in 0..3 {
        for l in 0..L {
            let d = references.position_in_world_m[a][l] - y[a][l];
            e2[l] += d * d;
        }
    }
    let mut non_finite = [false; L];
    for component in y {
        for l in 0..L {
            non_finite[l] |= !component[l].is_finite();
        }
    }
    let mut out = [None; L];
    for l in 0..L {
        if !check[l] {
            continue;
        }
        out[l] = if non_finite[l] {
            Some(TerminationReason::NonFiniteState)
        } else if y[2][l] < config.ground_z_m {
            Some(TerminationReason::BelowGround)
        } else if y[3][l].abs() > config.max_tilt_rad || y[4][l].abs() > config.max_tilt_rad {
            Some(TerminationReason::TiltLimit)
        } else if e2[l].sqrt() > config.max_position_error_m {
            Some(TerminationReason::OutOfBounds)
        } else {
            None
        };
    }
    out
}

/// Why `state` ends the episode, if it does.
pub fn termination(
    config: &TaskConfig,
    state: &State,
    reference: &RefSample,
) -> Option<TerminationReason> {
    if !state.is_finite() {
        return Some(TerminationReason::NonFiniteState);
    }
    let refs = LaneReferences::<1> {
        position_in_world_m: reference.position_in_world_m.map(|v| [v]),
        velocity_in_world_mps: reference.velocity_in_world_mps.map(|v| [v]),
        yaw_rad: [reference.yaw_rad],
        ahead_in_world_m: Vec::new(),
        scratch: Vec::new(),
    };
    termination_lanes(config, &lanes_of(state), &refs, &[true])[0]
}

/// The reward terms of `L` envs for reaching `y` (tracked against `references`) after the clipped `action`
/// (component-major, `A` entries) that followed `previous_action`; `terminated[l]` adds the crash term.
#[inline(always)]
#[allow(clippy::inline_always)]
pub fn reward_lanes<const L: usize>(
    config: &TaskConfig,
    y: &[[f64; L]; STATE_DIM],
    references: &LaneReferences<L>,
    action: &[[f64; L]],
    previous_action: &[[f64; L]],
    terminated: &[bool; L],
) -> [RewardTerms; L] {
    let w = &config.reward;
    let mut e_p = [0.0; L];
    let mut e_v = [0.0; L];
    for a in 0..3 {
        for l in 0..L {
            let dp = references.position_in_world_m[a][l] - y[a][l];
            let dv = references.velocity_in_world_mps[a][l] - y[6 + a][l];
            e_p[l] += dp * dp;
            e_v[l] += dv * dv;
        }
    }
    let mut effort = [0.0; L];
    let mut change = [0.0; L];
    for (a, p) in action.iter().zip(previous_action) {
        for l in 0..L {
            effort[l] += a[l] * a[l];
            let d = a[l] - p[l];
            change[l] += d * d;
        }
    }
    let n = action.len().max(1) as f64;
    // Only with a yaw weight: the default task's reward keeps its bits.
    let yaw: Option<[f64; L]> = (w.yaw != 0.0)
        .then(|| std::array::from_fn(|l| wrap_angle_rad(references.yaw_rad[l] - y[5][l]).abs()));
    std::array::from_fn(|l| {
        let (p, v) = (e_p[l].sqrt(), e_v[l].sqrt());
        let yaw_error = yaw.map(|e| e[l]);
        let tracking = if p.is_finite() && v.is_finite() && yaw_error.is_none_or(f64::is_finite) {
            let position = -w.tracking * (p + 0.1 * v);
            yaw_error.map_or(position, |e| position - w.yaw * e)
        } else {
            -w.tracking * 1e3
        };
        RewardTerms {
            tracking,
            effort: -w.effort * (effort[l] / n),
            smoothness: -w.smoothness * (change[l] / n),
            alive: w.alive,
            crash: if terminated[l] { -w.crash } else { 0.0 },
        }
    })
}

/// The reward terms for reaching `state` (tracked against `reference`) after `action`.
pub fn reward(
    config: &TaskConfig,
    state: &State,
    reference: &RefSample,
    action: &[f64],
    previous_action: &[f64],
    terminated: bool,
) -> RewardTerms {
    let refs = LaneReferences::<1> {
        position_in_world_m: reference.position_in_world_m.map(|v| [v]),
        velocity_in_world_mps: reference.velocity_in_world_mps.map(|v| [v]),
        yaw_rad: [reference.yaw_rad],
        ahead_in_world_m: Vec::new(),
        scratch: Vec::new(),
    };
    let a: Vec<[f64; 1]> = action.iter().map(|v| [*v]).collect();
    let p: Vec<[f64; 1]> = previous_action.iter().map(|v| [*v]).collect();
    reward_lanes(config, &lanes_of(state), &refs, &a, &p, &[terminated])[0]
}

#[cfg(test)]
mod tests {
    #[test]
    fn termination_codes_index_all_reasons() {
        for (i, r) in TerminationReason::ALL.into_iter().enumerate() {
            assert_eq!(usize::from(r.code()), i + 1, "{r:?}");
        }
    }

    use super::*;
    use crate::reference::ReferenceConfig;

    #[test]
    fn the_layout_sums_to_the_observation_size_and_its_doc_has_every_segment() {
        for lookahead_steps in [0, 1, 3, 7] {
            for action_history in [1, 2, 4] {
                for (observe_hover_thrust, observe_yaw_error) in
                    [(false, false), (true, false), (false, true), (true, true)]
                {
                    for action_size in [4, 12] {
                        let c = TaskConfig {
                            lookahead_steps,
                            action_history,
                            observe_hover_thrust,
                            observe_yaw_error,
                            ..TaskConfig::default()
                        };
                        let layout = c.observation_layout(action_size);
                        let n: usize = layout.iter().map(|(_, len, _)| len).sum();
                        assert_eq!(n, c.observation_size(action_size), "{c:?}");
                        let mut next = 0;
                        for (start, len, _) in &layout {
                            assert_eq!(*start, next, "segments are contiguous");
                            next += len;
                        }
                        assert_eq!(c.observation_bounds(action_size).0.len(), n);
                    }
                }
            }
        }
        let doc = observation_layout_doc();
        assert_eq!(doc.len(), OBSERVATION_SEGMENTS.len());
        assert_eq!(doc[0].0, "0-2");
        assert_eq!(doc[3].0, "12-14");
        assert_eq!(doc[4].0, "15 … 15+3H−1");
        assert_eq!(doc[5].0, "15+3H … 15+3H+kA−1");
        assert_eq!(doc[6].0, "15+3H+kA");
        assert_eq!(doc[7].0, "last");
        assert_eq!(doc[7].3, "[0, 1]");
    }

    #[test]
    fn the_yaw_error_is_wrapped_observed_and_weighed() {
        use std::f64::consts::PI;
        for (angle, wrapped) in [
            (0.0, 0.0),
            (PI, -PI),
            (-PI, -PI),
            (3.0 * PI / 2.0, -PI / 2.0),
            (-7.0, 2.0 * PI - 7.0),
        ] {
            assert!((wrap_angle_rad(angle) - wrapped).abs() < 1e-12, "{angle}");
        }
        let c = TaskConfig {
            observe_yaw_error: true,
            observe_hover_thrust: true,
            reward: RewardWeights {
                yaw: 0.5,
                ..RewardWeights::default()
            },
            ..TaskConfig::default()
        };
        let reference = Reference::new(&ReferenceConfig::paper_arc(), 0).unwrap();
        let now = reference.sample(10.0);
        let mut s = State::at_rest(now.position_in_world_m);
        s.attitude_rad[2] = now.yaw_rad + 2.0 * PI - 0.25;
        let mut obs = Vec::new();
        observation(&c, &s, 10.0, &reference, &[0.0; 4], &mut obs);
        assert_eq!(obs.len(), c.observation_size(4));
        let at = c.observation_size(4) - 2;
        assert!((f64::from(obs[at]) - 0.25).abs() < 1e-6, "{}", obs[at]);
        let with = reward(&c, &s, &now, &[0.0; 4], &[0.0; 4], false);
        let without = reward(
            &TaskConfig::default(),
            &s,
            &now,
            &[0.0; 4],
            &[0.0; 4],
            false,
        );
        assert!((with.tracking - (without.tracking - 0.5 * 0.25)).abs() < 1e-9);
        assert_eq!(without.to_array(), {
            let mut d = c;
            d.reward.yaw = 0.0;
            reward(&d, &s, &now, &[0.0; 4], &[0.0; 4], false).to_array()
        });
    }

    #[test]
    fn observation_layout_and_bounds() {
        let c = TaskConfig::default();
        let reference = Reference::new(&ReferenceConfig::paper_arc(), 0).unwrap();
        let mut s = State::at_rest([0.0, 0.0, 0.0]);
        s.attitude_rad = [0.1, -0.2, 1.0];
        s.velocity_in_world_mps = [1e6, 0.0, 0.0];
        let mut obs = Vec::new();
        observation(&c, &s, 10.0, &reference, &[0.5, -2.0], &mut obs);
        assert_eq!(obs.len(), c.observation_size(2));
        let (lo, hi) = c.observation_bounds(2);
        for (i, v) in obs.iter().enumerate() {
            assert!(*v >= lo[i] && *v <= hi[i], "component {i} = {v}");
        }
        assert_eq!(obs[3], -OBS_LIMIT, "clipped velocity error");
        assert!((obs[6] - 0.1_f32.sin()).abs() < 1e-6);
        assert_eq!(&obs[obs.len() - 2..], &[0.5, -1.0]);
    }

    #[test]
    fn reward_is_the_sum_of_its_terms_and_termination_reasons() {
        let c = TaskConfig::default();
        let r = RefSample {
            position_in_world_m: [0.0, 0.0, 2.0],
            ..RefSample::default()
        };
        let s = State::at_rest([0.3, 0.0, 2.0]);
        let terms = reward(&c, &s, &r, &[0.1, 0.2], &[0.0, 0.0], false);
        assert!((terms.tracking + 0.3).abs() < 1e-12);
        assert_eq!(
            terms.total(),
            terms.named().iter().fold(0.0, |acc, (_, v)| acc + v)
        );
        assert_eq!(termination(&c, &s, &r), None);
        assert_eq!(
            termination(&c, &State::at_rest([0.0, 0.0, -1.0]), &r),
            Some(TerminationReason::BelowGround)
        );
        let mut tilted = s;
        tilted.attitude_rad[1] = 1.3;
        assert_eq!(
            termination(&c, &tilted, &r),
            Some(TerminationReason::TiltLimit)
        );
        assert_eq!(
            termination(&c, &State::at_rest([9.0, 0.0, 2.0]), &r),
            Some(TerminationReason::OutOfBounds)
        );
        let mut nan = s;
        nan.velocity_in_world_mps[0] = f64::NAN;
        assert_eq!(
            termination(&c, &nan, &r),
            Some(TerminationReason::NonFiniteState)
        );
    }
}
