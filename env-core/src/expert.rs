//! The expert interface that the environment hosts, and what an expert exposes to the logs.
//!
//! The controllers themselves live in `quadgym-baselines`, which implements [`ExpertSource`]; the env
//! ([`crate::env`]) asks its source for the experts that its `residual` and `gains` action modes and
//! `expert_action` need. An expert has two forms: the scalar [`Expert`] (one vehicle, one call per control step:
//! the reference form, which the benchmark runs) and the [`LaneExpert`] that an env block hosts (one law for the
//! block's lanes, each lane with its own vehicle and memory, one call per step for all of them, equal to the
//! scalar form lane by lane). A source without a lane form is hosted through [`ScalarLanes`], one scalar expert
//! per lane. The env, the recorder and the bindings see an expert only through these traits and the record of one
//! control call, [`Internals`]: per channel (x, y, z, θ, φ, ψ, [`Channel`] order) the error, its rate, the sliding
//! surface, the gains in use, the switching term and the channel command, plus the commanded tilt and its
//! filtered rate.
//!
//! ```text
//! EnvConfig.expert (ExpertSettings) ─► ExpertSource::build_lanes(role, nominal, lanes) ─► Box<dyn LaneExpert>
//!                                      per block (or ScalarLanes over ExpertSource::build)
//!     residual mode: ExpertRole::ResidualBase (AF-PD-SMC) + the action's correction
//!     gains mode:    ExpertRole::GainsLaw (PD-SMC whose k_p, k_d the action sets per lane)
//!     expert_action: ExpertRole::Named("af-pd-smc" | …), registered on first use, then following the episodes
//!                    of the lanes that asked
//!     every episode: LaneExpert::reset_lane, or set_lane with the episode's vehicle (vehicle_blend)
//! ```

use serde::{Deserialize, Serialize};

use crate::error::{Error, Result};
use crate::params::QuadrotorParams;
use crate::reference::RefSample;
use crate::simd::SimdLevel;
use crate::state::{PlantInput, State};

/// A controller as the env hosts it: reset, a control call, its internals, and (for the `gains` action mode)
/// its PD gains.
pub trait Expert: Send + Sync + std::fmt::Debug {
    /// Short name (`af-pd-smc`, `pid`, …).
    fn name(&self) -> &str;
    /// Forgets all internal state (filters, integrators); called at every episode start.
    fn reset(&mut self);
    /// The plant input for `state` and `reference` at `t_secs`.
    ///
    /// # Errors
    /// [`Error::Expert`] for a state or reference it cannot handle; a failed call leaves the expert unchanged.
    fn control(&mut self, t_secs: f64, state: &State, reference: &RefSample) -> Result<PlantInput>;
    /// The internals of the last successful control call.
    fn internals(&self) -> Internals;
    /// A boxed copy (the env evaluates `expert_action` on a copy, so that asking does not advance the expert).
    fn clone_box(&self) -> Box<dyn Expert>;
    /// The (k_p, k_d) per channel at the middle of the expert's gain range: the gains that the `gains` action
    /// mode scales, and against which `expert_action` in that mode expresses an expert's gains. `None` for an
    /// expert without PD-SMC gains.
    fn middle_gains(&self) -> Option<([f64; 6], [f64; 6])> {
        None
    }
    /// Sets the (k_p, k_d) per channel of the next control calls.
    ///
    /// # Errors
    /// [`Error::Expert`] for an expert whose gains are not set from outside.
    fn set_gains(&mut self, kp: [f64; 6], kd: [f64; 6]) -> Result<()> {
        let _ = (kp, kd);
        Err(Error::Expert {
            expert: self.name().to_string(),
            message: "its gains are not set from outside".into(),
            bad_input: true,
        })
    }
}

impl Clone for Box<dyn Expert> {
    fn clone(&self) -> Self {
        self.clone_box()
    }
}

/// Which expert the env asks its source for.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum ExpertRole<'a> {
    /// The base command of the `residual` action mode (AF-PD-SMC in `quadgym-baselines`).
    ResidualBase,
    /// The law of the `gains` action mode: a PD-SMC whose gains the action sets ([`Expert::set_gains`]).
    GainsLaw,
    /// An expert by name, for `expert_action`.
    Named(&'a str),
}

