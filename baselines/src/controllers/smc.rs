//! The classical sliding-mode law (section 3.1; docs/paper.md §2: "the paper's third curve, never specified"):
//! `ν = r̈ + ė / λ + (k / λ) sat(s / ζ)` with the same λ, k, ζ as the PD-SMC family. With it,
//! ṡ = ė + λ(r̈ − ν) = −k sat(s/ζ): the surface is reached at rate k and s then decays inside the layer.
//! The attitude channels have no known θ̈_d, φ̈_d and use 0.
//!
//! Internals: k_p = 0 and k_d = 1/λ (the ė/λ term), switching = (k/λ) sat(s/ζ).

use serde::{Deserialize, Serialize};

use super::{Channel, ChannelInternals, ChannelLaw, NominalModel, PdSmcGains, sat};
use crate::error::Result;

/// SMC configuration. Only λ, k and ζ of the gains are used.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct SmcConfig {
    /// The controller's plant model.
    pub nominal: NominalModel,
    /// λ, k, ζ per channel group (docs/paper.md §2); `kp`, `kd` are ignored.
    pub gains: PdSmcGains,
}

/// The classical SMC channel law.
#[derive(Clone, Debug)]
pub struct SmcLaw {
    pub(crate) gains: PdSmcGains,
}

impl SmcLaw {
    /// Builds the law.
    ///
    /// # Errors
    /// [`crate::Error::InvalidConfig`] naming the first bad field.
    pub fn new(config: &SmcConfig) -> Result<Self> {
        config.nominal.validate()?;
        config.gains.validate(false)?;
        Ok(Self {
            gains: config.gains,
        })
    }
}

impl ChannelLaw for SmcLaw {
    fn name(&self) -> &'static str {
        "smc"
    }

    type Memory = ();

    fn memory(&self) {}

    fn restore(&mut self, (): ()) {}

    fn reset(&mut self) {}

    fn channel(
        &mut self,
        c: Channel,
        e: f64,
        e_dot: f64,
        feedforward: f64,
        _dt: f64,
    ) -> ChannelInternals {
        let g = self.gains.channel(c);
        let s = e + g.lambda_secs * e_dot;
        let switching = g.switching_gain / g.lambda_secs * sat(s / g.boundary_layer);
        ChannelInternals {
            error: e,
            error_rate: e_dot,
            surface: s,
            kp: 0.0,
            kd: 1.0 / g.lambda_secs,
            switching,
            command: feedforward + e_dot / g.lambda_secs + switching,
        }
    }
}
