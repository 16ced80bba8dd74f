//! The decimation loop of a block: the engine's physics kernel (`env-core/src/physics.rs`) over the block's lanes,
//! with the lanes' winds and step counters.

use super::{Block, Shared};
use crate::model::RotorPlant;
use crate::physics::{self, RotorDrive, Stepped, Substeps};
use crate::state::{Command, PlantInput};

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
        let substeps = Substeps {
            integrator: scenario.integrator,
            count: scenario.control_decimation,
            dt_secs: dt,
            calm: scenario.wind.is_empty(),
            guard: true,
        };
        if !stepping.iter().any(|s| *s) {
            return [false; L];
        }
        if self.rotors.is_some() {
            return self.rotor_lanes(shared, commands, stepping, substeps);
        }
        let mut inputs = [PlantInput::default(); L];
        for l in 0..L {
            if let Command::Virtual(u) = commands[l] {
                inputs[l] = u;
            }
        }
        let first_step = std::array::from_fn(|l| self.hot[l].physics_step);
        let lanes = &mut self.lanes;
        let mut stepped = Stepped::none();
        physics::reduced(
            shared.simd,
            &mut self.plant,
            &inputs,
            stepping,
            &first_step,
            |l, t| lanes[l].wind.sample(t, dt),
            substeps,
            &mut stepped,
        );
        for l in 0..self.lanes.len() {
            if stepped.taken[l] > 0 {
                self.hot[l].physics_step += stepped.taken[l];
                self.hot[l].wind_force_in_world_n = stepped.last_force_in_world_n[l];
            }
        }
        stepped.diverged
    }

    /// The rotor plant's decimation loop over the block's lanes (the full model, the rigid body): each lane's
    /// command through its own mixer or rate loop every sub-step, one RK step over all lanes; then each
    /// stepped lane's env state is written where the task reads it.
    fn rotor_lanes(
        &mut self,
        shared: &Shared,
        commands: &[Command; L],
        stepping: &[bool; L],
        substeps: Substeps,
    ) -> [bool; L] {
        let Some(rotors) = &mut self.rotors else {
            return [false; L];
        };
        let rate_gains = &shared.config.action_scaling.rate_loop;
        let dt = substeps.dt_secs;
        let first_step = std::array::from_fn(|l| self.hot[l].physics_step);
        let count = self.lanes.len();
        // One borrow of the lanes, split by field: the drive reads the mixer and advances the rate loop, the
        // wind advances the lane's generator (arrays of borrows, so no allocation per step and nothing to drop).
        let mut drives: [Option<(Option<&_>, RotorDrive<'_>)>; L] = std::array::from_fn(|_| None);
        let mut winds: [Option<&mut crate::wind::Wind>; L] = std::array::from_fn(|_| None);
        for (l, (lane, command)) in self.lanes.iter_mut().zip(commands).enumerate() {
            let drive = match command {
                Command::Virtual(u) => RotorDrive::Virtual(u),
                Command::RotorSpeeds { rotor_speeds_radps } => {
                    RotorDrive::RotorSpeeds(rotor_speeds_radps)
                }
                Command::BodyRates {
                    thrust_n,
                    body_rate_radps,
                } => RotorDrive::BodyRates {
                    thrust_n: *thrust_n,
                    setpoint_radps: *body_rate_radps,
                    gains: rate_gains,
                    state: &mut lane.rate_loop,
                },
            };
            drives[l] = Some((lane.full.as_ref().map(RotorPlant::rotors), drive));
            winds[l] = Some(&mut lane.wind);
        }
        let mut active = *stepping;
        for (l, drive) in drives.iter().enumerate() {
            active[l] &= matches!(drive, Some((Some(_), _)));
        }
        let mut stepped = Stepped::none();
        physics::rotors(
            shared.simd,
            rotors,
            count,
            &active,
            &first_step,
            |l, eta_rates| match &mut drives[l] {
                Some((Some(model), drive)) => drive.rotor_command(model, eta_rates, dt),
                _ => [0.0; 4],
            },
            |l, t| winds[l].as_mut().map_or([0.0; 3], |w| w.sample(t, dt)),
            substeps,
            &mut stepped,
        );
        for l in 0..count {
            if active[l] {
                self.hot[l].last_input = PlantInput::from_array(stepped.realised_input[l]);
            }
            if stepped.taken[l] > 0 {
                let state = rotors.state(l);
                let hot = &mut self.hot[l];
                hot.physics_step += stepped.taken[l];
                hot.wind_force_in_world_n = stepped.last_force_in_world_n[l];
                hot.rotor_speeds_radps = state.rotor_speeds_radps;
                self.plant.set_state(l, &state);
            }
        }
        stepped.diverged
    }
}