/// Builds the experts of an env. `quadgym-baselines` implements it; [`NoExperts`] is the source of an env that
/// needs none.
pub trait ExpertSource: Send + Sync + std::fmt::Debug {
    /// The names that [`ExpertRole::Named`] accepts.
    fn names(&self) -> Vec<String>;
    /// The expert of `role` for a vehicle with the nominal parameters `nominal` (the scenario's: the experts
    /// never see the randomised plant).
    ///
    /// # Errors
    /// [`Error::UnknownExpert`] for an unknown name, [`Error::Expert`] for settings it cannot use.
    fn build(
        &self,
        role: ExpertRole<'_>,
        nominal: &QuadrotorParams,
        settings: &ExpertSettings,
    ) -> Result<Box<dyn Expert>>;

    /// The expert of `role` for `lanes` (1..=[`MAX_EXPERT_LANES`]) envs side by side, every lane assuming
    /// `nominal` until [`LaneExpert::set_lane`] gives it its own vehicle; `None` (the default) where the source
    /// has no lane form, and the env then hosts one [`Self::build`] expert per lane ([`ScalarLanes`]).
    ///
    /// # Errors
    /// As [`Self::build`].
    fn build_lanes(
        &self,
        role: ExpertRole<'_>,
        nominal: &QuadrotorParams,
        settings: &ExpertSettings,
        lanes: usize,
    ) -> Option<Result<Box<dyn LaneExpert>>> {
        let _ = (role, nominal, settings, lanes);
        None
    }
}

/// Most lanes a [`LaneExpert`] evaluates side by side: the width of the env's blocks.
pub const MAX_EXPERT_LANES: usize = crate::batch::LANES;

/// What the lanes of a [`LaneExpert`] are shown in one control call, one entry per lane (`lanes()` long).
#[derive(Clone, Copy, Debug)]
pub struct LaneInputs<'a> {
    /// The lanes to evaluate; the others are neither read nor changed.
    pub active: &'a [bool],
    /// Time of each lane's episode, s.
    pub t_secs: &'a [f64],
    /// The state each lane's expert sees.
    pub states: &'a [State],
    /// Each lane's reference.
    pub references: &'a [RefSample],
}

/// The hosted expert of a block of envs: one law shared by its lanes, each lane with its own vehicle and
/// memory, evaluated over all lanes in one call. A lane's results equal those of the scalar [`Expert`] that
/// [`ExpertSource::build`] gives for its vehicle, called with the same sequence of inputs (the lane form of
/// `quadgym-baselines` is equal to the last bit, at every SIMD level).
pub trait LaneExpert: Send + Sync + std::fmt::Debug {
    /// Short name, as [`Expert::name`].
    fn name(&self) -> &str;
    /// Number of lanes.
    fn lanes(&self) -> usize;
    /// Gives lane `l` the expert for a vehicle with the nominal parameters `nominal`, with no memory.
    ///
    /// # Errors
    /// As [`ExpertSource::build`]; the lane is then unchanged.
    fn set_lane(&mut self, l: usize, nominal: &QuadrotorParams) -> Result<()>;
    /// Forgets lane `l`'s memory (filters, integrators): [`Expert::reset`].
    fn reset_lane(&mut self, l: usize);
    /// One control call of the lanes in `inputs.active`: `out[l]` becomes lane l's plant input or its error
    /// ([`Expert::control`]: a failed lane keeps its memory). `out` is `lanes()` long; inactive lanes' entries are
    /// left as they are.
    fn control(&mut self, simd: SimdLevel, inputs: &LaneInputs<'_>, out: &mut [Result<PlantInput>]);
    /// The internals of lane `l`'s last successful control call.
    fn internals(&self, l: usize) -> Internals;
    /// A boxed copy.
    fn clone_box(&self) -> Box<dyn LaneExpert>;
    /// As [`Expert::middle_gains`] (the same for every lane: the gains are the law's, not the vehicle's).
    fn middle_gains(&self) -> Option<([f64; 6], [f64; 6])> {
        None
    }
    /// Sets lane `l`'s (k_p, k_d) per channel for the next control calls: [`Expert::set_gains`].
    ///
    /// # Errors
    /// [`Error::Expert`] for an expert whose gains are not set from outside.
    fn set_gains(&mut self, l: usize, kp: [f64; 6], kd: [f64; 6]) -> Result<()> {
        let _ = (l, kp, kd);
        Err(Error::Expert {
            expert: self.name().to_string(),
            message: "its gains are not set from outside".into(),
            bad_input: true,
        })
    }
}

impl Clone for Box<dyn LaneExpert> {
    fn clone(&self) -> Self {
        self.clone_box()
    }
}

/// Which expert a [`ScalarLanes`] builds, owned.
#[derive(Clone, Debug, PartialEq, Eq)]
enum OwnedRole {
    ResidualBase,
    GainsLaw,
    Named(String),
}

impl OwnedRole {
    fn of(role: ExpertRole<'_>) -> Self {
        match role {
            ExpertRole::ResidualBase => Self::ResidualBase,
            ExpertRole::GainsLaw => Self::GainsLaw,
            ExpertRole::Named(name) => Self::Named(name.to_string()),
        }
    }

