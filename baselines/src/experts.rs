//! The paper's experts as the environment hosts them: [`PaperExperts`] implements env-core's
//! [`ExpertSource`], and [`Hosted`] / [`GainsLaw`] wrap the controllers of [`crate::controllers`] as
//! [`Expert`]s.
//!
//! | role | expert |
//! |---|---|
//! | `ResidualBase` | AF-PD-SMC |
//! | `GainsLaw` | PD-SMC whose gains the action sets (its switching term and cascade as A-PD-SMC's) |
//! | `Named(name)` | any of [`CONTROLLER_NAMES`] |
//!
//! The env hosts them in their lane form ([`ExpertSource::build_lanes`]: [`CascadeLanes`], one call per block
//! of envs); [`ExpertSource::build`] gives the scalar expert that each lane equals.
//!
//! Every expert assumes the nominal plant it is given (the scenario's, never the randomised one) and the
//! env's gain spread; the other PD-SMC settings are [`PdSmcConfig`]'s defaults.

use quadgym_env_core::expert::{
    Expert, ExpertRole, ExpertSettings, ExpertSource, Internals, LaneExpert,
};
use quadgym_env_core::{PlantInput, QuadrotorParams, RefSample, State};

use crate::controllers::{
    CONTROLLER_NAMES, Cascade, Controller, ControllerConfig, ControllerKind, NominalModel,
    PdSmcConfig, PdSmcLaw,
};
use crate::error::Error;
use crate::lanes::CascadeLanes;

/// A baselines error as env-core's [`quadgym_env_core::Error::Expert`].
pub(crate) fn hosted_error(expert: &str, e: &Error) -> quadgym_env_core::Error {
    match e {
        Error::UnknownController { name, known } => quadgym_env_core::Error::UnknownExpert {
            name: name.clone(),
            known: known.clone(),
        },
        Error::Env(inner) => inner.clone(),
        other => quadgym_env_core::Error::Expert {
            expert: expert.into(),
            message: other.to_string(),
            bad_input: !matches!(other, Error::NonFiniteCommand { .. }),
        },
    }
}

/// One of the four controllers, hosted by an env.
#[derive(Clone, Debug)]
pub struct Hosted(pub ControllerKind);

impl Expert for Hosted {
    fn name(&self) -> &str {
        Controller::name(&self.0)
    }

    fn reset(&mut self) {
        Controller::reset(&mut self.0);
    }

    fn control(
        &mut self,
        t_secs: f64,
        state: &State,
        reference: &RefSample,
    ) -> quadgym_env_core::Result<PlantInput> {
        Controller::control(&mut self.0, t_secs, state, reference)
            .map_err(|e| hosted_error(Controller::name(&self.0), &e))
    }

    fn internals(&self) -> Internals {
        *Controller::internals(&self.0)
    }

    fn clone_box(&self) -> Box<dyn Expert> {
        Box::new(self.clone())
    }

    fn middle_gains(&self) -> Option<([f64; 6], [f64; 6])> {
        match &self.0 {
            ControllerKind::APdSmc(c) | ControllerKind::AfPdSmc(c) => Some(c.law().middle_gains()),
            ControllerKind::Smc(_) | ControllerKind::Pid(_) => None,
        }
    }
}

/// The law of the `gains` action mode: PD-SMC with gains set from outside.
#[derive(Clone, Debug)]
pub struct GainsLaw(pub Cascade<PdSmcLaw>);

impl Expert for GainsLaw {
    fn name(&self) -> &'static str {
        "pd-smc (gains)"
    }

    fn reset(&mut self) {
        Controller::reset(&mut self.0);
    }

    fn control(
        &mut self,
        t_secs: f64,
        state: &State,
        reference: &RefSample,
    ) -> quadgym_env_core::Result<PlantInput> {
        Controller::control(&mut self.0, t_secs, state, reference)
            .map_err(|e| hosted_error("pd-smc (gains)", &e))
    }

    fn internals(&self) -> Internals {
        *Controller::internals(&self.0)
    }

    fn clone_box(&self) -> Box<dyn Expert> {
        Box::new(self.clone())
    }

    fn middle_gains(&self) -> Option<([f64; 6], [f64; 6])> {
        Some(self.0.law().middle_gains())
    }

    fn set_gains(&mut self, kp: [f64; 6], kd: [f64; 6]) -> quadgym_env_core::Result<()> {
        self.0.law_mut().set_gains(kp, kd);
        Ok(())
    }
}

/// The experts of this crate, for envs (see the module docs).
#[derive(Clone, Copy, Debug, Default)]
pub struct PaperExperts;

/// What [`PaperExperts`] builds for a role, before it is wrapped as a scalar or a lane expert.
enum Built {
    Hosted(ControllerKind),
    Gains(Cascade<PdSmcLaw>),
}

impl PaperExperts {
    fn built(
        role: ExpertRole<'_>,
        nominal: &QuadrotorParams,
        settings: &ExpertSettings,
    ) -> quadgym_env_core::Result<Built> {
        let nominal = NominalModel {
            yaw_aware_tilt: settings.yaw_aware_tilt,
            ..NominalModel::from_params(nominal)
        };
        let pd = PdSmcConfig {
            gain_spread: settings.gain_spread,
            nominal: nominal.clone(),
            ..PdSmcConfig::default()
        };
        let built: Result<Built, (String, Error)> = match role {
            ExpertRole::ResidualBase => ControllerConfig::AfPdSmc(pd)
                .build()
                .map(Built::Hosted)
                .map_err(|e| ("af-pd-smc".to_string(), e)),
            ExpertRole::GainsLaw => PdSmcLaw::external(&pd)
                .and_then(|law| Cascade::new(nominal.clone(), law))
                .map(Built::Gains)
                .map_err(|e| ("pd-smc (gains)".to_string(), e)),
            ExpertRole::Named(name) => ControllerConfig::by_name(name, settings.gain_spread)
                .and_then(|mut config| {
                    config.set_nominal(nominal.clone());
                    config.build()
                })
                .map(Built::Hosted)
                .map_err(|e| (name.to_string(), e)),
        };
        built.map_err(|(name, e)| hosted_error(&name, &e))
    }
}

impl ExpertSource for PaperExperts {
    fn names(&self) -> Vec<String> {
        CONTROLLER_NAMES.iter().map(ToString::to_string).collect()
    }

    fn build(
        &self,
        role: ExpertRole<'_>,
        nominal: &QuadrotorParams,
        settings: &ExpertSettings,
    ) -> quadgym_env_core::Result<Box<dyn Expert>> {
        Ok(match Self::built(role, nominal, settings)? {
            Built::Hosted(c) => Box::new(Hosted(c)),
            Built::Gains(c) => Box::new(GainsLaw(c)),
        })
    }

    /// The lane form, [`CascadeLanes`]: each lane equal to [`Self::build`]'s expert to the last bit.
    fn build_lanes(
        &self,
        role: ExpertRole<'_>,
        nominal: &QuadrotorParams,
        settings: &ExpertSettings,
        lanes: usize,
    ) -> Option<quadgym_env_core::Result<Box<dyn LaneExpert>>> {
        Some(Self::built(role, nominal, settings).map(|built| {
            Box::new(match built {
                Built::Hosted(c) => CascadeLanes::new(&c, settings, lanes),
                Built::Gains(c) => CascadeLanes::gains_law(c.law(), c.nominal(), settings, lanes),
            }) as Box<dyn LaneExpert>
        }))
    }
}
