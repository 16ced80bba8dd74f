//! The one implementation of the environment: a block of up to `L` envs side by side.
//!
//! A [`Block`] holds the rigid-body states of its envs component-major (`y[component][lane]`), like
//! [`crate::batch`], and everything else per env ([`LaneEnv`]: generator, plant, wind, reference, experts,
//! counters). One call ([`Block::step`] / [`Block::reset`]) runs, for all its envs:
//!
//! ```text
//! actions ─► clip ─► action map per env (thrust-accel, rotor-speeds; residual / gains ask the env's expert)
//!         ─► decimation loop: wind per env ─► one RK step over all lanes (SIMD) ─► finiteness per lane
//!         ─► reference per env ─► termination, reward, observation over all lanes
//!         ─► autoreset (NEXT_STEP: on the next call; SAME_STEP: now, keeping the final observation)
//! ```
//!
//! The scalar env is the block of one lane (`L = 1`) and the batched env runs blocks of [`crate::batch::LANES`]:
//! lanes never mix, and every lane operation is the same IEEE arithmetic in the same order whatever `L`, so env
//! i of a batch equals a scalar env seeded `seed + i` bit for bit.
//!
//! Files: this one holds the block, its reset and the step's orchestration (autoreset included); `action.rs`
//! the action modes (forward map and inverse expert map); `episode.rs` the per-episode draws and the lane's
//! reset; `physics.rs` the decimation loop.

mod action;
mod episode;
mod physics;

use std::collections::{BTreeMap, VecDeque};
use std::sync::Arc;

use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

use crate::env::config::{ActionMode, EnvConfig, ValidConfig};
use crate::error::{Error, Result};
use crate::expert::{ExpertRole, ExpertSource, Internals, LaneExpert, ScalarLanes};
use crate::model::{ModelConfig, RotorPlant};
use crate::params::QuadrotorParams;
use crate::physics::{LanePlant, RotorLanePlant};
use crate::reference::{HarmonicLanes, RefSample, Reference, ReferenceConfig};
use crate::simd::SimdLevel;
use crate::state::{Command, PlantInput, STATE_DIM, State};
use crate::task::{self, LaneReferences, RewardTerms, TerminationReason};
use crate::wind::Wind;

/// Most action components of any mode.
const MAX_ACTION: usize = 12;

/// The fewest lanes for which a block samples its random references over the lanes: below it, sampling env by
/// env in chunks of eight harmonics fills more of each vector pass (the same bits either way).
const LANE_SAMPLER_MIN_LANES: usize = 4;

/// When a finished env starts its next episode.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum AutoresetMode {
    /// Never by itself: a step after the end is [`Error::EpisodeOver`] (the scalar env).
    Disabled,
    /// On the next step (gymnasium `AutoresetMode.NEXT_STEP`): that step resets the env instead of stepping it
    /// (its action is ignored; reward 0, not done).
    NextStep,
    /// Within the same step (stable-baselines3): the final observation is kept aside.
    SameStep,
}

/// What every env of one configuration shares, computed once.
#[derive(Debug)]
pub struct Shared {
    /// The config.
    pub config: EnvConfig,
    /// Where the experts come from.
    pub source: Arc<dyn ExpertSource>,
    /// Episode length in control steps.
    pub max_control_steps: u64,
    /// Vector extension of the batched step.
    pub simd: SimdLevel,
    /// The reference sample of a reference that depends neither on time nor on the seed (hover).
    pub constant_reference: Option<RefSample>,
    /// The sensor model is on (decided once: the step asks every time).
    pub sensor_on: bool,
}

impl Shared {
    /// Precomputes what the envs of a validated `config` share. An expert mode builds its expert once here,
    /// so that an expert the source cannot build is an error now rather than at the first reset.
    ///
    /// # Errors
    /// The reference's or the expert source's error.
    pub fn new(
        config: ValidConfig,
        source: Arc<dyn ExpertSource>,
        simd: SimdLevel,
    ) -> Result<Self> {
        let config = config.into_inner();
        let shared = Self {
            max_control_steps: config.scenario.control_steps().max(1),
            simd,
            constant_reference: match &config.scenario.reference {
                ReferenceConfig::Hover { .. } => {
                    Some(Reference::new(&config.scenario.reference, 0)?.sample(0.0))
                }
                _ => None,
            },
            sensor_on: config.sensor.any(),
            source,
            config,
        };
        if let Some(role) = shared.base_role() {
            shared.lane_expert(role, &shared.config.scenario.params, 1)?;
        }
        Ok(shared)
    }