    fn role(&self) -> ExpertRole<'_> {
        match self {
            Self::ResidualBase => ExpertRole::ResidualBase,
            Self::GainsLaw => ExpertRole::GainsLaw,
            Self::Named(name) => ExpertRole::Named(name),
        }
    }
}

/// The lane form of a source without one: one scalar [`Expert`] per lane, called lane by lane.
#[derive(Clone, Debug)]
pub struct ScalarLanes {
    source: std::sync::Arc<dyn ExpertSource>,
    role: OwnedRole,
    settings: ExpertSettings,
    experts: Vec<Box<dyn Expert>>,
}

impl ScalarLanes {
    /// `lanes` experts of `role` from `source`, each for `nominal`.
    ///
    /// # Errors
    /// The source's [`ExpertSource::build`] error.
    pub fn new(
        source: std::sync::Arc<dyn ExpertSource>,
        role: ExpertRole<'_>,
        nominal: &QuadrotorParams,
        settings: &ExpertSettings,
        lanes: usize,
    ) -> Result<Self> {
        let expert = source.build(role, nominal, settings)?;
        Ok(Self {
            source,
            role: OwnedRole::of(role),
            settings: *settings,
            experts: vec![expert; lanes.clamp(1, MAX_EXPERT_LANES)],
        })
    }
}

impl LaneExpert for ScalarLanes {
    fn name(&self) -> &str {
        self.experts.first().map_or("", |e| e.name())
    }

    fn lanes(&self) -> usize {
        self.experts.len()
    }

    fn set_lane(&mut self, l: usize, nominal: &QuadrotorParams) -> Result<()> {
        let expert = self
            .source
            .build(self.role.role(), nominal, &self.settings)?;
        if let Some(slot) = self.experts.get_mut(l) {
            *slot = expert;
        }
        Ok(())
    }

    fn reset_lane(&mut self, l: usize) {
        if let Some(e) = self.experts.get_mut(l) {
            e.reset();
        }
    }

    fn control(
        &mut self,
        _simd: SimdLevel,
        inputs: &LaneInputs<'_>,
        out: &mut [Result<PlantInput>],
    ) {
        for (l, e) in self.experts.iter_mut().enumerate() {
            if inputs.active.get(l) == Some(&true) {
                out[l] = e.control(inputs.t_secs[l], &inputs.states[l], &inputs.references[l]);
            }
        }
    }

    fn internals(&self, l: usize) -> Internals {
        self.experts
            .get(l)
            .map(|e| e.internals())
            .unwrap_or_default()
    }

    fn clone_box(&self) -> Box<dyn LaneExpert> {
        Box::new(self.clone())
    }

    fn middle_gains(&self) -> Option<([f64; 6], [f64; 6])> {
        self.experts.first().and_then(|e| e.middle_gains())
    }

    fn set_gains(&mut self, l: usize, kp: [f64; 6], kd: [f64; 6]) -> Result<()> {
        match self.experts.get_mut(l) {
            Some(e) => e.set_gains(kp, kd),
            None => Ok(()),
        }
    }
}

/// The source of an env without experts: every request is an [`Error::UnknownExpert`]. Envs in the
/// `thrust-accel` and `rotor-speeds` modes run with it; `expert_action` then fails with a clear error.
#[derive(Clone, Copy, Debug, Default)]
pub struct NoExperts;

