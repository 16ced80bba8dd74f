//! The RL environment: a [`Simulator`], the task of [`quadgym_env_core::task`] and an action mode, in Rust, so
//! that Python only converts arrays.
//!
//! **Action modes** (every action is in [−1, 1]^n; values outside are clipped):
//!
//! | mode | n | mapping |
//! |---|---|---|
//! | `thrust-accel` | 4 | u3 = m g (1 + a0) clamped to [0, 3 m g]; u4..u6 = a · `max_angular_accel_radps2` (m is the nominal mass) |
//! | `rotor-speeds` | 4 | Ω_i = Ω_hover (1 + `rotor_speed_range` · a_i); full model only |
//! | `residual` | 4 | AF-PD-SMC's command + (a0 · `residual_thrust_fraction` · m g, a1..3 · `residual_angular_accel_radps2`) |
//! | `gains` | 12 | PD-SMC with k_p = M (1 + `gain_range` · a_c), k_d = M (1 + `gain_range` · a_{6+c}) for channels x, y, z, θ, φ, ψ |
//!
//! **Episodes.** `reset(seed)` reseeds the env's generator; every episode then draws its own seed, from which the
//! plant mass and drag (domain randomisation), the reference (random family), the wind and the start-state noise
//! follow. An episode is therefore fully determined by its seed and its actions, which is also how the env is
//! serialised ([`EnvSnapshot`]).

use std::collections::BTreeMap;
use std::collections::btree_map::Entry;

use quadgym_env_core::task::{self, RewardTerms, TaskConfig, TerminationReason};
use quadgym_env_core::{
    Command, FullModel, ModelConfig, PlantInput, RefSample, Scenario, Simulator, State,
};
use rand::{Rng, RngCore, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

use crate::controllers::{
    Cascade, Controller, ControllerConfig, ControllerKind, Internals, NominalModel, PdSmcConfig,
    PdSmcLaw,
};
use crate::error::{Error, Result};

/// How actions drive the plant.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum ActionMode {
    /// Normalised thrust and angular accelerations (default).
    #[default]
    ThrustAccel,
    /// Normalised rotor speeds (full model only).
    RotorSpeeds,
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
}

impl Default for ActionScaling {
    fn default() -> Self {
        Self {
            max_angular_accel_radps2: 20.0,
            residual_thrust_fraction: 0.2,
            residual_angular_accel_radps2: 5.0,
            gain_range: 0.5,
            rotor_speed_range: 0.5,
        }
    }
}

/// Domain randomisation and start-state noise, drawn per episode.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Randomisation {
    /// Plant mass drawn uniformly from [lo, hi] kg; `None` keeps the scenario's. The controllers and the action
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
    /// Draw a new reference (random family) and wind seed every episode. Default false.
    pub resample_seeds: bool,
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
    /// Action mode.
    #[serde(default)]
    pub action_mode: ActionMode,
    /// Action scales.
    #[serde(default)]
    pub action_scaling: ActionScaling,
    /// Per-episode randomisation.
    #[serde(default)]
    pub randomisation: Randomisation,
    /// Start on the reference (its position, velocity and yaw at t = 0) instead of the scenario's initial state.
    #[serde(default)]
    pub start_at_reference: bool,
    /// The PD-SMC settings of the `residual` base (AF-PD-SMC) and of the `gains` law.
    #[serde(default)]
    pub expert: PdSmcConfig,
}