    /// The role of the expert inside the env's action mode (`residual`, `gains`), `None` for the others.
    fn base_role(&self) -> Option<ExpertRole<'static>> {
        match self.config.action_mode {
            ActionMode::Residual => Some(ExpertRole::ResidualBase),
            ActionMode::Gains => Some(ExpertRole::GainsLaw),
            ActionMode::ThrustAccel
            | ActionMode::RotorSpeeds
            | ActionMode::MotorForces
            | ActionMode::BodyRates => None,
        }
    }

    /// The expert of `role` for `lanes` envs flying the design `params` (the scenario's, or an episode's
    /// blended vehicle): the source's lane form, or one scalar expert per lane where it has none.
    fn lane_expert(
        &self,
        role: ExpertRole<'_>,
        params: &QuadrotorParams,
        lanes: usize,
    ) -> Result<Box<dyn LaneExpert>> {
        match self
            .source
            .build_lanes(role, params, &self.config.expert, lanes)
        {
            Some(built) => built,
            None => Ok(Box::new(ScalarLanes::new(
                Arc::clone(&self.source),
                role,
                params,
                &self.config.expert,
                lanes,
            )?)),
        }
    }

    /// Action dimension.
    pub fn action_size(&self) -> usize {
        self.config.action_size()
    }

    /// Observation dimension.
    pub fn observation_size(&self) -> usize {
        self.config.observation_size()
    }
}

/// The per-env part of a lane: everything that is not the rigid-body state.
#[derive(Debug, Clone)]
pub struct LaneEnv {
    rng_seed: u64,
    rng: ChaCha8Rng,
    episode_seed: Option<u64>,
    params: QuadrotorParams,
    /// The vehicle as designed, which the experts and the action scales assume: the scenario's, or the
    /// episode's blended vehicle (before the perturbations the experts are not told).
    design: QuadrotorParams,
    full: Option<RotorPlant>,
    wind: Wind,
    reference: Reference,
    delay: LaneDelay,
    /// The policy's actions before the previous one, newest first (`action_history − 1` of them).
    history: VecDeque<[f64; MAX_ACTION]>,
    /// The `body_rates` mode's rate loop (its integral and last error), restarted at every reset.
    rate_loop: crate::rate_loop::RateLoopState,
    /// The env's place in a world of several drones (nothing outside one).
    slot: DroneSlot,
    /// The seed of this episode's wind and reference, `None` before the first reset.
    sim_seed: Option<u64>,
}

/// Where an env sits as one drone of a world ([`crate::env::world`]); the default, all zero and `None`, is the
/// single-drone env exactly.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct DroneSlot {
    /// The drone's reference is the scenario's moved by this, m (world frame): its place in the formation, or
    /// its goal.
    pub reference_offset_in_world_m: [f64; 3],
    /// Added to the start position the single-drone env would draw (with the moved reference), m (world frame).
    pub start_offset_in_world_m: [f64; 3],
    /// The wind and reference seed of the world's episode, which every drone of it shares; `None`: the env's own.
    pub sim_seed: Option<u64>,
    /// With a start offset, the time the drone's reference takes to move from its start to its place, s
    /// ([`Reference::in_transit`](crate::reference::Reference::in_transit)); 0: at its place from the start.
    pub transit_secs: f64,
}

/// The delay lines of one env (empty without delays).
#[derive(Debug, Clone, Default)]
struct LaneDelay {
    /// This episode's action delay, control steps.
    action_steps: usize,
    /// This episode's observation delay, control steps.
    observation_steps: usize,
    /// The policy's last `action_steps` actions, oldest first.
    actions: VecDeque<[f64; MAX_ACTION]>,
    /// The last `observation_steps` observations, oldest first.
    observations: VecDeque<Vec<f32>>,
    /// The times and states of the rows in `observations`.
    seen: VecDeque<(f64, State)>,
    /// The time and state of the observation shown now: what the experts see.
    shown: (f64, State),
    /// The lane was reset since its observation was last written: the delay lines start over.
    fresh: bool,
    /// The sensor model's noise stream (with a sensor model only).
    noise: Option<ChaCha8Rng>,
    /// The sensor biases per state component (position, attitude and rates; the rates' walks).
    bias: [f64; STATE_DIM],
    /// The lane was reset since its last measurement: the rate bias does not walk yet.
    sensor_fresh: bool,
    /// The state the last observation was computed from (with a sensor model).
    measured: State,
}

/// Where an env is in its episode.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
enum Phase {
    /// Never reset.
    #[default]
    NotReset,
    /// In an episode.
    Running,
    /// The episode ended (the scalar env, and SAME_STEP before its reset).
    Finished,
    /// The episode ended; the next step resets (NEXT_STEP).
    PendingReset,
}

/// The per-env counters and flags that every step touches, kept together in the block (not in the large
/// [`LaneEnv`]) so that a step reads few cache lines.
#[derive(Debug, Clone, Copy, Default)]
struct LaneHot {
    physics_step: u64,
    control_steps: u64,
    phase: Phase,
    /// Experts registered by `expert_action` follow this env's episodes.
    has_named_experts: bool,
    /// This episode delays the actions (its delay line is in [`LaneEnv`]).
    action_delay: bool,
    /// m g of the episode's design vehicle ([`LaneEnv::design`]), N.
    design_hover_thrust_n: f64,
    /// [min, max] collective thrust of the design vehicle, N.
    design_thrust_limits_n: [f64; 2],
    wind_force_in_world_n: [f64; 3],
    rotor_speeds_radps: [f64; 4],
    last_input: PlantInput,
    /// The largest |r − p|² of the episode's states from [`task::METRIC_WINDOW_START_SECS`] on, m² (0 before);
    /// its root is taken once, at the episode's end.
    window_max_error_sq_m2: f64,
}

