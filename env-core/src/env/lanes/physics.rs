//! The decimation loop of a block: the reduced model over all lanes at once (compiled per vector extension),
//! the full model lane by lane.

use super::{Block, Shared};
use crate::integrator::Integrator;
use crate::model::reduced::rk_step_lanes;
use crate::simd::SimdLevel;
use crate::state::{Command, PlantInput, STATE_DIM};

impl<const L: usize> Block<L> {
    /// The decimation loop: `control_decimation` physics steps of the `stepping` lanes under their commands.
    /// Returns the lanes whose state stopped being finite; such a lane keeps its last finite state.
    pub(super) fn physics(
        &mut self,
        shared: &Shared,
        commands: &[Command; L],
        stepping: &[bool; L],
    ) -> [bool; L] {
        let scenario = &shared.config.scenario;
        let dt = scenario.physics_dt_secs;
        let mut diverged = [false; L];
        if !stepping.iter().any(|s| *s) {
            return diverged;
        }
        if shared.motor_time_constant_secs.is_some() {
            for l in 0..self.lanes.len() {
                if stepping[l] {
                    diverged[l] = self.full_lane(
                        scenario.integrator,
                        l,
                        &commands[l],
                        scenario.control_decimation,
                        dt,
                    );
                }
            }
            return diverged;
        }
        let mut inputs = [PlantInput::default(); L];
        for l in 0..L {
            if let Command::Virtual(u) = commands[l] {
                inputs[l] = u;
            }
        }
        physics_reduced_dispatch(
            shared.simd,
            self,
            &inputs,
            stepping,
            &mut diverged,
            scenario.integrator,
            scenario.control_decimation,
            dt,
            scenario.wind.is_empty(),
        );
        diverged
    }

    /// The full model's decimation loop for lane `l`, scalar (the rigid-body model has no lane form).
    fn full_lane(
        &mut self,
        integrator: Integrator,
        l: usize,
        command: &Command,
        decimation: u32,
        dt: f64,
    ) -> bool {
        let Some(mut state) = self.state(l) else {
            return false;
        };
        let lane = &mut self.lanes[l];
        let hot = &mut self.hot[l];
        let Some(model) = &lane.full else {
            return false;
        };
        let mut diverged = false;
        for _ in 0..decimation {
            let t = hot.physics_step as f64 * dt;
            let force = lane.wind.sample(t, dt);
            let rotor_cmd = match command {
                Command::Virtual(u) => model.rotors().rotor_command_from_virtual(&state, u),
                Command::RotorSpeeds { rotor_speeds_radps } => *rotor_speeds_radps,
            };
            let next = model.step(integrator, &state, rotor_cmd, force, dt);
            if !next.is_finite() {
                diverged = true;
                break;
            }
            state = next;
            hot.physics_step += 1;
            hot.wind_force_in_world_n = force;
        }
        hot.rotor_speeds_radps = state.rotor_speeds_radps;
        let y = state.to_array();
        for k in 0..STATE_DIM {
            self.y[k][l] = y[k];
        }
        diverged
    }
}

/// The reduced model's decimation loop over all lanes. Lanes that do not step (padding, resets, errors)
/// and lanes that diverge are put back after every sub-step, so they keep their state.
#[inline(always)]
#[allow(clippy::inline_always, clippy::too_many_arguments)] // inlined into each target-feature copy below
fn physics_reduced<const L: usize>(
    block: &mut Block<L>,
    inputs: &[PlantInput; L],
    stepping: &[bool; L],
    diverged: &mut [bool; L],
    integrator: Integrator,
    decimation: u32,
    dt: f64,
    calm: bool,
) {
    let mut active = *stepping;
    let all_active = block.lanes.len() == L && active.iter().all(|a| *a);
    let mut forces = [[0.0; 3]; L];
    // Sub-steps taken per lane and the force of the last one, written back once after the loop.
    let mut taken = [0_u64; L];
    let mut last_forces = [[0.0; 3]; L];
    for _ in 0..decimation {
        if calm {
            for l in 0..L {
                if active[l] {
                    block.drive.set_input(l, &inputs[l], [0.0; 3]);
                }
            }
        } else {
            for (l, lane) in block.lanes.iter_mut().enumerate() {
                if active[l] {
                    let t = (block.hot[l].physics_step + taken[l]) as f64 * dt;
                    forces[l] = lane.wind.sample(t, dt);
                    block.drive.set_input(l, &inputs[l], forces[l]);
                }
            }
        }
        let before = block.y;
        rk_step_lanes(
            integrator,
            &mut block.y,
            &block.drive,
            dt,
            &mut block.scratch,
        );
        let mut non_finite = [false; L];
        for component in &block.y {
            for l in 0..L {
                non_finite[l] |= !component[l].is_finite();
            }
        }
        if all_active && !non_finite.iter().any(|b| *b) {
            // The common case: every lane stepped and stayed finite.
            for t in &mut taken {
                *t += 1;
            }
            last_forces = forces;
            continue;
        }
        let mut restore = [false; L];
        for l in 0..L {
            restore[l] = !active[l];
        }
        for l in 0..block.lanes.len() {
            if !active[l] {
                continue;
            }
            if non_finite[l] {
                active[l] = false;
                diverged[l] = true;
                restore[l] = true;
            } else {
                taken[l] += 1;
                last_forces[l] = forces[l];
            }
        }
        if restore.iter().any(|r| *r) {
            for k in 0..STATE_DIM {
                for l in 0..L {
                    if restore[l] {
                        block.y[k][l] = before[k][l];
                    }
                }
            }
        }
    }
    for l in 0..block.lanes.len() {
        if taken[l] > 0 {
            block.hot[l].physics_step += taken[l];
            block.hot[l].wind_force_in_world_n = last_forces[l];
        }
    }
}

/// Runs [`physics_reduced`] compiled for the chosen vector width: the same IEEE operations in the same order in
/// every copy (Rust never contracts `a * b + c` into an FMA), so every level gives the same bits.
#[allow(unsafe_code, clippy::too_many_arguments)]
fn physics_reduced_dispatch<const L: usize>(
    simd: SimdLevel,
    block: &mut Block<L>,
    inputs: &[PlantInput; L],
    stepping: &[bool; L],
    diverged: &mut [bool; L],
    integrator: Integrator,
    decimation: u32,
    dt: f64,
    calm: bool,
) {
    crate::simd::dispatch!(
        simd,
        physics_reduced(block, inputs, stepping, diverged, integrator, decimation, dt, calm),
        avx2: physics_reduced_avx2(block, inputs, stepping, diverged, integrator, decimation, dt, calm),
        avx512: physics_reduced_avx512(block, inputs, stepping, diverged, integrator, decimation, dt, calm),
    );
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
#[allow(clippy::too_many_arguments)]
fn physics_reduced_avx2<const L: usize>(
    block: &mut Block<L>,
    inputs: &[PlantInput; L],
    stepping: &[bool; L],
    diverged: &mut [bool; L],
    integrator: Integrator,
    decimation: u32,
    dt: f64,
    calm: bool,
) {
    physics_reduced(
        block, inputs, stepping, diverged, integrator, decimation, dt, calm,
    );
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx512f")]
#[allow(clippy::too_many_arguments)]
fn physics_reduced_avx512<const L: usize>(
    block: &mut Block<L>,
    inputs: &[PlantInput; L],
    stepping: &[bool; L],
    diverged: &mut [bool; L],
    integrator: Integrator,
    decimation: u32,
    dt: f64,
    calm: bool,
) {
    physics_reduced(
        block, inputs, stepping, diverged, integrator, decimation, dt, calm,
    );
}
