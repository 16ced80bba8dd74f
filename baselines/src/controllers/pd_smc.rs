//! The PD-sliding-mode family: A-PD-SMC (hard switching, Eq. 18-19) and AF-PD-SMC (fuzzy tuning, §3.3).
//!
//! Per channel: `s = e + λ ė`, `ν = k sat(s/ζ) + k_p e + k_d ė`. The gains take one of three values per
//! channel, `a = M (1 + spread)`, `b = M`, `c = M (1 − spread)` (docs/paper.md §2: Big, Medium, Small). A-PD-SMC picks
//! k_p = a if e·s > ε, b if |e·s| ≤ ε, c if e·s < −ε (k_d likewise with ė·s). AF-PD-SMC replaces the
//! inequalities with two Sugeno systems per channel, (s, e) → k_p and (s, ė) → k_d, over Table 1.

use serde::{Deserialize, Serialize};

use super::{Channel, ChannelInternals, ChannelLaw, NominalModel, sat};
use crate::error::{Error, Result};
use crate::fuzzy::{AndOperator, SugenoSystem, paper_rule_table};

/// Gains of one channel (docs/paper.md §2 table). `kp`, `kd` are the middle (M) values; the spread makes a and c.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ChannelGains {
    /// λ of the surface s = e + λ ė, s.
    pub lambda_secs: f64,
    /// Switching gain k (m/s² or rad/s²).
    pub switching_gain: f64,
    /// Boundary-layer thickness ζ (m or rad).
    pub boundary_layer: f64,
    /// Middle proportional gain M of k_p, 1/s².
    pub kp: f64,
    /// Middle derivative gain M of k_d, 1/s.
    pub kd: f64,
}

impl ChannelGains {
    const fn new(
        lambda_secs: f64,
        switching_gain: f64,
        boundary_layer: f64,
        kp: f64,
        kd: f64,
    ) -> Self {
        Self {
            lambda_secs,
            switching_gain,
            boundary_layer,
            kp,
            kd,
        }
    }

    fn validate(&self, field: &str, with_pd: bool) -> Result<()> {
        let sliding = [
            ("lambda_secs", self.lambda_secs),
            ("switching_gain", self.switching_gain),
            ("boundary_layer", self.boundary_layer),
        ];
        let pd = [("kp", self.kp), ("kd", self.kd)];
        let checked = if with_pd {
            &[sliding.as_slice(), pd.as_slice()].concat()
        } else {
            &sliding.to_vec()
        };
        for &(name, v) in checked {
            if !(v.is_finite() && v > 0.0) {
                return Err(Error::InvalidConfig {
                    field: format!("{field}.{name}"),
                    value: v,
                    reason: "must be finite and > 0",
                });
            }
        }
        Ok(())
    }
}

/// Gains of the four channel groups. Defaults are docs/paper.md §2: only k_pz is printed in the paper; the rest are
/// chosen so each inner loop is ≥ 5× faster than its outer loop and each k exceeds the disturbance F/m.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct PdSmcGains {
    /// z: λ 0.2 s, k 2.0 m/s², ζ 0.05 m, k_p 50, k_d 14.
    pub z: ChannelGains,
    /// x and y: λ 0.5 s, k 1.5 m/s², ζ 0.1 m, k_p 9, k_d 6.
    pub xy: ChannelGains,
    /// θ and φ: λ 0.1 s, k 10 rad/s², ζ 0.02 rad, k_p 225, k_d 30.
    pub tilt: ChannelGains,
    /// ψ: λ 0.2 s, k 5 rad/s², ζ 0.02 rad, k_p 25, k_d 10.
    pub yaw: ChannelGains,
}

impl Default for PdSmcGains {
    fn default() -> Self {
        Self {
            z: ChannelGains::new(0.2, 2.0, 0.05, 50.0, 14.0),
            xy: ChannelGains::new(0.5, 1.5, 0.1, 9.0, 6.0),
            tilt: ChannelGains::new(0.1, 10.0, 0.02, 225.0, 30.0),
            yaw: ChannelGains::new(0.2, 5.0, 0.02, 25.0, 10.0),
        }
    }
}

impl PdSmcGains {
    /// The gains of a channel.
    pub fn channel(&self, c: Channel) -> &ChannelGains {
        match c {
            Channel::X | Channel::Y => &self.xy,
            Channel::Z => &self.z,
            Channel::Pitch | Channel::Roll => &self.tilt,
            Channel::Yaw => &self.yaw,
        }
    }

    /// Checks every gain; with `with_pd = false` only λ, k and ζ (for SMC, which has no k_p, k_d).
    ///
    /// # Errors
    /// [`Error::InvalidConfig`] naming the first bad field.
    pub fn validate(&self, with_pd: bool) -> Result<()> {
        self.z.validate("gains.z", with_pd)?;
        self.xy.validate("gains.xy", with_pd)?;
        self.tilt.validate("gains.tilt", with_pd)?;
        self.yaw.validate("gains.yaw", with_pd)
    }
}