/// What an env's reset info reports of its current episode: the few fields the batch reads for every env that
/// just reset, without building an [`EnvProbe`] (which samples the reference and the experts' internals).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct EpisodeInfo {
    /// The episode's seed.
    pub episode_seed: u64,
    /// The plant's mass this episode, kg.
    pub plant_mass_kg: f64,
    /// Action delay this episode, control steps.
    pub action_delay_steps: usize,
    /// Observation delay this episode, control steps.
    pub observation_delay_steps: usize,
}

/// A read-only view of one env, for recorders and accessors.
#[derive(Clone, Debug, PartialEq)]
pub struct EnvProbe {
    /// Simulated time of the episode, s.
    pub time_secs: f64,
    /// The state.
    pub state: State,
    /// Where the observation puts the vehicle now, m (world frame): the true position, or with a sensor model or
    /// an observation delay the measured or delayed one.
    pub observed_position_in_world_m: [f64; 3],
    /// The reference now.
    pub reference: RefSample,
    /// The plant input the last step applied (u3..u6; for rotor speeds the input they realise).
    pub last_input: PlantInput,
    /// The internals of the expert inside the action mode after the last step (`residual`, `gains`).
    pub internals: Option<Internals>,
    /// The wind force over the last physics step, N.
    pub wind_force_in_world_n: [f64; 3],
    /// The episode's seed.
    pub episode_seed: u64,
    /// The episode's true plant mass, kg.
    pub plant_mass_kg: f64,
    /// m g of the episode's plant, N.
    pub plant_hover_thrust_n: f64,
    /// Control steps taken in the episode.
    pub control_steps: u64,
    /// The episode's action delay, control steps.
    pub action_delay_steps: usize,
    /// The episode's observation delay, control steps.
    pub observation_delay_steps: usize,
}

/// The results of one call for the envs of a block.
#[derive(Clone, Debug)]
pub struct BlockOutput<const L: usize> {
    /// Observations, `L × observation_size`, row-major.
    pub observations: Vec<f32>,
    /// Reward terms per lane.
    pub terms: [RewardTerms; L],
    /// Terminated flags.
    pub terminated: [bool; L],
    /// Truncated flags.
    pub truncated: [bool; L],
    /// Termination reasons.
    pub reasons: [Option<TerminationReason>; L],
    /// Where an episode ended in the last step: whether it succeeded ([`task::episode_success`]).
    pub success: [Option<bool>; L],
    /// `SameStep`: the final observation of lanes that were reset in this call.
    pub final_observations: Vec<(usize, Vec<f32>)>,
    /// The lanes this step call reset by autoreset: `NextStep`, those whose episode ended on the previous step
    /// (their row is the new episode's first observation); `SameStep`, those whose episode ended in this call.
    pub autoreset: [bool; L],
    /// The first error of the call: (lane, error).
    pub error: Option<(usize, Error)>,
}

/// Up to `L` envs stepped side by side.
#[derive(Debug, Clone)]
pub struct Block<const L: usize> {
    lanes: Vec<LaneEnv>,
    hot: [LaneHot; L],
    plant: LanePlant<L>,
    /// The rotor plant's lanes (full model, rigid body), which integrate their own state (the rigid body's
    /// quaternion); `plant.y` holds its env state after every step, for the task.
    rotors: Option<RotorLanePlant<L>>,
    action: [[f64; L]; MAX_ACTION],
    /// The action that reaches the plant this step: `action`, or the delayed one.
    applied: [[f64; L]; MAX_ACTION],
    previous_action: [[f64; L]; MAX_ACTION],
    references: LaneReferences<L>,
    /// Whether a lane's reference was ever in transit (a drone of a world on its way to its place): then the
    /// lanes of a hover reference are not all constant, and those in transit are sampled every step.
    any_transit: bool,
    /// The random references of the lanes, sampled over the lanes at once (blocks of [`LANE_SAMPLER_MIN_LANES`]
    /// lanes or more; a smaller block samples env by env, in chunks of harmonics).
    harmonics: Option<HarmonicLanes<L>>,
    /// The look-ahead points `harmonics` writes, before they are copied to the lanes being sampled.
    ahead_scratch: Vec<[[f64; L]; 3]>,
    /// The expert inside the action mode (`residual`, `gains`), over the block's lanes.
    base: Option<Box<dyn LaneExpert>>,
    /// The experts `expert_action` asked for, by name, and the lanes whose episodes they follow.
    named: BTreeMap<String, NamedExpert<L>>,
    /// The output of the last call.
    pub out: BlockOutput<L>,
}