impl EnvConfig {
    /// Checks the whole config.
    ///
    /// # Errors
    /// [`Error::Env`] / [`Error::InvalidConfig`] naming the field.
    pub fn validate(&self) -> Result<()> {
        self.scenario.validate()?;
        if self.action_mode == ActionMode::RotorSpeeds
            && self.scenario.model == ModelConfig::Reduced
        {
            return Err(Error::InvalidMode {
                field: "action_mode".into(),
                value: "rotor-speeds".into(),
                allowed: "thrust-accel, residual, gains (rotor-speeds needs model = \"full\")"
                    .into(),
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
            if !(v.is_finite() && v > 0.0) {
                return Err(Error::InvalidConfig {
                    field: name.into(),
                    value: v,
                    reason: "must be finite and > 0",
                });
            }
        }
        if s.gain_range >= 1.0 {
            return Err(Error::InvalidConfig {
                field: "action_scaling.gain_range".into(),
                value: s.gain_range,
                reason: "must be < 1 so gains stay positive",
            });
        }
        let r = &self.randomisation;
        for (name, range) in [
            ("randomisation.mass_range_kg", r.mass_range_kg),
            ("randomisation.drag_scale_range", r.drag_scale_range),
        ] {
            if let Some([lo, hi]) = range
                && !(lo.is_finite() && hi.is_finite() && lo > 0.0 && hi >= lo)
            {
                return Err(Error::InvalidConfig {
                    field: name.into(),
                    value: lo,
                    reason: "needs 0 < low <= high",
                });
            }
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
        ] {
            if !(v.is_finite() && v >= 0.0) {
                return Err(Error::InvalidConfig {
                    field: name.into(),
                    value: v,
                    reason: "must be finite and >= 0",
                });
            }
        }
        let t = &self.task;
        for (name, v, ok, reason) in [
            (
                "task.lookahead_dt_secs",
                t.lookahead_dt_secs,
                t.lookahead_dt_secs >= 0.0,
                "must be finite and >= 0 s",
            ),
            (
                "task.max_tilt_rad",
                t.max_tilt_rad,
                t.max_tilt_rad > 0.0 && t.max_tilt_rad <= std::f64::consts::PI,
                "must be in (0, pi] rad",
            ),
            (
                "task.max_position_error_m",
                t.max_position_error_m,
                t.max_position_error_m > 0.0,
                "must be finite and > 0 m",
            ),
            ("task.ground_z_m", t.ground_z_m, true, "must be finite"),
        ] {
            if !(v.is_finite() && ok) {
                return Err(Error::InvalidConfig {
                    field: name.into(),
                    value: v,
                    reason,
                });
            }
        }
        if t.lookahead_steps > task::MAX_LOOKAHEAD_STEPS {
            return Err(Error::InvalidConfig {
                field: "task.lookahead_steps".into(),
                value: t.lookahead_steps as f64,
                reason: "must be at most 1000 (the observation holds 3 values per point)",
            });
        }
        let w = &t.reward;
        for (name, v) in [
            ("task.reward.tracking", w.tracking),
            ("task.reward.effort", w.effort),
            ("task.reward.smoothness", w.smoothness),
            ("task.reward.alive", w.alive),
            ("task.reward.crash", w.crash),
        ] {
            if !v.is_finite() {
                return Err(Error::InvalidConfig {
                    field: name.into(),
                    value: v,
                    reason: "must be finite",
                });
            }
        }
        ControllerConfig::AfPdSmc(self.expert.clone()).build()?;
        Ok(())
    }
}

/// What one step returns.
#[derive(Clone, Debug, PartialEq)]
pub struct StepResult {
    /// The new observation.
    pub observation: Vec<f32>,
    /// The reward, equal to `terms.total()`.
    pub reward: f64,
    /// Its named terms.
    pub terms: RewardTerms,
    /// The episode ended by a crash.
    pub terminated: bool,
    /// The episode reached its length.
    pub truncated: bool,
    /// Why it terminated.
    pub reason: Option<TerminationReason>,
}

/// An env's identity for serialisation: config, generator position, current episode seed and actions.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct EnvSnapshot {
    /// The config.
    pub config: EnvConfig,
    /// Seed of the env's generator (from the last `reset(seed)`).
    pub rng_seed: u64,
    /// Number of 32-bit words drawn from the generator since.
    pub rng_word_pos: u128,
    /// Seed of the current episode, if reset.
    pub episode_seed: Option<u64>,
    /// Actions taken in the current episode.
    pub actions: Vec<Vec<f64>>,
}

/// One environment.
#[derive(Debug)]
pub struct QuadEnv {
    config: EnvConfig,
    rng_seed: u64,
    rng: ChaCha8Rng,
    episode_seed: Option<u64>,
    actions: Vec<Vec<f64>>,
    sim: Option<Simulator>,
    residual_base: Cascade<PdSmcLaw>,
    gains_law: Cascade<PdSmcLaw>,
    experts: BTreeMap<String, ControllerKind>,
    nominal: NominalModel,
    previous_action: Vec<f64>,
    last_input: PlantInput,
    control_steps: u64,
    max_control_steps: u64,
    finished: bool,
    record_actions: bool,
}

impl QuadEnv {
    /// Builds an env; it must be reset before the first step.
    ///
    /// # Errors
    /// The config's first validation error.
    pub fn new(config: EnvConfig) -> Result<Self> {
        config.validate()?;
        let nominal = NominalModel::from_params(&config.scenario.params);
        let mut expert = config.expert.clone();
        expert.nominal = nominal.clone();
        let residual_base = Cascade::new(nominal.clone(), PdSmcLaw::fuzzy(&expert)?)?;
        let gains_law = Cascade::new(nominal.clone(), PdSmcLaw::external(&expert)?)?;
        let n = config.action_mode.size();
        let max_control_steps = config.scenario.control_steps().max(1);
        Ok(Self {
            config,
            rng_seed: 0,
            rng: ChaCha8Rng::seed_from_u64(0),
            episode_seed: None,
            actions: Vec::new(),
            sim: None,
            residual_base,
            gains_law,
            experts: BTreeMap::new(),
            nominal,
            previous_action: vec![0.0; n],
            last_input: PlantInput::default(),
            control_steps: 0,
            max_control_steps,
            finished: false,
            record_actions: true,
        })
    }

