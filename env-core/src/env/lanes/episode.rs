//! The start of an episode in a lane: the per-episode draws (plant mass and drag, reference and wind seeds,
//! start-state spread) from the episode seed, and the lane's reset.

use rand::{Rng, RngCore, SeedableRng};
use rand_chacha::ChaCha8Rng;

use super::{Block, LaneHot, Phase, Shared};
use crate::error::{Error, Result};
use crate::model::RotorPlant;
use crate::reference::Reference;
use crate::state::STATE_DIM;
use crate::task::RewardTerms;
use crate::wind::Wind;

impl<const L: usize> Block<L> {
    /// Starts a new episode in lane `l` (reseeding its generator with `Some(seed)` first) and writes its
    /// observation. Returns the episode seed.
    ///
    /// # Errors
    /// A validation error of the randomised plant or start state, or of the expert source.
    pub fn reset_lane(&mut self, shared: &Shared, l: usize, seed: Option<u64>) -> Result<u64> {
        let lane = &mut self.lanes[l];
        if let Some(s) = seed {
            lane.rng_seed = s;
            lane.rng = ChaCha8Rng::seed_from_u64(s);
        }
        let episode_seed = lane.rng.next_u64();
        self.start_episode(shared, l, episode_seed)?;
        Ok(episode_seed)
    }