/// An expert registered by `expert_action`: one lane expert for the block, following the episodes of the lanes
/// that asked for it.
#[derive(Debug, Clone)]
struct NamedExpert<const L: usize> {
    expert: Box<dyn LaneExpert>,
    following: [bool; L],
}

impl<const L: usize> Block<L> {
    /// `count` (1..=L) envs of `shared`, not reset yet.
    ///
    /// # Errors
    /// A wind or reference that cannot be built.
    pub fn new(shared: &Shared, count: usize) -> Result<Self> {
        let scenario = &shared.config.scenario;
        let mut lanes = Vec::with_capacity(count);
        for _ in 0..count.clamp(1, L) {
            lanes.push(LaneEnv {
                rng_seed: 0,
                rng: ChaCha8Rng::seed_from_u64(0),
                episode_seed: None,
                params: scenario.params.clone(),
                design: scenario.params.clone(),
                full: None,
                wind: Wind::calm(),
                reference: Reference::new(&scenario.reference, scenario.seed)?
                    .with_simd(shared.simd),
                delay: LaneDelay::default(),
                history: VecDeque::new(),
                rate_loop: crate::rate_loop::RateLoopState::default(),
                slot: DroneSlot::default(),
                sim_seed: None,
            });
        }
        let harmonics = if L >= LANE_SAMPLER_MIN_LANES {
            HarmonicLanes::for_config(&scenario.reference).map(|mut h| {
                for (l, lane) in lanes.iter().enumerate() {
                    h.set_lane(l, &lane.reference);
                }
                h
            })
        } else {
            None
        };
        let mut plant = LanePlant::<L>::at(&scenario.initial_state);
        for l in 0..L {
            plant.drive.set_params(l, &scenario.params);
            plant.drive.set_ground_effect(
                l,
                scenario
                    .ground_effect
                    .kernel_radius_m(scenario.params.rotor_radius_m),
            );
        }
        Ok(Self {
            lanes,
            hot: [LaneHot::default(); L],
            plant,
            rotors: scenario
                .model
                .rotor_kind()
                .map(|kind| RotorLanePlant::at(kind, &scenario.initial_state)),
            action: [[0.0; L]; MAX_ACTION],
            applied: [[0.0; L]; MAX_ACTION],
            previous_action: [[0.0; L]; MAX_ACTION],
            references: {
                let mut references = LaneReferences::new(shared.config.task.lookahead_steps);
                if let Some(r) = &shared.constant_reference {
                    for l in 0..L {
                        references.set_constant_lane(l, r);
                    }
                }
                references
            },
            any_transit: false,
            harmonics,
            ahead_scratch: vec![[[0.0; L]; 3]; shared.config.task.lookahead_steps],
            base: match shared.base_role() {
                Some(role) => {
                    Some(shared.lane_expert(role, &scenario.params, count.clamp(1, L))?)
                }
                None => None,
            },
            named: BTreeMap::new(),
            out: BlockOutput {
                observations: vec![0.0; L * shared.observation_size()],
                terms: [RewardTerms::default(); L],
                terminated: [false; L],
                truncated: [false; L],
                reasons: [None; L],
                success: [None; L],
                final_observations: Vec::new(),
                autoreset: [false; L],
                error: None,
            },
        })
    }

    /// Number of envs.
    pub fn len(&self) -> usize {
        self.lanes.len()
    }

    /// Never true: a block holds at least one env.
    pub fn is_empty(&self) -> bool {
        self.lanes.is_empty()
    }

    /// The state of lane `l`.
    pub fn state(&self, l: usize) -> Option<State> {
        if l >= self.lanes.len() {
            return None;
        }
        let mut s = self.plant.state(l);
        s.rotor_speeds_radps = self.hot[l].rotor_speeds_radps;
        Some(s)
    }

    fn lane_time_secs(&self, shared: &Shared, l: usize) -> f64 {
        self.hot[l].physics_step as f64 * shared.config.scenario.physics_dt_secs
    }

    /// The time and state lane `l`'s observation shows: now, or `observation_steps` control steps before; with
    /// a sensor model, as measured.
    pub(crate) fn observed_state(&self, shared: &Shared, l: usize) -> Option<(f64, State)> {
        let lane = self.lanes.get(l)?;
        if lane.delay.observation_steps > 0 {
            return Some(lane.delay.shown);
        }
        if lane.delay.noise.is_some() {
            return Some((self.lane_time_secs(shared, l), lane.delay.measured));
        }
        Some((self.lane_time_secs(shared, l), self.state(l)?))
    }