    /// Whether the episode's actions are kept for [`Self::snapshot`] (default true). Batched envs turn it off:
    /// the log costs memory and time and they are not serialised.
    pub fn set_record_actions(&mut self, record: bool) {
        self.record_actions = record;
        if !record {
            self.actions = Vec::new();
        }
    }

    /// The config.
    pub fn config(&self) -> &EnvConfig {
        &self.config
    }

    /// Action dimension.
    pub fn action_size(&self) -> usize {
        self.config.action_mode.size()
    }

    /// Observation dimension.
    pub fn observation_size(&self) -> usize {
        self.config.task.observation_size(self.action_size())
    }

    /// The current state, or `None` before the first reset.
    pub fn state(&self) -> Option<State> {
        self.sim.as_ref().map(|s| *s.state())
    }

    /// The plant input the last step applied (u3..u6; for rotor-speed actions the input they realise).
    pub fn last_input(&self) -> PlantInput {
        self.last_input
    }

    /// The reference now, or `None` before the first reset.
    pub fn reference_now(&self) -> Option<RefSample> {
        self.sim.as_ref().map(Simulator::reference_now)
    }

    /// Simulated time of the episode, s.
    pub fn time_secs(&self) -> f64 {
        self.sim.as_ref().map_or(0.0, Simulator::time_secs)
    }

    /// The episode's seed, if reset.
    pub fn episode_seed(&self) -> Option<u64> {
        self.episode_seed
    }

    /// The true plant mass of the current episode, kg.
    pub fn plant_mass_kg(&self) -> Option<f64> {
        self.sim.as_ref().map(|s| s.model().params().mass_kg)
    }

    /// The hover thrust m g of the current episode's plant (its drawn mass), N.
    pub fn plant_hover_thrust_n(&self) -> Option<f64> {
        self.sim
            .as_ref()
            .map(|s| s.model().params().hover_thrust_n())
    }

    /// The wind force over the last physics step, N.
    pub fn wind_force_in_world_n(&self) -> [f64; 3] {
        self.sim
            .as_ref()
            .map_or([0.0; 3], Simulator::last_wind_force_in_world_n)
    }

    /// Control steps taken in the current episode.
    pub fn control_steps(&self) -> u64 {
        self.control_steps
    }

    /// The internals of the controller inside the action mode (AF-PD-SMC for `residual`, the gain-scheduled
    /// PD-SMC for `gains`) after the last step; `None` in the modes that drive the plant directly.
    pub fn internals(&self) -> Option<Internals> {
        match self.config.action_mode {
            ActionMode::Residual => Some(*self.residual_base.internals()),
            ActionMode::Gains => Some(*self.gains_law.internals()),
            ActionMode::ThrustAccel | ActionMode::RotorSpeeds => None,
        }
    }

    /// Starts an episode. With `Some(seed)` the generator is reseeded first.
    ///
    /// # Errors
    /// A validation error of the randomised scenario.
    pub fn reset(&mut self, seed: Option<u64>) -> Result<Vec<f32>> {
        if let Some(s) = seed {
            self.rng_seed = s;
            self.rng = ChaCha8Rng::seed_from_u64(s);
        }
        let episode_seed = self.rng.next_u64();
        self.start_episode(episode_seed)
    }

