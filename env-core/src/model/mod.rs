//! Plant models behind one small [`Dynamics`] trait.
//!
//! - [`reduced`]: the paper's simulated model (Eq. 2-3 with drag and an external force), written once over
//!   `L` lanes so that one env (`L = 1`) and a block of eight (`L = 8`) run the same arithmetic.
//! - [`full`]: the paper's full model of Eq. 1 with rotors, mixer, motor lag and rotor-speed limits (Euler angles
//!   integrated with their rates as body rates).
//! - [`rigid`]: the true rigid-body model (quaternion attitude, body rates, Euler's equations) on the same rotors.
//!
//! Both take the wind as a world-frame force held over the physics step.

pub mod full;
pub mod reduced;
pub mod rigid;
pub mod rotor_lanes;

use serde::{Deserialize, Serialize};

use crate::error::{Error, Result};
use crate::integrator::{Integrator, OdeState};
use crate::params::QuadrotorParams;
use crate::state::{Command, State};

pub use full::FullModel;
pub use reduced::ReducedModel;
pub use rigid::{RigidBodyModel, RigidState};
pub use rotor_lanes::RotorKind;

/// A continuous-time plant: the derivative of its state under a held drive (input plus disturbance).
pub trait Dynamics {
    /// The integrated state.
    type State: OdeState;
    /// Everything held over a step: input and external force.
    type Drive;
    /// `dy/dt` at `state` under `drive`.
    fn derivative(&self, state: &Self::State, drive: &Self::Drive) -> Self::State;
}

/// One step of `dt_secs` of any [`Dynamics`] with the given integrator.
#[inline]
pub fn integrate<D: Dynamics>(
    dynamics: &D,
    integrator: Integrator,
    state: &D::State,
    drive: &D::Drive,
    dt_secs: f64,
) -> D::State {
    integrator.step(state, dt_secs, |y| dynamics.derivative(y, drive))
}

/// Which plant a scenario simulates.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
#[serde(tag = "type", rename_all = "snake_case", deny_unknown_fields)]
pub enum ModelConfig {
    /// The paper's reduced model (Eq. 2-3). Default.
    #[default]
    Reduced,
    /// The paper's full model of Eq. 1 with rotors (Euler angles, η̇ ≈ ω).
    Full {
        /// First-order motor time constant in s; 0 means rotor speeds follow their commands at once. Default 0.
        #[serde(default)]
        motor_time_constant_secs: f64,
    },
    /// The true rigid-body model (quaternion attitude, body rates) on the full model's rotors.
    #[serde(alias = "rigid-body")]
    RigidBody {
        /// First-order motor time constant in s; 0 means rotor speeds follow their commands at once. Default 0.
        #[serde(default)]
        motor_time_constant_secs: f64,
    },
}

impl ModelConfig {
    /// Short name: `reduced`, `full` or `rigid_body`.
    pub fn name(&self) -> &'static str {
        match self {
            Self::Reduced => "reduced",
            Self::Full { .. } => "full",
            Self::RigidBody { .. } => "rigid_body",
        }
    }

    /// The rotor plant of a rotor model; `None` for the reduced model.
    pub fn rotor_kind(&self) -> Option<RotorKind> {
        match self {
            Self::Reduced => None,
            Self::Full { .. } => Some(RotorKind::Full),
            Self::RigidBody { .. } => Some(RotorKind::RigidBody),
        }
    }

    /// The motor time constant of a rotor model, s; `None` for the reduced model.
    pub fn motor_time_constant_secs(&self) -> Option<f64> {
        match self {
            Self::Reduced => None,
            Self::Full {
                motor_time_constant_secs,
            }
            | Self::RigidBody {
                motor_time_constant_secs,
            } => Some(*motor_time_constant_secs),
        }
    }

    /// Checks the settings.
    ///
    /// # Errors
    /// [`Error::InvalidParameter`] for a negative or non-finite motor time constant.
    pub fn validate(&self) -> Result<()> {
        if let Some(tau) = self.motor_time_constant_secs()
            && !(tau.is_finite() && tau >= 0.0)
        {
            return Err(Error::InvalidParameter {
                field: "model.motor_time_constant_secs".into(),
                value: tau,
                reason: "must be finite and >= 0",
            });
        }
        Ok(())
    }
}

/// A plant driven by rotor speeds: the paper's full model or the rigid-body model, on the same rotors, mixer
/// and motors.
#[derive(Clone, Debug, PartialEq)]
pub enum RotorPlant {
    /// See [`FullModel`].
    Full(FullModel),
    /// See [`RigidBodyModel`].
    RigidBody(RigidBodyModel),
}

impl RotorPlant {
    /// The rotor plant of `config` with `params` and the motor time constant `tau_secs`; `None` for the
    /// reduced model.
    pub fn of(config: &ModelConfig, params: QuadrotorParams, tau_secs: f64) -> Option<Self> {
        match config {
            ModelConfig::Reduced => None,
            ModelConfig::Full { .. } => Some(Self::Full(FullModel::new(params, tau_secs))),
            ModelConfig::RigidBody { .. } => {
                Some(Self::RigidBody(RigidBodyModel::new(params, tau_secs)))
            }
        }
    }

    /// Which plant this is.
    pub fn kind(&self) -> RotorKind {
        match self {
            Self::Full(_) => RotorKind::Full,
            Self::RigidBody(_) => RotorKind::RigidBody,
        }
    }