    /// The measured states of the lanes in `write` (the sensor model over the true ones).
    fn measure(&mut self, shared: &Shared, write: &[bool; L]) -> [[f64; L]; STATE_DIM] {
        use rand_distr::{Distribution, StandardNormal};
        let m = &shared.config.sensor;
        let dt = shared.config.scenario.control_dt_secs();
        let white = [
            m.position_noise_std_m,
            m.attitude_noise_std_rad,
            m.velocity_noise_std_mps,
            m.rate_noise_std_radps,
        ];
        let mut y = self.plant.y;
        for l in 0..self.lanes.len() {
            if !write[l] {
                continue;
            }
            let d = &mut self.lanes[l].delay;
            let Some(rng) = d.noise.as_mut() else {
                continue;
            };
            let mut normal = || -> f64 { StandardNormal.sample(rng) };
            if d.sensor_fresh {
                d.sensor_fresh = false;
            } else if m.rate_bias_walk_radps_per_sqrt_s > 0.0 {
                for k in 9..12 {
                    d.bias[k] += m.rate_bias_walk_radps_per_sqrt_s * dt.sqrt() * normal();
                }
            }
            for k in 0..STATE_DIM {
                let std = white[k / 3];
                let noise = if std > 0.0 { std * normal() } else { 0.0 };
                y[k][l] += d.bias[k] + noise;
            }
            let mut s = State::from_array(&std::array::from_fn(|k| y[k][l]));
            s.rotor_speeds_radps = self.hot[l].rotor_speeds_radps;
            d.measured = s;
        }
        y
    }

    /// The plant of lane `l`'s episode: its (drawn) parameters and, for the full model, its motor time constant, s.
    pub fn plant(&self, l: usize) -> Option<(QuadrotorParams, Option<f64>)> {
        let lane = self.lanes.get(l)?;
        lane.episode_seed?;
        Some((
            lane.params.clone(),
            lane.full
                .as_ref()
                .map(|m| m.rotors().motor_time_constant_secs),
        ))
    }

    /// Places lane `l` in a world (from its next reset on).
    pub fn set_slot(&mut self, l: usize, slot: DroneSlot) {
        if let Some(lane) = self.lanes.get_mut(l) {
            lane.slot = slot;
        }
    }

    /// The wind and reference seed of lane `l`'s episode, `None` before its first reset.
    pub fn sim_seed(&self, l: usize) -> Option<u64> {
        self.lanes.get(l).and_then(|lane| lane.sim_seed)
    }

    /// This episode's (action, observation) delays of lane `l`, control steps.
    pub fn delays(&self, l: usize) -> Option<(usize, usize)> {
        self.lanes
            .get(l)
            .map(|e| (e.delay.action_steps, e.delay.observation_steps))
    }

    /// Whether lane `l` has been reset.
    pub fn is_reset(&self, l: usize) -> bool {
        l < self.lanes.len() && self.hot[l].phase != Phase::NotReset
    }

    /// The look-ahead positions of lane `l`'s observation now (world frame, m), `None` before its first reset.
    pub fn lookahead_positions(&self, shared: &Shared, l: usize) -> Option<Vec<[f64; 3]>> {
        let lane = self.lanes.get(l)?;
        lane.episode_seed?;
        let task = &shared.config.task;
        let mut out = vec![[0.0; 3]; task.lookahead_steps];
        lane.reference.positions_ahead(
            self.lane_time_secs(shared, l),
            task.lookahead_dt_secs,
            &mut out,
        );
        Some(out)
    }

    /// The episode info of lane `l`, `None` before its first reset.
    pub fn episode_info(&self, l: usize) -> Option<EpisodeInfo> {
        let lane = self.lanes.get(l)?;
        Some(EpisodeInfo {
            episode_seed: lane.episode_seed?,
            plant_mass_kg: lane.params.mass_kg,
            action_delay_steps: lane.delay.action_steps,
            observation_delay_steps: lane.delay.observation_steps,
        })
    }

    /// The view of lane `l`, `None` before its first reset.
    pub fn probe(&self, shared: &Shared, l: usize) -> Option<EnvProbe> {
        let lane = self.lanes.get(l)?;
        let episode_seed = lane.episode_seed?;
        let t = self.lane_time_secs(shared, l);
        let (_, observed) = self.observed_state(shared, l)?;
        Some(EnvProbe {
            time_secs: t,
            state: self.state(l)?,
            observed_position_in_world_m: observed.position_in_world_m,
            reference: lane.reference.sample(t),
            last_input: self.hot[l].last_input,
            internals: self.base.as_ref().map(|b| b.internals(l)),
            wind_force_in_world_n: self.hot[l].wind_force_in_world_n,
            episode_seed,
            plant_mass_kg: lane.params.mass_kg,
            plant_hover_thrust_n: lane.params.hover_thrust_n(),
            control_steps: self.hot[l].control_steps,
            action_delay_steps: lane.delay.action_steps,
            observation_delay_steps: lane.delay.observation_steps,
        })
    }

    /// The generator position of lane `l`: (seed of the last `reset(seed)`, 32-bit words drawn since).
    pub fn rng_position(&self, l: usize) -> Option<(u64, u128)> {
        self.lanes
            .get(l)
            .map(|e| (e.rng_seed, e.rng.get_word_pos()))
    }