    fn start_episode(&mut self, episode_seed: u64) -> Result<Vec<f32>> {
        let mut rng = ChaCha8Rng::seed_from_u64(episode_seed);
        let c = &self.config;
        let mut scenario = c.scenario.clone();
        let r = &c.randomisation;
        if let Some([lo, hi]) = r.mass_range_kg {
            scenario.params.mass_kg = lo + (hi - lo) * rng.random::<f64>();
        }
        if let Some([lo, hi]) = r.drag_scale_range {
            let f = lo + (hi - lo) * rng.random::<f64>();
            scenario.params.translational_drag_n_s_per_m =
                scenario.params.translational_drag_n_s_per_m.map(|k| k * f);
        }
        let sim_seed = if r.resample_seeds {
            rng.next_u64()
        } else {
            scenario.seed
        };
        let mut sim = Simulator::with_seed(&scenario, sim_seed)?;
        let mut state = *sim.state();
        if c.start_at_reference {
            let r0 = sim.reference_now();
            state.position_in_world_m = r0.position_in_world_m;
            state.velocity_in_world_mps = r0.velocity_in_world_mps;
            state.attitude_rad[2] = r0.yaw_rad;
        }
        let mut spread = |scale: f64| {
            if scale > 0.0 {
                scale * (2.0 * rng.random::<f64>() - 1.0)
            } else {
                0.0
            }
        };
        for a in 0..3 {
            state.position_in_world_m[a] += spread(r.start_position_spread_m);
            state.velocity_in_world_mps[a] += spread(r.start_velocity_spread_mps);
            state.attitude_rad[a] += spread(r.start_attitude_spread_rad);
        }
        if matches!(scenario.model, ModelConfig::Full { .. }) {
            // The rotors spin at the speed that holds the episode's own (drawn) mass, so a vehicle that starts
            // hovering keeps hovering instead of dropping while a motor lag spins them up from rest.
            state.rotor_speeds_radps = [scenario.params.hover_rotor_speed_radps(); 4];
        }
        sim.set_state(state)?;
        self.sim = Some(sim);
        self.episode_seed = Some(episode_seed);
        self.actions.clear();
        self.residual_base.reset();
        self.gains_law.reset();
        for e in self.experts.values_mut() {
            e.reset();
        }
        self.previous_action = vec![0.0; self.action_size()];
        self.last_input = PlantInput::default();
        self.control_steps = 0;
        self.finished = false;
        Ok(self.observation())
    }

    /// The current observation (fresh vector).
    pub fn observation(&self) -> Vec<f32> {
        let mut out = Vec::with_capacity(self.observation_size());
        self.write_observation(&mut out);
        out
    }

    /// Writes the current observation into `out` (cleared first).
    pub fn write_observation(&self, out: &mut Vec<f32>) {
        out.clear();
        if let Some(sim) = &self.sim {
            task::observation(
                &self.config.task,
                sim.state(),
                sim.time_secs(),
                sim.reference(),
                &self.previous_action,
                out,
            );
        }
    }

    fn check_action(&self, action: &[f64]) -> Result<()> {
        if action.len() != self.action_size() {
            return Err(Error::ActionShape {
                expected: self.action_size(),
                got: action.len(),
            });
        }
        if let Some(index) = action.iter().position(|a| !a.is_finite()) {
            return Err(Error::NonFiniteAction {
                index,
                value: action[index],
            });
        }
        Ok(())
    }

