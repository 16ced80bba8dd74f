//! Plant models behind one small [`Dynamics`] trait.
//!
//! - [`reduced`]: the paper's simulated model (Eq. 2-3 with drag and an external force), written once over
//!   `L` lanes so that one env (`L = 1`) and a block of eight (`L = 8`) run the same arithmetic.
//! - [`full`]: the rigid-body model of Eq. 1 with rotors, mixer, motor lag and rotor-speed limits.
//!
//! Both take the wind as a world-frame force held over the physics step.

pub mod full;
pub mod reduced;

use serde::{Deserialize, Serialize};

use crate::error::{Error, Result};
use crate::integrator::{Integrator, OdeState};
use crate::params::QuadrotorParams;
use crate::state::{Command, State};

pub use full::FullModel;
pub use reduced::ReducedModel;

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
#[serde(tag = "type", rename_all = "kebab-case", deny_unknown_fields)]
pub enum ModelConfig {
    /// The paper's reduced model (Eq. 2-3). Default.
    #[default]
    Reduced,
    /// The rigid-body model of Eq. 1 with rotors.
    Full {
        /// First-order motor time constant in s; 0 means rotor speeds follow their commands at once. Default 0.
        #[serde(default)]
        motor_time_constant_secs: f64,
    },
}

impl ModelConfig {
    /// Short name: `reduced` or `full`.
    pub fn name(&self) -> &'static str {
        match self {
            Self::Reduced => "reduced",
            Self::Full { .. } => "full",
        }
    }

    /// Checks the settings.
    ///
    /// # Errors
    /// [`Error::InvalidParameter`] for a negative or non-finite motor time constant.
    pub fn validate(&self) -> Result<()> {
        if let Self::Full {
            motor_time_constant_secs: tau,
        } = self
            && !(tau.is_finite() && *tau >= 0.0)
        {
            return Err(Error::InvalidParameter {
                field: "model.motor_time_constant_secs".into(),
                value: *tau,
                reason: "must be finite and >= 0",
            });
        }
        Ok(())
    }
}

/// A ready-to-step plant.
#[derive(Clone, Debug, PartialEq)]
pub enum Model {
    /// See [`ReducedModel`].
    Reduced(ReducedModel),
    /// See [`FullModel`].
    Full(FullModel),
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
            ModelConfig::Full {
                motor_time_constant_secs,
            } => Self::Full(FullModel::new(params, motor_time_constant_secs)),
        })
    }

    /// The parameters the plant was built with.
    pub fn params(&self) -> &QuadrotorParams {
        match self {
            Self::Reduced(m) => m.params(),
            Self::Full(m) => &m.params,
        }
    }

    /// Model name for messages.
    pub fn name(&self) -> &'static str {
        match self {
            Self::Reduced(_) => "reduced",
            Self::Full(_) => "full",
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
                command: "rotor-speeds",
                model: "reduced",
            }),
            (Self::Full(m), Command::Virtual(u)) => {
                let rotor_cmd = m.rotor_command_from_virtual(state, u);
                Ok(m.step(integrator, state, rotor_cmd, force_in_world_n, dt_secs))
            }
            (Self::Full(m), Command::RotorSpeeds { rotor_speeds_radps }) => Ok(m.step(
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
    /// rotor speeds.
    pub fn applied_input(&self, state: &State, command: &Command) -> [f64; 4] {
        match (self, command) {
            (Self::Reduced(_), c) => c.to_array(),
            (Self::Full(m), Command::Virtual(u)) => m.virtual_from_rotor_speeds(
                state,
                &m.effective_rotor_speeds(state, m.rotor_command_from_virtual(state, u)),
            ),
            (Self::Full(m), Command::RotorSpeeds { rotor_speeds_radps }) => m
                .virtual_from_rotor_speeds(
                    state,
                    &m.effective_rotor_speeds(state, *rotor_speeds_radps),
                ),
        }
    }
}