    /// Moves lane `l`'s generator to a recorded position (for snapshots).
    pub fn set_rng_position(&mut self, l: usize, seed: u64, word_pos: u128) {
        if let Some(e) = self.lanes.get_mut(l) {
            e.rng_seed = seed;
            e.rng = ChaCha8Rng::seed_from_u64(seed);
            e.rng.set_word_pos(word_pos);
        }
    }

    /// Writes the observation of every env of the block (after [`Self::start_episode`]).
    pub fn observe_all(&mut self, shared: &Shared) {
        let write: [bool; L] = std::array::from_fn(|l| l < self.lanes.len());
        self.observe(shared, &write);
    }

    /// Samples the references of the lanes in `lanes` at their time (the current sample and the look-ahead).
    #[inline(always)]
    #[allow(clippy::inline_always)] // inlined into the step's target-feature copies
    fn sample_references(&mut self, shared: &Shared, lanes: &[bool; L]) {
        let task = &shared.config.task;
        let dt = shared.config.scenario.physics_dt_secs;
        if shared.constant_reference.is_some() {
            // A hover reference is the same at every time and in every episode: every lane was written once,
            // in `Block::new`, and no env's sampler is read (writing it again, strided over the look-ahead
            // points, was a tenth of a 1 ms Hover step). Only a drone's reference in transit moves.
            if self.any_transit {
                for (l, lane) in self.lanes.iter().enumerate() {
                    if lanes[l] && lane.reference.has_transit() {
                        let t = self.hot[l].physics_step as f64 * dt;
                        let now = lane.reference.sample(t);
                        self.references.set_lane(l, task, t, &now, &lane.reference);
                    }
                }
            }
            return;
        }
        let mut scalar = *lanes;
        if let Some(h) = &self.harmonics {
            let t: [f64; L] = std::array::from_fn(|l| self.hot[l].physics_step as f64 * dt);
            let r = &mut self.references;
            let (mut position, mut velocity, mut yaw) = ([[0.0; L]; 3], [[0.0; L]; 3], [0.0; L]);
            let reads_yaw = task.reads_yaw();
            h.sample(
                &t,
                task.lookahead_dt_secs,
                &mut position,
                &mut velocity,
                reads_yaw.then_some(&mut yaw),
                &mut self.ahead_scratch,
            );
            for l in 0..L {
                if lanes[l] && h.holds(l) {
                    scalar[l] = false;
                    if reads_yaw {
                        r.yaw_rad[l] = yaw[l];
                    }
                    for a in 0..3 {
                        r.position_in_world_m[a][l] = position[a][l];
                        r.velocity_in_world_mps[a][l] = velocity[a][l];
                        for (to, from) in r.ahead_in_world_m.iter_mut().zip(&self.ahead_scratch) {
                            to[a][l] = from[a][l];
                        }
                    }
                }
            }
        }
        for (l, lane) in self.lanes.iter().enumerate() {
            if scalar[l] {
                let t = self.hot[l].physics_step as f64 * dt;
                let now = lane.reference.sample(t);
                self.references.set_lane(l, task, t, &now, &lane.reference);
            }
        }
    }

    /// Samples the references of the lanes in `write` and writes their observations.
    fn observe(&mut self, shared: &Shared, write: &[bool; L]) {
        self.sample_references(shared, write);
        self.write_observations(shared, write);
    }

    /// Writes the observations of the lanes in `write` from the references sampled last.
    #[inline(always)]
    #[allow(clippy::inline_always)] // vectorised inside the step's target-feature copies
    fn write_observations(&mut self, shared: &Shared, write: &[bool; L]) {
        let a = shared.action_size();
        let measured;
        let y = if shared.sensor_on {
            measured = self.measure(shared, write);
            &measured
        } else {
            &self.plant.y
        };
        task::observation_lanes(
            &shared.config.task,
            y,
            &self.references,
            &self.previous_action[..a],
            write,
            &mut self.out.observations,
        );
        let k = shared.config.task.action_history;
        if k > 1 {
            // The older actions, after the previous one.
            let (n, h) = (
                shared.observation_size(),
                shared.config.task.lookahead_steps,
            );
            for l in 0..self.lanes.len() {
                if !write[l] {
                    continue;
                }
                for (j, old) in self.lanes[l].history.iter().enumerate() {
                    let at = l * n + 15 + 3 * h + (j + 1) * a;
                    for c in 0..a {
                        #[allow(clippy::cast_possible_truncation)]
                        let v = old[c].clamp(-1.0, 1.0) as f32;
                        self.out.observations[at + c] = v;
                    }
                }
            }
        }
        if shared.config.task.observe_hover_thrust {
            let n = shared.observation_size();
            for (l, lane) in self.lanes.iter().enumerate() {
                if write[l] {
                    #[allow(clippy::cast_possible_truncation)]
                    let v = lane.params.hover_thrust_fraction() as f32;
                    self.out.observations[l * n + n - 1] = v;
                }
            }
        }
        if shared.config.delays.observation_steps.max() > 0 {
            self.delay_observations(shared, write);
        }
    }