    fn command_for(&mut self, action: &[f64]) -> Result<Command> {
        let sim = self.sim.as_ref().ok_or(Error::NotReset)?;
        let s = &self.config.action_scaling;
        let mg = self.nominal.mass_kg * self.nominal.gravity_mps2;
        let mut a = [0.0; 12];
        for (dst, v) in a.iter_mut().zip(action) {
            *dst = v.clamp(-1.0, 1.0);
        }
        let t = sim.time_secs();
        let state = *sim.state();
        Ok(match self.config.action_mode {
            ActionMode::ThrustAccel => Command::Virtual(PlantInput {
                thrust_n: (mg * (1.0 + a[0])).clamp(
                    self.nominal.thrust_limits_n[0],
                    self.nominal.thrust_limits_n[1],
                ),
                angular_accel_radps2: [a[1], a[2], a[3]].map(|v| v * s.max_angular_accel_radps2),
            }),
            ActionMode::RotorSpeeds => {
                // Around the hover speed of the *nominal* mass: the agent does not know the randomised one.
                let nominal_hover = (mg / (4.0 * sim.model().params().thrust_factor_n_s2)).sqrt();
                Command::RotorSpeeds {
                    rotor_speeds_radps: [a[0], a[1], a[2], a[3]]
                        .map(|v| nominal_hover * (1.0 + s.rotor_speed_range * v)),
                }
            }
            ActionMode::Residual => {
                let base = self
                    .residual_base
                    .control(t, &state, &sim.reference_now())?;
                Command::Virtual(PlantInput {
                    thrust_n: (base.thrust_n + a[0] * s.residual_thrust_fraction * mg).clamp(
                        self.nominal.thrust_limits_n[0],
                        self.nominal.thrust_limits_n[1],
                    ),
                    angular_accel_radps2: std::array::from_fn(|i| {
                        base.angular_accel_radps2[i] + a[i + 1] * s.residual_angular_accel_radps2
                    }),
                })
            }
            ActionMode::Gains => {
                let (kp_m, kd_m) = self.gains_law.law().middle_gains();
                let kp = std::array::from_fn(|c| kp_m[c] * (1.0 + s.gain_range * a[c]));
                let kd = std::array::from_fn(|c| kd_m[c] * (1.0 + s.gain_range * a[6 + c]));
                self.gains_law.law_mut().set_gains(kp, kd);
                Command::Virtual(self.gains_law.control(t, &state, &sim.reference_now())?)
            }
        })
    }

    /// One control step.
    ///
    /// # Errors
    /// [`Error::NotReset`] before the first reset, [`Error::EpisodeOver`] after the episode ended,
    /// [`Error::ActionShape`] / [`Error::NonFiniteAction`] for a bad action (nothing moves then).
    pub fn step(&mut self, action: &[f64]) -> Result<StepResult> {
        let mut observation = Vec::with_capacity(self.observation_size());
        let r = self.step_into(action, &mut observation)?;
        Ok(StepResult { observation, ..r })
    }

    /// [`Self::step`] writing the observation into `observation` (reused, no allocation); the returned
    /// `observation` field is empty.
    ///
    /// # Errors
    /// As [`Self::step`].
    pub fn step_into(&mut self, action: &[f64], observation: &mut Vec<f32>) -> Result<StepResult> {
        if self.sim.is_none() {
            return Err(Error::NotReset);
        }
        if self.finished {
            return Err(Error::EpisodeOver);
        }
        self.check_action(action)?;
        let command = self.command_for(action)?;
        // Registered experts follow the trajectory, so their filters match what they would have seen.
        if let Some(sim) = self.sim.as_ref().filter(|_| !self.experts.is_empty()) {
            let (t, state, reference) = (sim.time_secs(), *sim.state(), sim.reference_now());
            for e in self.experts.values_mut() {
                // A failure here cannot happen for a finite state; the expert then simply keeps its memory.
                let _ = e.control(t, &state, &reference);
            }
        }
        let sim = self.sim.as_mut().ok_or(Error::NotReset)?;
        let applied = sim.model().applied_input(sim.state(), &command);
        let stepped = sim.step_control(&command).map(|_| ());
        if self.record_actions {
            self.actions.push(action.to_vec());
        }
        self.last_input = PlantInput::from_array(applied);
        self.control_steps += 1;
        let state = *sim.state();
        let reference = sim.reference_now();
        let reason = match stepped {
            Err(quadgym_env_core::Error::NonFinite { .. }) => {
                Some(TerminationReason::NonFiniteState)
            }
            Err(e) => return Err(e.into()),
            Ok(()) => task::termination(&self.config.task, &state, &reference),
        };
        let mut clipped = [0.0; 12];
        let n = action.len();
        for (dst, v) in clipped.iter_mut().zip(action) {
            *dst = v.clamp(-1.0, 1.0);
        }
        let terminated = reason.is_some();
        let terms = task::reward(
            &self.config.task,
            &state,
            &reference,
            &clipped[..n],
            &self.previous_action,
            terminated,
        );
        self.previous_action.copy_from_slice(&clipped[..n]);
        let truncated = !terminated && self.control_steps >= self.max_control_steps;
        self.finished = terminated || truncated;
        // The reference at the new time is already known from the reward; only the look-ahead is sampled.
        if let Some(sim) = &self.sim {
            observation.clear();
            task::observation_with_current(
                &self.config.task,
                &state,
                sim.time_secs(),
                &reference,
                sim.reference(),
                &self.previous_action,
                observation,
            );
        }
        Ok(StepResult {
            observation: Vec::new(),
            reward: terms.total(),
            terms,
            terminated,
            truncated,
            reason,
        })
    }

