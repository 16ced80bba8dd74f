//! The action modes of a lane: the forward map from an action to the plant command (the expert modes ask the
//! lane's expert) and the inverse map that expresses an expert's command as an action of the env's mode.

use std::collections::btree_map::Entry;

use super::{Block, MAX_ACTION, Shared};
use crate::env::config::ActionMode;
use crate::error::{Error, Result};
use crate::model::FullModel;
use crate::physics::{body_rates_radps, swap_eta_body};
use crate::reference::RefSample;
use crate::state::{Command, PlantInput};

impl<const L: usize> Block<L> {
    /// The command of lane `l` for the clipped action `a`; advances the registered experts.
    pub(super) fn command(
        &mut self,
        shared: &Shared,
        l: usize,
        a: &[f64; MAX_ACTION],
    ) -> Result<Command> {
        let s = &shared.config.action_scaling;

        // The experts see what the policy sees.
        let (t, seen) = self.observed_state(shared, l).ok_or(Error::NotReset)?;
        let lane = &mut self.lanes[l];
        let (mg, [lo, hi]) = (lane.design_hover_thrust_n, lane.design_thrust_limits_n);
        let needs_reference = lane.base.is_some() || !lane.named.is_empty();
        let reference = if needs_reference {
            shared
                .constant_reference
                .unwrap_or_else(|| lane.reference.sample(t))
        } else {
            RefSample::default()
        };
        let command = match shared.config.action_mode {
            ActionMode::ThrustAccel => Command::Virtual(PlantInput {
                thrust_n: (mg * (1.0 + a[0])).clamp(lo, hi),
                angular_accel_radps2: [a[1], a[2], a[3]].map(|v| v * s.max_angular_accel_radps2),
            }),
            ActionMode::RotorSpeeds => {
                // Around the hover speed of the vehicle as designed: the agent is not told the drawn mass or
                // thrust factor.
                let nominal_hover = lane.design.hover_rotor_speed_radps();
                Command::RotorSpeeds {
                    rotor_speeds_radps: [a[0], a[1], a[2], a[3]]
                        .map(|v| nominal_hover * (1.0 + s.rotor_speed_range * v)),
                }
            }
            ActionMode::BodyRates => Command::BodyRates {
                thrust_n: (mg * (1.0 + a[0])).clamp(lo, hi),
                body_rate_radps: [a[1], a[2], a[3]].map(|v| v * s.max_body_rate_radps),
            },
            ActionMode::MotorForces => {
                // Thrust fractions of the vehicle as designed, as the firmware's normalizedForces are.
                let top = lane.design.max_rotor_speed_radps;
                Command::RotorSpeeds {
                    rotor_speeds_radps: [a[0], a[1], a[2], a[3]]
                        .map(|v| top * (0.5 * (1.0 + v)).max(0.0).sqrt()),
                }
            }
            ActionMode::Residual => {
                let base = lane
                    .base
                    .as_mut()
                    .ok_or(Error::NotReset)?
                    .control(t, &seen, &reference)?;
                Command::Virtual(PlantInput {
                    thrust_n: (base.thrust_n + a[0] * s.residual_thrust_fraction * mg)
                        .clamp(lo, hi),
                    angular_accel_radps2: std::array::from_fn(|i| {
                        base.angular_accel_radps2[i] + a[i + 1] * s.residual_angular_accel_radps2
                    }),
                })
            }
            ActionMode::Gains => {
                let law = lane.base.as_mut().ok_or(Error::NotReset)?;
                let (kp_m, kd_m) = law.middle_gains().ok_or_else(|| Error::Expert {
                    expert: law.name().to_string(),
                    message: "the gains mode needs an expert with PD-SMC gains".into(),
                    bad_input: true,
                })?;
                let kp = std::array::from_fn(|c| kp_m[c] * (1.0 + s.gain_range * a[c]));
                let kd = std::array::from_fn(|c| kd_m[c] * (1.0 + s.gain_range * a[6 + c]));
                law.set_gains(kp, kd)?;
                Command::Virtual(law.control(t, &seen, &reference)?)
            }
        };
        // Registered experts follow the trajectory, so their filters match what they would have seen.
        for e in lane.named.values_mut() {
            // A failure here cannot happen for a finite state; the expert then simply keeps its memory.
            let _ = e.control(t, &seen, &reference);
        }
        if lane.full.is_none() {
            // The reduced model realises its command; a rotor plant's realised input comes from its step.
            self.hot[l].last_input = PlantInput::from_array(command.to_array());
        }
        Ok(command)
    }