    /// Runs the observation delay lines of the lanes in `write`: the row just written goes in, the row of
    /// `observation_steps` control steps before comes out (a fresh lane fills its line with its reset row).
    fn delay_observations(&mut self, shared: &Shared, write: &[bool; L]) {
        let n = shared.observation_size();
        for l in 0..self.lanes.len() {
            if !write[l] {
                continue;
            }
            let now = (
                self.lane_time_secs(shared, l),
                if self.lanes[l].delay.noise.is_some() {
                    self.lanes[l].delay.measured
                } else {
                    self.state(l).unwrap_or_default()
                },
            );
            let row = &mut self.out.observations[l * n..(l + 1) * n];
            let d = &mut self.lanes[l].delay;
            let k = d.observation_steps;
            if d.fresh {
                d.fresh = false;
                d.observations.clear();
                d.seen.clear();
                for _ in 0..k {
                    d.observations.push_back(row.to_vec());
                    d.seen.push_back(now);
                }
            }
            if k == 0 {
                continue;
            }
            if let (Some(mut delayed), Some(then)) =
                (d.observations.pop_front(), d.seen.pop_front())
            {
                // The row that leaves the line is shown; its buffer takes the new row (no allocation).
                row.swap_with_slice(&mut delayed);
                d.observations.push_back(delayed);
                d.seen.push_back(now);
                d.shown = then;
            }
        }
    }

    /// One control step of every lane in `active` with its row of `actions` (`len × action_size`, row-major,
    /// finite), compiled for the batch's vector extension. A lane not in `active` is not touched: its state,
    /// counters and last results stay as they were (a world's crashed drone, or one its world just reset).
    #[allow(unsafe_code)]
    pub fn step(
        &mut self,
        shared: &Shared,
        actions: &[f64],
        mode: AutoresetMode,
        active: &[bool; L],
    ) {
        crate::simd::dispatch!(
            shared.simd,
            self.step_impl(shared, actions, mode, active),
            avx2: step_avx2(self, shared, actions, mode, active),
            avx512: step_avx512(self, shared, actions, mode, active),
        );
    }

