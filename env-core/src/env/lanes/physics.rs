//! The decimation loop of a block: the engine's physics kernel (`env-core/src/physics.rs`) over the block's lanes,
//! with the lanes' winds and step counters.

use super::{Block, Shared};
use crate::model::ModelConfig;
use crate::physics::{self, RotorDrive, Stepped, Substeps};
use crate::rate_loop::RateLoopGains;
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
        let mut diverged = [false; L];
        if !stepping.iter().any(|s| *s) {
            return diverged;
        }
        if !matches!(scenario.model, ModelConfig::Reduced) {
            for l in 0..self.lanes.len() {
                if stepping[l] {
                    diverged[l] = self.rotor_lane(
                        l,
                        &commands[l],
                        &shared.config.action_scaling.rate_loop,
                        substeps,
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

    /// The rotor plant's decimation loop for lane `l` (the full and rigid-body models have no lane form).
    fn rotor_lane(
        &mut self,
        l: usize,
        command: &Command,
        rate_gains: &RateLoopGains,
        substeps: Substeps,
    ) -> bool {
        let Some(mut state) = self.state(l) else {
            return false;
        };
        let lane = &mut self.lanes[l];
        let hot = &mut self.hot[l];
        let Some(model) = &lane.full else {
            return false;
        };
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
        let wind = &mut lane.wind;
        let stepped = physics::rotors(
            model,
            &mut state,
            drive,
            hot.physics_step,
            |t| wind.sample(t, substeps.dt_secs),
            substeps,
        );
        if stepped.taken[0] > 0 {
            hot.physics_step += stepped.taken[0];
            hot.wind_force_in_world_n = stepped.last_force_in_world_n[0];
        }
        hot.rotor_speeds_radps = state.rotor_speeds_radps;
        self.plant.set_state(l, &state);
        stepped.diverged[0]
    }
}