    /// The rotors, mixer and motors (the full model's; the rigid body's state keeps body rates in the η slots,
    /// on which the same maps are exact).
    pub fn rotors(&self) -> &FullModel {
        match self {
            Self::Full(m) => m,
            Self::RigidBody(m) => &m.rotors,
        }
    }

    /// One physics step under rotor-speed commands.
    pub fn step(
        &self,
        integrator: Integrator,
        state: &State,
        rotor_command_radps: [f64; 4],
        force_in_world_n: [f64; 3],
        dt_secs: f64,
    ) -> State {
        match self {
            Self::Full(m) => m.step(
                integrator,
                state,
                rotor_command_radps,
                force_in_world_n,
                dt_secs,
            ),
            Self::RigidBody(m) => m.step(
                integrator,
                state,
                rotor_command_radps,
                force_in_world_n,
                dt_secs,
            ),
        }
    }
}

/// A ready-to-step plant.
#[derive(Clone, Debug, PartialEq)]
pub enum Model {
    /// See [`ReducedModel`].
    Reduced(ReducedModel),
    /// See [`FullModel`] and [`RigidBodyModel`].
    Rotors(RotorPlant),
}

impl Model {
    /// Builds the plant after validating its parameters.
    ///
    /// # Errors
    /// The first invalid parameter or model setting.
    pub fn new(config: ModelConfig, params: QuadrotorParams) -> Result<Self> {
        params.validate()?;
        config.validate()?;
        Ok(match config {
            ModelConfig::Reduced => Self::Reduced(ReducedModel::new(params)),
            rotors => Self::Rotors(
                RotorPlant::of(
                    &rotors,
                    params,
                    rotors.motor_time_constant_secs().unwrap_or(0.0),
                )
                .ok_or(Error::InvalidParameter {
                    field: "model".into(),
                    value: 0.0,
                    reason: "a rotor model",
                })?,
            ),
        })
    }

    /// The parameters the plant was built with.
    pub fn params(&self) -> &QuadrotorParams {
        match self {
            Self::Reduced(m) => m.params(),
            Self::Rotors(m) => &m.rotors().params,
        }
    }

    /// Model name for messages.
    pub fn name(&self) -> &'static str {
        match self {
            Self::Reduced(_) => "reduced",
            Self::Rotors(RotorPlant::Full(_)) => "full",
            Self::Rotors(RotorPlant::RigidBody(_)) => "rigid_body",
        }
    }

    /// The functional step: `(state, command, force)` → state after `dt_secs`. Pure; no checks.
    ///
    /// # Errors
    /// [`Error::UnsupportedCommand`] for rotor-speed commands on the reduced model.
    pub fn step(
        &self,
        integrator: Integrator,
        state: &State,
        command: &Command,
        force_in_world_n: [f64; 3],
        dt_secs: f64,
    ) -> Result<State> {
        match (self, command) {
            (Self::Reduced(m), Command::Virtual(u)) => {
                Ok(m.step(integrator, state, u, force_in_world_n, dt_secs))
            }
            (Self::Reduced(_), Command::RotorSpeeds { .. }) => Err(Error::UnsupportedCommand {
                command: "rotor_speeds",
                model: "reduced",
            }),
            (Self::Rotors(m), Command::Virtual(u)) => {
                let rotor_cmd = m.rotors().rotor_command_from_virtual(state, u);
                Ok(m.step(integrator, state, rotor_cmd, force_in_world_n, dt_secs))
            }
            (Self::Reduced(_), Command::BodyRates { .. }) => Err(Error::UnsupportedCommand {
                command: "body_rates",
                model: "reduced",
            }),
            (Self::Rotors(_), Command::BodyRates { .. }) => Err(Error::UnsupportedCommand {
                command: "body_rates (its rate loop keeps state, so only an env with action_mode=\"body_rates\" runs it)",
                model: "stateless full or rigid_body",
            }),
            (Self::Rotors(m), Command::RotorSpeeds { rotor_speeds_radps }) => Ok(m.step(
                integrator,
                state,
                *rotor_speeds_radps,
                force_in_world_n,
                dt_secs,
            )),
        }
    }

    /// The virtual input (u3..u6) that the plant actually realises for `command` at `state`: the command itself
    /// for the reduced model; for the full model the thrust and angular accelerations produced by the (clamped)
    /// rotor speeds. For [`Command::BodyRates`], whose rate loop keeps its state in the env, the command itself
    /// (thrust and setpoints).
    pub fn applied_input(&self, state: &State, command: &Command) -> [f64; 4] {
        match (self, command) {
            // The loop's integral of `body_rates` lives in the env: the command itself.
            (Self::Reduced(_), c) | (Self::Rotors(_), c @ Command::BodyRates { .. }) => {
                c.to_array()
            }
            (Self::Rotors(m), Command::Virtual(u)) => {
                let m = m.rotors();
                m.virtual_from_rotor_speeds(
                    state,
                    &m.effective_rotor_speeds(state, m.rotor_command_from_virtual(state, u)),
                )
            }
            (Self::Rotors(m), Command::RotorSpeeds { rotor_speeds_radps }) => {
                let m = m.rotors();
                m.virtual_from_rotor_speeds(
                    state,
                    &m.effective_rotor_speeds(state, *rotor_speeds_radps),
                )
            }
        }
    }
}