    #[inline(always)]
    #[allow(clippy::inline_always)] // inlined into each target-feature copy
    fn step_impl(
        &mut self,
        shared: &Shared,
        actions: &[f64],
        mode: AutoresetMode,
        active: &[bool; L],
    ) {
        self.out.error = None;
        self.out.final_observations.clear();
        self.out.autoreset = [false; L];
        let n_act = shared.action_size();
        let mut stepping = [false; L];
        let mut write = [false; L];
        let mut commands = [Command::Virtual(PlantInput::default()); L];
        // Thrust-accel on the reduced model maps actions to inputs without reading anything of the env.
        let direct = shared.config.action_mode == ActionMode::ThrustAccel
            && matches!(shared.config.scenario.model, ModelConfig::Reduced);
        let mut direct_lanes = [false; L];
        let mut pending = [false; L];
        // (lane, error) of the lanes that fail; allocated only when one does.
        let mut errors: Vec<(usize, Error)> = Vec::new();
        for l in 0..self.lanes.len() {
            if !active[l] {
                continue;
            }
            let hot = self.hot[l];
            if hot.phase == Phase::NotReset {
                errors.push((l, Error::NotReset));
                continue;
            }
            let ended = hot.phase == Phase::Finished;
            if hot.phase == Phase::PendingReset || (ended && mode != AutoresetMode::Disabled) {
                match self.reset_lane(shared, l, None) {
                    Ok(_) => {
                        self.clear_result(l);
                        self.out.autoreset[l] = true;
                        write[l] = true;
                    }
                    Err(e) => errors.push((l, e)),
                }
                continue;
            }
            if ended {
                errors.push((l, Error::EpisodeOver));
                continue;
            }
            let row = &actions[l * n_act..(l + 1) * n_act];
            let mut a = [0.0; MAX_ACTION];
            for (k, v) in row.iter().enumerate() {
                a[k] = v.clamp(-1.0, 1.0);
                self.action[k][l] = a[k];
            }
            if hot.action_delay {
                let delay = &mut self.lanes[l].delay;
                // The line holds `action_steps` actions: the oldest reaches the plant now.
                delay.actions.push_back(a);
                a = delay.actions.pop_front().unwrap_or([0.0; MAX_ACTION]);
            }
            for k in 0..n_act {
                self.applied[k][l] = a[k];
            }
            if direct && !hot.has_named_experts {
                direct_lanes[l] = true;
                stepping[l] = true;
                continue;
            }
            pending[l] = true;
        }
        if pending.iter().any(|p| *p) {
            let done = self.commands(shared, &pending, &mut commands, &mut errors);
            for l in 0..L {
                stepping[l] |= done[l];
            }
        }
        // The first error in lane order, as a lane-by-lane loop would have met it.
        if let Some(first) = errors.into_iter().min_by_key(|(l, _)| *l) {
            self.out.error = Some(first);
        }
        if direct {
            // The thrust-accel map over the lanes that have no expert to advance.
            let s = &shared.config.action_scaling;
            for l in 0..L {
                if direct_lanes[l] {
                    let hot = &self.hot[l];
                    let (mg, [lo, hi]) = (hot.design_hover_thrust_n, hot.design_thrust_limits_n);
                    let u = PlantInput {
                        thrust_n: (mg * (1.0 + self.applied[0][l])).clamp(lo, hi),
                        angular_accel_radps2: std::array::from_fn(|i| {
                            self.applied[i + 1][l] * s.max_angular_accel_radps2
                        }),
                    };
                    commands[l] = Command::Virtual(u);
                    self.hot[l].last_input = u;
                }
            }
        }
        let diverged = self.physics(shared, &commands, &stepping);
        for l in 0..L {
            if stepping[l] {
                self.hot[l].control_steps += 1;
            }
        }
        // Termination, reward and observation over all lanes at once; the lanes reset above (NEXT_STEP) have
        // their references sampled with their observation.
        self.sample_references(shared, &stepping);
        let task = &shared.config.task;
        let mut reasons = task::termination_lanes(task, &self.plant.y, &self.references, &stepping);
        for l in 0..L {
            if diverged[l] {
                reasons[l] = Some(TerminationReason::NonFiniteState);
            }
        }
        let terminated: [bool; L] = std::array::from_fn(|l| reasons[l].is_some());
        let terms = task::reward_lanes(
            task,
            &self.plant.y,
            &self.references,
            &self.action[..n_act],
            &self.previous_action[..n_act],
            &terminated,
        );
        let mut done = [false; L];
        for l in 0..self.lanes.len() {
            if !stepping[l] {
                continue;
            }
            if shared.config.task.action_history > 1 {
                let history = &mut self.lanes[l].history;
                history.pop_back();
                history.push_front(std::array::from_fn(|k| {
                    if k < n_act {
                        self.previous_action[k][l]
                    } else {
                        0.0
                    }
                }));
            }
            for k in 0..n_act {
                self.previous_action[k][l] = self.action[k][l];
            }
            let hot = &mut self.hot[l];
            let truncated = !terminated[l] && hot.control_steps >= shared.max_control_steps;
            self.out.terms[l] = terms[l];
            self.out.terminated[l] = terminated[l];
            self.out.truncated[l] = truncated;
            self.out.reasons[l] = reasons[l];
            done[l] = terminated[l] || truncated;
            // The success window holds the states an episode's recorded rows hold: those before its last step.
            self.out.success[l] = done[l]
                .then(|| task::episode_success(terminated[l], hot.window_max_error_sq_m2.sqrt()));
            let t = hot.physics_step as f64 * shared.config.scenario.physics_dt_secs;
            if !done[l] && t >= task::METRIC_WINDOW_START_SECS - 1e-9 {
                let e2: f64 = (0..3)
                    .map(|a| {
                        let d = self.references.position_in_world_m[a][l] - self.plant.y[a][l];
                        d * d
                    })
                    .sum();
                hot.window_max_error_sq_m2 = hot.window_max_error_sq_m2.max(e2);
            }
            if done[l] {
                hot.phase = if mode == AutoresetMode::NextStep {
                    Phase::PendingReset
                } else {
                    Phase::Finished
                };
            }
        }
        self.sample_references(shared, &write);
        for l in 0..L {
            write[l] |= stepping[l];
        }
        self.write_observations(shared, &write);
        match mode {
            AutoresetMode::Disabled | AutoresetMode::NextStep => {}
            AutoresetMode::SameStep => {
                if done.iter().any(|d| *d) {
                    let n = shared.observation_size();
                    let mut again = [false; L];
                    for l in 0..self.lanes.len() {
                        if !done[l] {
                            continue;
                        }
                        let last = self.out.observations[l * n..(l + 1) * n].to_vec();
                        if let Err(e) = self.reset_lane(shared, l, None) {
                            self.out.error.get_or_insert((l, e));
                            continue;
                        }
                        self.out.final_observations.push((l, last));
                        self.out.autoreset[l] = true;
                        again[l] = true;
                    }
                    self.observe(shared, &again);
                }
            }
        }
    }
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
fn step_avx2<const L: usize>(
    block: &mut Block<L>,
    shared: &Shared,
    actions: &[f64],
    mode: AutoresetMode,
    active: &[bool; L],
) {
    block.step_impl(shared, actions, mode, active);
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx512f")]
fn step_avx512<const L: usize>(
    block: &mut Block<L>,
    shared: &Shared,
    actions: &[f64],
    mode: AutoresetMode,
    active: &[bool; L],
) {
    block.step_impl(shared, actions, mode, active);
}