/// Normalisation of the fuzzy inputs onto the universe [−1, 1] (docs/paper.md §2, \[E\]).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct FuzzyScaling {
    /// s and e of x, y, z that map to 1, m. Default 0.05.
    pub position_m: f64,
    /// ė of x, y, z that maps to 1, m/s. Default 0.2.
    pub position_rate_mps: f64,
    /// s and e of θ, φ, ψ that map to 1, rad. Default 0.05.
    pub angle_rad: f64,
    /// ė of θ, φ, ψ that maps to 1, rad/s. Default 0.5.
    pub angle_rate_radps: f64,
}

impl Default for FuzzyScaling {
    fn default() -> Self {
        Self {
            position_m: 0.05,
            position_rate_mps: 0.2,
            angle_rad: 0.05,
            angle_rate_radps: 0.5,
        }
    }
}

/// Configuration shared by A-PD-SMC and AF-PD-SMC.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct PdSmcConfig {
    /// The controller's plant model.
    pub nominal: NominalModel,
    /// Channel gains.
    pub gains: PdSmcGains,
    /// Relative spread of the a / b / c gains: 0.02 reproduces the paper's 51/50/49; also reported at 0.2.
    /// Must be in [0, 1). Default 0.02.
    pub gain_spread: f64,
    /// ε of Eq. 18-19 (A-PD-SMC). Default 1e-4.
    pub switching_threshold: f64,
    /// Fuzzy input scaling (AF-PD-SMC).
    pub fuzzy_scaling: FuzzyScaling,
    /// Fuzzy AND (AF-PD-SMC). Default product.
    pub fuzzy_and: AndOperator,
}

impl Default for PdSmcConfig {
    fn default() -> Self {
        Self {
            nominal: NominalModel::default(),
            gains: PdSmcGains::default(),
            gain_spread: 0.02,
            switching_threshold: 1e-4,
            fuzzy_scaling: FuzzyScaling::default(),
            fuzzy_and: AndOperator::Product,
        }
    }
}

impl PdSmcConfig {
    fn validate(&self) -> Result<()> {
        self.nominal.validate()?;
        self.gains.validate(true)?;
        if !(self.gain_spread.is_finite() && (0.0..1.0).contains(&self.gain_spread)) {
            return Err(Error::InvalidConfig {
                field: "gain_spread".into(),
                value: self.gain_spread,
                reason: "must be in [0, 1)",
            });
        }
        if !(self.switching_threshold.is_finite() && self.switching_threshold >= 0.0) {
            return Err(Error::InvalidConfig {
                field: "switching_threshold".into(),
                value: self.switching_threshold,
                reason: "must be finite and >= 0",
            });
        }
        let f = &self.fuzzy_scaling;
        for (name, v) in [
            ("fuzzy_scaling.position_m", f.position_m),
            ("fuzzy_scaling.position_rate_mps", f.position_rate_mps),
            ("fuzzy_scaling.angle_rad", f.angle_rad),
            ("fuzzy_scaling.angle_rate_radps", f.angle_rate_radps),
        ] {
            if !(v.is_finite() && v > 0.0) {
                return Err(Error::InvalidConfig {
                    field: name.into(),
                    value: v,
                    reason: "must be finite and > 0",
                });
            }
        }
        Ok(())
    }

    /// `[S, M, B]` = `[c, b, a]` for a middle value.
    pub fn levels(&self, middle: f64) -> [f64; 3] {
        [
            middle * (1.0 - self.gain_spread),
            middle,
            middle * (1.0 + self.gain_spread),
        ]
    }
}

#[derive(Clone, Debug)]
pub(crate) enum Tuner {
    /// Gains set from outside (the RL "gains" action mode).
    External {
        kp: [f64; 6],
        kd: [f64; 6],
    },
    HardSwitching {
        threshold: f64,
    },
    Fuzzy {
        kp: Box<[SugenoSystem; 6]>,
        kd: Box<[SugenoSystem; 6]>,
        scaling: FuzzyScaling,
    },
}

/// The PD-SMC channel law with hard-switching or fuzzy gain tuning.
#[derive(Clone, Debug)]
pub struct PdSmcLaw {
    pub(crate) gains: [ChannelGains; 6],
    pub(crate) kp_levels: [[f64; 3]; 6],
    pub(crate) kd_levels: [[f64; 3]; 6],
    pub(crate) tuner: Tuner,
}

impl PdSmcLaw {
    fn base(config: &PdSmcConfig, tuner: Tuner) -> Self {
        let gains = Channel::ALL.map(|c| *config.gains.channel(c));
        Self {
            gains,
            kp_levels: gains.map(|g| config.levels(g.kp)),
            kd_levels: gains.map(|g| config.levels(g.kd)),
            tuner,
        }
    }