    /// Starts the episode of seed `episode_seed` in lane `l`: the plant mass and drag, the reference, the wind
    /// and the start state are drawn from it.
    ///
    /// # Errors
    /// As [`Self::reset_lane`].
    pub fn start_episode(&mut self, shared: &Shared, l: usize, episode_seed: u64) -> Result<()> {
        let c = &shared.config;
        let r = &c.randomisation;
        let mut rng = ChaCha8Rng::seed_from_u64(episode_seed);
        let mut params = c.scenario.params.clone();
        if let Some(blend) = &r.vehicle_blend {
            // A stream of its own, drawn first: the draws below stay what they were.
            let mut rng = ChaCha8Rng::seed_from_u64(episode_seed ^ 0xb1e4_d0f0_7e41_c1e5);
            let [lo, hi] = blend.fraction_range;
            params = params.blend(&blend.toward, lo + (hi - lo) * rng.random::<f64>());
        }
        let design = params.clone();
        if let Some([lo, hi]) = r.mass_range_kg {
            params.mass_kg = lo + (hi - lo) * rng.random::<f64>();
        }
        if let Some([lo, hi]) = r.drag_scale_range {
            let f = lo + (hi - lo) * rng.random::<f64>();
            params.translational_drag_n_s_per_m =
                params.translational_drag_n_s_per_m.map(|k| k * f);
        }
        let mut motor_time_constant_secs = c.scenario.model.motor_time_constant_secs();
        if r.any_actuator() {
            // A stream of its own, so that the draws above and below stay what they were.
            let mut rng = ChaCha8Rng::seed_from_u64(episode_seed ^ 0xac70_a70e_5ca1_e5ed);
            let mut factor = |range: Option<[f64; 2]>| match range {
                Some([lo, hi]) => lo + (hi - lo) * rng.random::<f64>(),
                None => 1.0,
            };
            if r.inertia_scale_range.is_some() {
                // Per axis, redrawn until the three form a rigid body (each at most the sum of the other
                // two): a flat vehicle's yaw inertia is close to that bound.
                let nominal = params.inertia_kg_m2;
                for _ in 0..64 {
                    params.inertia_kg_m2 =
                        std::array::from_fn(|axis| nominal[axis] * factor(r.inertia_scale_range));
                    let [x, y, z] = params.inertia_kg_m2;
                    if x <= y + z && y <= x + z && z <= x + y {
                        break;
                    }
                }
            }
            params.arm_length_m *= factor(r.arm_length_scale_range);
            params.thrust_factor_n_s2 *= factor(r.thrust_factor_scale_range);
            params.drag_torque_factor_n_m_s2 *= factor(r.torque_factor_scale_range);
            params.max_rotor_speed_radps *= factor(r.max_rotor_speed_scale_range);
            if let Some([lo, hi]) = r.motor_time_constant_range_secs {
                motor_time_constant_secs = Some(lo + (hi - lo) * rng.random::<f64>());
            }
        }
        params.validate()?;
        let drawn_sim_seed = if r.resample_seeds {
            rng.next_u64()
        } else {
            c.scenario.seed
        };
        // A drone of a world flies its world's wind and reference (moved to its place), drawn once per episode.
        let slot = self.lanes[l].slot;
        let sim_seed = slot.sim_seed.unwrap_or(drawn_sim_seed);
        let wind = Wind::new(&c.scenario.wind, sim_seed)?;
        let reference = Reference::new(&c.scenario.reference, sim_seed)?
            .with_simd(shared.simd)
            .shifted(slot.reference_offset_in_world_m)
            .in_transit(slot.start_offset_in_world_m, slot.transit_secs);
        let mut state = c.scenario.initial_state;
        if c.start_at_reference {
            let r0 = reference.sample(0.0);
            state.position_in_world_m = r0.position_in_world_m;
            state.velocity_in_world_mps = r0.velocity_in_world_mps;
            state.attitude_rad[2] = r0.yaw_rad;
        }
        // A reference in transit starts at the drone's start already.
        let placed = c.start_at_reference && reference.has_transit();
        if !placed && slot.start_offset_in_world_m.iter().any(|v| *v != 0.0) {
            for a in 0..3 {
                state.position_in_world_m[a] += slot.start_offset_in_world_m[a];
            }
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
        // Drawn only when set: envs without it keep their streams.
        state.attitude_rad[2] += spread(r.start_yaw_spread_rad);
        // Drawn only from a range, so that envs without random delays keep their streams.
        let mut draw = |delay: crate::env::config::DelaySteps| {
            let [lo, hi] = delay.bounds();
            let k = if lo < hi {
                rng.random_range(lo..=hi)
            } else {
                lo
            };
            usize::try_from(k).unwrap_or(usize::MAX)
        };
        let action_delay = draw(c.delays.action_steps);
        let observation_delay = draw(c.delays.observation_steps);
        let full = motor_time_constant_secs
            .and_then(|tau| RotorPlant::of(&c.scenario.model, params.clone(), tau));
        if full.is_some() {
            // The rotors spin at the speed that holds the episode's own (drawn) mass, so a vehicle that starts
            // hovering keeps hovering instead of dropping while a motor lag spins them up from rest.
            state.rotor_speeds_radps = [params.hover_rotor_speed_radps(); 4];
        }
        if let Some(component) = state.to_full_array().iter().position(|v| !v.is_finite()) {
            return Err(Error::NonFinite {
                what: "start state",
                step: 0,
                component,
                value: state.to_full_array()[component],
            });
        }
        // Every episode with a blended vehicle flies another vehicle: the experts are built for it. Otherwise
        // they forget the last episode.
        let blended = r.vehicle_blend.is_some();
        if let Some(b) = &mut self.base {
            if blended {
                b.set_lane(l, &design)?;
            } else {
                b.reset_lane(l);
            }
        }
        for named in self.named.values_mut() {
            if !named.following[l] {
                continue;
            }
            if blended {
                named.expert.set_lane(l, &design)?;
            } else {
                named.expert.reset_lane(l);
            }
        }
        let has_named_experts = self.named.values().any(|n| n.following[l]);
        let lane = &mut self.lanes[l];
        let ground_effect_radius_m = c
            .scenario
            .ground_effect
            .kernel_radius_m(params.rotor_radius_m);
        self.plant.drive.set_params(l, &params);
        self.plant
            .drive
            .set_ground_effect(l, ground_effect_radius_m);
        self.plant.set_state(l, &state);
        if let (Some(lanes), Some(model)) = (&mut self.rotors, &full) {
            lanes.coefficients.set_lane(l, model.rotors());
            lanes
                .coefficients
                .set_ground_effect(l, ground_effect_radius_m);
            lanes.set_state(l, &state);
        }
        for a in &mut self.previous_action {
            a[l] = 0.0;
        }
        lane.params = params;
        let design_hover_thrust_n = design.hover_thrust_n();
        let design_thrust_limits_n = [design.min_thrust_n, design.max_thrust_limit_n()];
        lane.design = design;
        lane.full = full;
        lane.wind = wind;
        if let Some(h) = &mut self.harmonics {
            h.set_lane(l, &reference);
        }
        if let Some(constant) = &shared.constant_reference {
            // A hover point is written once per lane; a drone's place moves it.
            if slot.reference_offset_in_world_m.iter().all(|v| *v == 0.0) {
                self.references.set_constant_lane(l, constant);
            } else {
                self.references.set_constant_lane(l, &reference.sample(0.0));
            }
        }
        self.any_transit |= reference.has_transit();
        lane.reference = reference;
        lane.sim_seed = Some(sim_seed);
        lane.episode_seed = Some(episode_seed);
        lane.delay.action_steps = action_delay;
        lane.delay.observation_steps = observation_delay;
        lane.delay.actions.clear();
        lane.delay
            .actions
            .resize(action_delay, [0.0; super::MAX_ACTION]);
        lane.delay.fresh = true;
        let sensor = &c.sensor;
        if shared.sensor_on {
            use rand_distr::{Distribution, StandardNormal};
            // Its own stream: the noise never shifts the env's other draws.
            let mut noise = ChaCha8Rng::seed_from_u64(episode_seed ^ 0x5e45_0e5e_0b1a_5ed5);
            let mut bias = [0.0; STATE_DIM];
            for (range, std) in [
                (0..3, sensor.position_bias_std_m),
                (3..6, sensor.attitude_bias_std_rad),
                (9..12, sensor.rate_bias_std_radps),
            ] {
                for k in range {
                    let xi: f64 = StandardNormal.sample(&mut noise);
                    bias[k] = std * xi;
                }
            }
            lane.delay.noise = Some(noise);
            lane.delay.bias = bias;
            lane.delay.sensor_fresh = true;
        }
        lane.rate_loop = crate::rate_loop::RateLoopState::default();
        lane.history.clear();
        lane.history.resize(
            c.task.action_history.saturating_sub(1),
            [0.0; super::MAX_ACTION],
        );
        self.hot[l] = LaneHot {
            phase: Phase::Running,
            has_named_experts,
            action_delay: action_delay > 0,
            design_hover_thrust_n,
            design_thrust_limits_n,
            rotor_speeds_radps: state.rotor_speeds_radps,
            ..LaneHot::default()
        };
        Ok(())
    }

    /// Resets the lanes where `mask[l]` (lane `l` reseeded with `seeds(l)`), writing their observations and
    /// clearing their step results.
    pub fn reset(&mut self, shared: &Shared, mask: &[bool], seeds: impl Fn(usize) -> Option<u64>) {
        self.out.error = None;
        self.out.final_observations.clear();
        self.out.autoreset = [false; L];
        let mut write = [false; L];
        for l in 0..self.lanes.len() {
            if !mask.get(l).copied().unwrap_or(false) {
                continue;
            }
            if let Err(e) = self.reset_lane(shared, l, seeds(l)) {
                self.out.error.get_or_insert((l, e));
                continue;
            }
            self.clear_result(l);
            write[l] = true;
        }
        self.observe(shared, &write);
    }

    pub(super) fn clear_result(&mut self, l: usize) {
        self.out.terms[l] = RewardTerms::default();
        self.out.terminated[l] = false;
        self.out.truncated[l] = false;
        self.out.reasons[l] = None;
        self.out.success[l] = None;
    }
}