    /// The command expert `name` would give now, expressed in this env's action mode and clipped to [−1, 1].
    ///
    /// An expert is created on first use and from then on follows the episode (it sees every step's state), so
    /// its filters and integrators match the trajectory; asking does not advance it.
    ///
    /// # Errors
    /// [`Error::NotReset`], [`Error::UnknownController`], or [`Error::InvalidMode`] for `gains` with an expert
    /// that has no PD-SMC gains.
    pub fn expert_action(&mut self, name: &str) -> Result<Vec<f64>> {
        let sim = self.sim.as_ref().ok_or(Error::NotReset)?;
        let (t, state, reference) = (sim.time_secs(), *sim.state(), sim.reference_now());
        // Evaluate a copy: asking must not advance the expert (it is advanced once per `step`).
        let mut expert = match self.experts.entry(name.to_string()) {
            Entry::Occupied(known) => known.get().clone(),
            Entry::Vacant(slot) => {
                let mut config = ControllerConfig::by_name(name, self.config.expert.gain_spread)?;
                if let ControllerConfig::APdSmc(c) | ControllerConfig::AfPdSmc(c) = &mut config {
                    *c = self.config.expert.clone();
                }
                config.set_nominal(self.nominal.clone());
                slot.insert(config.build()?).clone()
            }
        };
        let u = expert.control(t, &state, &reference)?;
        let s = self.config.action_scaling;
        let mg = self.nominal.mass_kg * self.nominal.gravity_mps2;
        let clip = |v: f64| v.clamp(-1.0, 1.0);
        Ok(match self.config.action_mode {
            ActionMode::ThrustAccel => {
                let mut a = vec![clip(u.thrust_n / mg - 1.0)];
                a.extend(
                    u.angular_accel_radps2
                        .iter()
                        .map(|v| clip(v / s.max_angular_accel_radps2)),
                );
                a
            }
            ActionMode::RotorSpeeds => {
                let params = sim.model().params();
                let full = FullModel::new(params.clone(), 0.0);
                let omega = full.rotor_command_from_virtual(&state, &u);
                let nominal_hover = (mg / (4.0 * params.thrust_factor_n_s2)).sqrt();
                omega
                    .iter()
                    .map(|w| clip((w / nominal_hover - 1.0) / s.rotor_speed_range))
                    .collect()
            }
            ActionMode::Residual => {
                // The residual that turns AF-PD-SMC's command into this expert's (zero for af-pd-smc itself).
                let mut base_law = self.residual_base.clone();
                let base = base_law.control(t, &state, &reference)?;
                let mut a = vec![clip(
                    (u.thrust_n - base.thrust_n) / (s.residual_thrust_fraction * mg),
                )];
                a.extend((0..3).map(|i| {
                    clip(
                        (u.angular_accel_radps2[i] - base.angular_accel_radps2[i])
                            / s.residual_angular_accel_radps2,
                    )
                }));
                a
            }
            ActionMode::Gains => {
                if !name.contains("pd-smc") {
                    return Err(Error::InvalidMode {
                        field: "expert_action name".into(),
                        value: name.into(),
                        allowed: "a-pd-smc, af-pd-smc (the gains mode needs PD-SMC gains)".into(),
                    });
                }
                let internals = expert.internals();
                let (kp_m, kd_m) = self.gains_law.law().middle_gains();
                let mut a: Vec<f64> = (0..6)
                    .map(|c| clip((internals.channels[c].kp / kp_m[c] - 1.0) / s.gain_range))
                    .collect();
                a.extend(
                    (0..6).map(|c| clip((internals.channels[c].kd / kd_m[c] - 1.0) / s.gain_range)),
                );
                a
            }
        })
    }