    /// A-PD-SMC.
    ///
    /// # Errors
    /// [`Error::InvalidConfig`] naming the first bad field.
    pub fn hard_switching(config: &PdSmcConfig) -> Result<Self> {
        config.validate()?;
        Ok(Self::base(
            config,
            Tuner::HardSwitching {
                threshold: config.switching_threshold,
            },
        ))
    }

    /// AF-PD-SMC: Table 1 for both k_p and k_d of every channel, singletons S, M, B = c, b, a.
    ///
    /// # Errors
    /// [`Error::InvalidConfig`] naming the first bad field.
    pub fn fuzzy(config: &PdSmcConfig) -> Result<Self> {
        config.validate()?;
        let make =
            |levels: [f64; 3]| SugenoSystem::paper(paper_rule_table(), levels, config.fuzzy_and);
        let mut kp = Vec::with_capacity(6);
        let mut kd = Vec::with_capacity(6);
        for c in Channel::ALL {
            let g = config.gains.channel(c);
            kp.push(make(config.levels(g.kp))?);
            kd.push(make(config.levels(g.kd))?);
        }
        let to_array = |v: Vec<SugenoSystem>| -> Result<Box<[SugenoSystem; 6]>> {
            v.try_into().map(Box::new).map_err(|_| Error::InvalidFuzzy {
                reason: "expected six channels".into(),
            })
        };
        let tuner = Tuner::Fuzzy {
            kp: to_array(kp)?,
            kd: to_array(kd)?,
            scaling: config.fuzzy_scaling,
        };
        Ok(Self::base(config, tuner))
    }

    /// PD-SMC whose k_p, k_d are set by [`Self::set_gains`] (initially the M values): the law of the RL
    /// "gains" action mode, a learned analogue of the fuzzy tuner.
    ///
    /// # Errors
    /// [`Error::InvalidConfig`] naming the first bad field.
    pub fn external(config: &PdSmcConfig) -> Result<Self> {
        config.validate()?;
        let gains = Channel::ALL.map(|c| *config.gains.channel(c));
        let tuner = Tuner::External {
            kp: gains.map(|g| g.kp),
            kd: gains.map(|g| g.kd),
        };
        Ok(Self::base(config, tuner))
    }

    /// Sets the gains of an external law (ignored by the other tuners).
    pub fn set_gains(&mut self, kp_new: [f64; 6], kd_new: [f64; 6]) {
        if let Tuner::External { kp, kd } = &mut self.tuner {
            *kp = kp_new;
            *kd = kd_new;
        }
    }

    /// The middle (M) k_p and k_d of every channel.
    pub fn middle_gains(&self) -> ([f64; 6], [f64; 6]) {
        (self.gains.map(|g| g.kp), self.gains.map(|g| g.kd))
    }

    /// The `[S, M, B]` levels of k_p and k_d of a channel.
    pub fn levels(&self, c: Channel) -> ([f64; 3], [f64; 3]) {
        (self.kp_levels[c as usize], self.kd_levels[c as usize])
    }
}

pub(crate) fn hard_switch(product: f64, threshold: f64, levels: [f64; 3]) -> f64 {
    if product > threshold {
        levels[2]
    } else if product < -threshold {
        levels[0]
    } else {
        levels[1]
    }
}

impl ChannelLaw for PdSmcLaw {
    fn name(&self) -> &'static str {
        match self.tuner {
            Tuner::External { .. } => "pd-smc-gains",
            Tuner::HardSwitching { .. } => "a-pd-smc",
            Tuner::Fuzzy { .. } => "af-pd-smc",
        }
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
        _feedforward: f64,
        _dt: f64,
    ) -> ChannelInternals {
        let i = c as usize;
        let g = &self.gains[i];
        let s = e + g.lambda_secs * e_dot;
        let switching = g.switching_gain * sat(s / g.boundary_layer);
        let (kp, kd) = match &self.tuner {
            Tuner::External { kp, kd } => (kp[i], kd[i]),
            Tuner::HardSwitching { threshold } => (
                hard_switch(e * s, *threshold, self.kp_levels[i]),
                hard_switch(e_dot * s, *threshold, self.kd_levels[i]),
            ),
            Tuner::Fuzzy { kp, kd, scaling } => {
                let (scale, rate_scale) = if c.is_angle() {
                    (scaling.angle_rad, scaling.angle_rate_radps)
                } else {
                    (scaling.position_m, scaling.position_rate_mps)
                };
                (
                    kp[i].infer(s / scale, e / scale),
                    kd[i].infer(s / scale, e_dot / rate_scale),
                )
            }
        };
        ChannelInternals {
            error: e,
            error_rate: e_dot,
            surface: s,
            kp,
            kd,
            switching,
            command: switching + kp * e + kd * e_dot,
        }
    }
}