    /// The action expert `name` would give lane `l` now, in the env's action mode, clipped to [−1, 1].
    ///
    /// An expert is created on first use and from then on follows the episode (it sees every step's state),
    /// so its filters and integrators match the trajectory; asking does not advance it.
    ///
    /// # Errors
    /// [`Error::NotReset`], [`Error::UnknownExpert`], or [`Error::InvalidMode`] for `gains` with an expert
    /// that has no PD-SMC gains.
    pub fn expert_action(&mut self, shared: &Shared, l: usize, name: &str) -> Result<Vec<f64>> {
        if !self.is_reset(l) {
            return Err(Error::NotReset);
        }
        let (t, state) = self.observed_state(shared, l).ok_or(Error::NotReset)?;
        let lane = self.lanes.get_mut(l).ok_or(Error::NotReset)?;
        let reference = lane.reference.sample(t);
        // Evaluate a copy: asking must not advance the expert (it is advanced once per `step`).
        let mut expert = match lane.named.entry(name.to_string()) {
            Entry::Occupied(known) => known.get().clone(),
            Entry::Vacant(slot) => {
                let expert = slot
                    .insert(shared.named_expert(name, &lane.design)?)
                    .clone();
                self.hot[l].has_named_experts = true;
                expert
            }
        };
        let u = expert.control(t, &state, &reference)?;
        let s = shared.config.action_scaling;
        let mg = lane.design_hover_thrust_n;
        let clip = |v: f64| v.clamp(-1.0, 1.0);
        Ok(match shared.config.action_mode {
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
                let full = FullModel::new(lane.params.clone(), 0.0);
                let omega = full.rotor_command_from_virtual(&state, &u);
                let nominal_hover = lane.design.hover_rotor_speed_radps();
                omega
                    .iter()
                    .map(|w| clip((w / nominal_hover - 1.0) / s.rotor_speed_range))
                    .collect()
            }
            ActionMode::BodyRates => {
                // The setpoint whose proportional term alone gives the expert's angular acceleration:
                // ω_sp = ω + α / k_p per body axis (the loop's integral and derivative then add to it).
                let alpha = swap_eta_body(u.angular_accel_radps2);
                let omega = body_rates_radps(&state);
                let mut a = vec![clip(u.thrust_n / mg - 1.0)];
                a.extend((0..3).map(|i| {
                    clip((omega[i] + alpha[i] / s.rate_loop.kp_per_s[i]) / s.max_body_rate_radps)
                }));
                a
            }
            ActionMode::MotorForces => {
                let full = FullModel::new(lane.params.clone(), 0.0);
                let omega = full.rotor_command_from_virtual(&state, &u);
                let top = lane.design.max_rotor_speed_radps;
                omega
                    .iter()
                    .map(|w| clip(2.0 * (w / top).powi(2) - 1.0))
                    .collect()
            }
            ActionMode::Residual => {
                // The residual that turns AF-PD-SMC's command into this expert's (zero for af-pd-smc itself).
                let mut base_law = lane.base.clone().ok_or(Error::NotReset)?;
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
                let (kp_m, kd_m) = lane
                    .base
                    .as_ref()
                    .and_then(|b| b.middle_gains())
                    .ok_or(Error::NotReset)?;
                if expert.middle_gains().is_none() {
                    return Err(Error::InvalidMode {
                        field: "expert_action name".into(),
                        value: name.into(),
                        allowed: "a-pd-smc, af-pd-smc (the gains mode needs PD-SMC gains)".into(),
                    });
                }
                let internals = expert.internals();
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
}