    /// The env's identity: enough to rebuild it exactly with [`Self::from_snapshot`].
    pub fn snapshot(&self) -> EnvSnapshot {
        EnvSnapshot {
            config: self.config.clone(),
            rng_seed: self.rng_seed,
            rng_word_pos: self.rng.get_word_pos(),
            episode_seed: self.episode_seed,
            actions: self.actions.clone(),
        }
    }

    /// Rebuilds an env from a snapshot by replaying the episode's actions (deterministic, so exact).
    ///
    /// # Errors
    /// The config's validation error, or a replay error.
    pub fn from_snapshot(snapshot: &EnvSnapshot) -> Result<Self> {
        let mut env = Self::new(snapshot.config.clone())?;
        env.rng_seed = snapshot.rng_seed;
        env.rng = ChaCha8Rng::seed_from_u64(snapshot.rng_seed);
        env.rng.set_word_pos(snapshot.rng_word_pos);
        if let Some(seed) = snapshot.episode_seed {
            env.start_episode(seed)?;
            for a in &snapshot.actions {
                env.step(a)?;
            }
        }
        Ok(env)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn config(mode: ActionMode) -> EnvConfig {
        EnvConfig {
            scenario: Scenario {
                control_decimation: 10,
                ..Scenario::paper_a()
            },
            task: TaskConfig::default(),
            action_mode: mode,
            action_scaling: ActionScaling::default(),
            randomisation: Randomisation::default(),
            start_at_reference: false,
            expert: PdSmcConfig::default(),
        }
    }

    #[test]
    fn reward_equals_terms_and_errors_are_typed() {
        let mut env = QuadEnv::new(config(ActionMode::ThrustAccel)).unwrap();
        assert!(matches!(env.step(&[0.0; 4]), Err(Error::NotReset)));
        env.reset(Some(1)).unwrap();
        assert!(matches!(
            env.step(&[0.0; 3]),
            Err(Error::ActionShape {
                expected: 4,
                got: 3
            })
        ));
        assert!(matches!(
            env.step(&[0.0, f64::NAN, 0.0, 0.0]),
            Err(Error::NonFiniteAction { index: 1, .. })
        ));
        let r = env.step(&[0.1, 0.0, 0.0, 0.0]).unwrap();
        assert_eq!(r.reward, r.terms.total());
    }

    #[test]
    fn residual_zero_and_expert_actions_track_the_paper_arc() {
        let mut env = QuadEnv::new(config(ActionMode::Residual)).unwrap();
        env.reset(Some(0)).unwrap();
        // Registered at the start, the expert follows the episode exactly like the residual's base.
        assert!(
            env.expert_action("af-pd-smc")
                .unwrap()
                .iter()
                .all(|a| a.abs() < 1e-12)
        );
        let mut last = None;
        for _ in 0..600 {
            let r = env.step(&[0.0; 4]).unwrap();
            assert!(!r.terminated, "{:?}", r.reason);
            last = Some(r);
        }
        let obs = last.unwrap().observation;
        let e = (obs[0] * obs[0] + obs[1] * obs[1] + obs[2] * obs[2]).sqrt();
        assert!(e < 0.05, "AF-PD-SMC alone tracks: |e| = {e}");
        assert!(
            env.expert_action("af-pd-smc")
                .unwrap()
                .iter()
                .all(|a| a.abs() < 1e-12)
        );
    }

    #[test]
    fn rotor_speeds_need_the_full_model() {
        let e = QuadEnv::new(config(ActionMode::RotorSpeeds)).unwrap_err();
        assert!(e.to_string().contains("rotor-speeds"), "{e}");
    }

    #[test]
    fn snapshots_replay_exactly() {
        let mut env = QuadEnv::new(config(ActionMode::Gains)).unwrap();
        env.reset(Some(5)).unwrap();
        for k in 0..50 {
            env.step(&[0.1 * f64::from(k % 3); 12]).unwrap();
        }
        let copy = QuadEnv::from_snapshot(&env.snapshot()).unwrap();
        assert_eq!(copy.state(), env.state());
        assert_eq!(copy.observation(), env.observation());
    }
}