impl ExpertSource for NoExperts {
    fn names(&self) -> Vec<String> {
        Vec::new()
    }

    fn build(
        &self,
        role: ExpertRole<'_>,
        _nominal: &QuadrotorParams,
        _settings: &ExpertSettings,
    ) -> Result<Box<dyn Expert>> {
        let name = match role {
            ExpertRole::ResidualBase => "the residual base",
            ExpertRole::GainsLaw => "the gains law",
            ExpertRole::Named(name) => name,
        };
        Err(Error::UnknownExpert {
            name: name.into(),
            known:
                "none (this env was built without an expert source; quadgym-baselines provides one)"
                    .into(),
        })
    }
}

/// The settings the env hands to its expert source.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ExpertSettings {
    /// Relative spread of the PD-SMC experts' a / b / c gains, in [0, 1): 0.02 reproduces the paper's
    /// 51/50/49. Default 0.02.
    pub gain_spread: f64,
    /// The tilt law works in the yaw frame: the horizontal demand is rotated by −ψ before θ_d and φ_d are
    /// taken from it. The paper's law (Eq. 23-24) ignores the yaw, which its model (Eq. 2-3) allows; the
    /// rigid-body model couples yaw into translation, and at the paper's ψ = π/3 every expert diverges
    /// without this. Default false (the paper).
    #[serde(default)]
    pub yaw_aware_tilt: bool,
}

impl Default for ExpertSettings {
    fn default() -> Self {
        Self {
            gain_spread: 0.02,
            yaw_aware_tilt: false,
        }
    }
}

impl ExpertSettings {
    /// Checks the values.
    ///
    /// # Errors
    /// [`Error::InvalidConfig`] naming `expert.gain_spread`.
    pub fn validate(&self) -> Result<()> {
        if !(self.gain_spread.is_finite() && (0.0..1.0).contains(&self.gain_spread)) {
            return Err(Error::InvalidConfig {
                field: "expert.gain_spread".into(),
                reason: format!("{} must be in [0, 1)", self.gain_spread),
            });
        }
        Ok(())
    }
}

/// The six channels, in the order used by [`Internals::channels`].
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Channel {
    /// x position.
    X = 0,
    /// y position.
    Y = 1,
    /// z position (altitude).
    Z = 2,
    /// θ, pitch.
    Pitch = 3,
    /// φ, roll.
    Roll = 4,
    /// ψ, yaw.
    Yaw = 5,
}

/// Channel names in [`Channel`] order.
pub const CHANNEL_NAMES: [&str; 6] = ["x", "y", "z", "theta", "phi", "psi"];

impl Channel {
    /// All channels in order.
    pub const ALL: [Self; 6] = [
        Self::X,
        Self::Y,
        Self::Z,
        Self::Pitch,
        Self::Roll,
        Self::Yaw,
    ];

    /// True for θ, φ, ψ.
    pub fn is_angle(self) -> bool {
        matches!(self, Self::Pitch | Self::Roll | Self::Yaw)
    }
}

/// What one channel law computed in the last control call.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct ChannelInternals {
    /// e = r − y (m or rad).
    pub error: f64,
    /// ė = ṙ − ẏ (m/s or rad/s).
    pub error_rate: f64,
    /// s = e + λ ė (0 for PID, which has no surface).
    pub surface: f64,
    /// k_p in use (1/s²).
    pub kp: f64,
    /// k_d in use (1/s).
    pub kd: f64,
    /// The switching term k sat(s/ζ) (for PID: the integral term).
    pub switching: f64,
    /// The channel's output ν (m/s² or rad/s²), before drag compensation and mapping.
    pub command: f64,
}

/// A record of a controller's internals after a control call.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Internals {
    /// Per channel, in [`Channel`] order.
    pub channels: [ChannelInternals; 6],
    /// Commanded pitch θ_d, rad.
    pub pitch_desired_rad: f64,
    /// Commanded roll φ_d, rad.
    pub roll_desired_rad: f64,
    /// Filtered θ̇_d, rad/s.
    pub pitch_rate_desired_radps: f64,
    /// Filtered φ̇_d, rad/s.
    pub roll_rate_desired_radps: f64,
}
