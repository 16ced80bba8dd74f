//! The lane engine's physics: the decimation loop, written once and stepped by the env's lane blocks
//! ([`crate::env`]), the physics-only [`crate::BatchSimulator`] and the scalar [`crate::Simulator`].
//!
//! ```text
//! inputs, stepping mask, wind(lane, t) ──► reduced(): for each sub-step: wind → LaneDrive → rk_step_lanes
//!                                           (one SIMD dispatch; a lane that leaves the finite range is put back)
//! state, command, wind(t)             ──► rotors():  for each sub-step: wind → RotorPlant::step (scalar)
//!                                      ──► Stepped { taken, last_force, diverged } per lane
//! ```
//!
//! The callers own their storage (states, winds, step counters) and only say which lanes step and how the
//! wind of a lane is drawn, so every path runs the same IEEE operations in the same order: a physics-only
//! batch, the scalar simulator and the env give the same bits.

use crate::integrator::Integrator;
use crate::model::RotorPlant;
use crate::model::reduced::{LaneDrive, LaneScratch, rk_step_lanes};
use crate::rate_loop::{RateLoopGains, RateLoopState};
use crate::simd::SimdLevel;
use crate::state::{PlantInput, STATE_DIM, State};

/// The reduced-model states of `L` lanes, component-major, with their plant coefficients and RK scratch.
#[derive(Clone, Debug)]
pub(crate) struct LanePlant<const L: usize> {
    /// Component `k` of lane `l` is `y[k][l]` (the 12 rigid-body components).
    pub(crate) y: [[f64; L]; STATE_DIM],
    /// Per-lane coefficients and the held input and force.
    pub(crate) drive: LaneDrive<L>,
    scratch: LaneScratch<L>,
}

impl<const L: usize> LanePlant<L> {
    /// Every lane at `state`, with no plant coefficients yet ([`LaneDrive::set_params`]).
    pub(crate) fn at(state: &State) -> Self {
        Self {
            y: state.to_array().map(|v| [v; L]),
            drive: LaneDrive::default(),
            scratch: LaneScratch::default(),
        }
    }

    /// The state of lane `l` (rotor speeds zero: the reduced model has none).
    pub(crate) fn state(&self, l: usize) -> State {
        State::from_array(&std::array::from_fn(|k| self.y[k][l]))
    }

    /// Puts lane `l` at `state`.
    pub(crate) fn set_state(&mut self, l: usize, state: &State) {
        let y = state.to_array();
        for k in 0..STATE_DIM {
            self.y[k][l] = y[k];
        }
    }
}

/// How the sub-steps of one call run.
#[derive(Clone, Copy, Debug)]
pub(crate) struct Substeps {
    /// The integrator.
    pub(crate) integrator: Integrator,
    /// Physics steps per call.
    pub(crate) count: u32,
    /// Physics step, s.
    pub(crate) dt_secs: f64,
    /// No wind is configured: the force is zero and the winds are not sampled.
    pub(crate) calm: bool,
    /// A lane whose state would leave the finite range is put back and reported (the env, the scalar
    /// simulator). Off, states are stored as they come and nothing is checked (the physics-only batch, which the
    /// benchmarks time as the bare cost of the physics).
    pub(crate) guard: bool,
}

/// What one call did, per lane.
#[derive(Clone, Copy, Debug)]
pub(crate) struct Stepped<const L: usize> {
    /// Physics steps taken (fewer than asked where the lane diverged).
    pub(crate) taken: [u64; L],
    /// The force held over the last step taken, N (world frame).
    pub(crate) last_force_in_world_n: [[f64; 3]; L],
    /// The lane's state stopped being finite; it keeps its last finite state.
    pub(crate) diverged: [bool; L],
    /// For a diverged lane, the first component that was not finite (in [`State::to_full_array`]'s order)
    /// and its value.
    pub(crate) first_non_finite: [Option<(usize, f64)>; L],
}

impl<const L: usize> Stepped<L> {
    /// Nothing stepped yet.
    pub(crate) fn none() -> Self {
        Self {
            taken: [0; L],
            last_force_in_world_n: [[0.0; 3]; L],
            diverged: [false; L],
            first_non_finite: [None; L],
        }
    }
}

/// The reduced model's sub-steps over all lanes at once, compiled for `simd`, written into `out`. Lane `l`
/// steps where `stepping[l]`, from physics step `first_step[l]`, under `inputs[l]` and the force
/// `wind(l, t_secs)`. Lanes that do not step (padding, resets, errors) are put back after every sub-step, so
/// they keep their state; guarded, so are lanes that diverge. Every stepping lane has an input (padding lanes
/// beyond `inputs` do not step).
#[allow(unsafe_code, clippy::too_many_arguments)]
pub(crate) fn reduced<const L: usize, W: FnMut(usize, f64) -> [f64; 3]>(
    simd: SimdLevel,
    plant: &mut LanePlant<L>,
    inputs: &[PlantInput],
    stepping: &[bool; L],
    first_step: &[u64; L],
    wind: W,
    substeps: Substeps,
    out: &mut Stepped<L>,
) {
    let call = Call {
        inputs,
        stepping,
        first_step,
        substeps,
    };
    crate::simd::dispatch!(
        simd,
        reduced_body(plant, &call, wind, out),
        avx2: reduced_avx2(plant, &call, wind, out),
        avx512: reduced_avx512(plant, &call, wind, out),
    );
}

/// The read-only arguments of [`reduced`].
struct Call<'a, const L: usize> {
    inputs: &'a [PlantInput],
    stepping: &'a [bool; L],
    first_step: &'a [u64; L],
    substeps: Substeps,
}

#[inline(always)]
#[allow(clippy::inline_always)] // inlined into each target-feature copy below
fn reduced_body<const L: usize, W: FnMut(usize, f64) -> [f64; 3]>(
    plant: &mut LanePlant<L>,
    call: &Call<'_, L>,
    mut wind: W,
    out: &mut Stepped<L>,
) {
    let Substeps {
        integrator,
        count,
        dt_secs: dt,
        calm,
        guard,
    } = call.substeps;
    let mut active = *call.stepping;
    let all_active = active.iter().all(|a| *a);
    let mut forces = [[0.0; 3]; L];
    out.taken = [0; L];
    if guard {
        // Unguarded, nothing diverges: these stay as they were made (`Stepped::none`).
        out.diverged = [false; L];
        out.first_non_finite = [None; L];
    }
    let inputs = &call.inputs[..L.min(call.inputs.len())];
    debug_assert!(
        active[inputs.len()..].iter().all(|a| !a),
        "a stepping lane has no input"
    );
    for _ in 0..count {
        // Every lane's time at once (one vector pass), then the winds lane by lane.
        let t_secs: [f64; L] =
            std::array::from_fn(|l| (call.first_step[l] + out.taken[l]) as f64 * dt);
        for (l, input) in inputs.iter().enumerate() {
            if active[l] {
                if !calm {
                    forces[l] = wind(l, t_secs[l]);
                }
                plant.drive.set_input(l, input, forces[l]);
            }
        }
        // Unguarded with every lane stepping, there is nothing to put back and nothing to check: no copy.
        let before = if guard || !all_active {
            Some(plant.y)
        } else {
            None
        };
        rk_step_lanes(
            integrator,
            &mut plant.y,
            &plant.drive,
            dt,
            &mut plant.scratch,
        );
        let Some(before) = before else {
            for t in &mut out.taken {
                *t += 1;
            }
            out.last_force_in_world_n = forces;
            continue;
        };
        // x − x is 0 for a finite x and NaN for ±inf and NaN: one vectorised pass finds the lanes that left the
        // finite range.
        let mut probe = [0.0; L];
        #[allow(clippy::eq_op)] // x − x is the point: it is NaN exactly where x is not finite
        for component in &plant.y {
            for l in 0..L {
                probe[l] += component[l] - component[l];
            }
        }
        if all_active && probe.iter().all(|p| *p == 0.0) {
            // The common case: every lane stepped and stayed finite.
            for t in &mut out.taken {
                *t += 1;
            }
            out.last_force_in_world_n = forces;
            continue;
        }
        let non_finite = if guard {
            probe.map(f64::is_nan)
        } else {
            [false; L]
        };
        let mut restore = [false; L];
        for l in 0..L {
            if !active[l] {
                restore[l] = true;
            } else if non_finite[l] {
                active[l] = false;
                out.diverged[l] = true;
                out.first_non_finite[l] = (0..STATE_DIM)
                    .map(|k| (k, plant.y[k][l]))
                    .find(|(_, v)| !v.is_finite());
                restore[l] = true;
            } else {
                out.taken[l] += 1;
                out.last_force_in_world_n[l] = forces[l];
            }
        }
        if restore.iter().any(|r| *r) {
            for k in 0..STATE_DIM {
                for l in 0..L {
                    if restore[l] {
                        plant.y[k][l] = before[k][l];
                    }
                }
            }
        }
    }
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
fn reduced_avx2<const L: usize, W: FnMut(usize, f64) -> [f64; 3]>(
    plant: &mut LanePlant<L>,
    call: &Call<'_, L>,
    wind: W,
    out: &mut Stepped<L>,
) {
    reduced_body(plant, call, wind, out);
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx512f")]
fn reduced_avx512<const L: usize, W: FnMut(usize, f64) -> [f64; 3]>(
    plant: &mut LanePlant<L>,
    call: &Call<'_, L>,
    wind: W,
    out: &mut Stepped<L>,
) {
    reduced_body(plant, call, wind, out);
}

/// What drives a rotor plant: the virtual inputs (mapped to rotor speeds by the plant's mixer each sub-step),
/// rotor-speed commands, or body-rate setpoints tracked by a rate loop each sub-step.
#[derive(Debug)]
pub(crate) enum RotorDrive<'a> {
    /// u3..u6.
    Virtual(&'a PlantInput),
    /// Commanded rotor speeds, rad/s.
    RotorSpeeds(&'a [f64; 4]),
    /// Collective thrust and a body-rate setpoint; the loop's state advances every sub-step.
    BodyRates {
        /// u3, N.
        thrust_n: f64,
        /// ω setpoint in body axes, rad/s.
        setpoint_radps: [f64; 3],
        /// The loop.
        gains: &'a RateLoopGains,
        /// Its state.
        state: &'a mut RateLoopState,
    },
}

/// A rate or acceleration between the paper's η order (θ, φ, ψ) and body axes (x, y, z): (θ, φ, ψ) =
/// (−y, −x, z). The map is its own inverse, so it converts both ways.
pub(crate) fn swap_eta_body([a, b, c]: [f64; 3]) -> [f64; 3] {
    [-b, -a, c]
}

/// The body rates (x, y, z) of a state, whose attitude rates are (θ̇, φ̇, ψ̇) = (−ω_y, −ω_x, ω_z).
pub(crate) fn body_rates_radps(state: &State) -> [f64; 3] {
    swap_eta_body(state.attitude_rate_radps)
}

/// The virtual input of a body-frame angular acceleration α: (θ̈, φ̈, ψ̈) = (−α_y, −α_x, α_z).
pub(crate) fn virtual_of_body_accel(thrust_n: f64, alpha_radps2: [f64; 3]) -> PlantInput {
    PlantInput {
        thrust_n,
        angular_accel_radps2: swap_eta_body(alpha_radps2),
    }
}

/// The rotor plant's sub-steps for one env (the full and rigid-body models have no lane form), from physics
/// step `first_step`, under the force `wind(t_secs)`. Guarded, a sub-step whose state is not finite is not
/// taken: the env keeps its last finite state and the result says it diverged.
pub(crate) fn rotors<W: FnMut(f64) -> [f64; 3]>(
    model: &RotorPlant,
    state: &mut State,
    mut drive: RotorDrive<'_>,
    first_step: u64,
    mut wind: W,
    substeps: Substeps,
) -> Stepped<1> {
    let mut out = Stepped::none();
    for _ in 0..substeps.count {
        let t = (first_step + out.taken[0]) as f64 * substeps.dt_secs;
        let force = if substeps.calm { [0.0; 3] } else { wind(t) };
        let rotor_cmd = match &mut drive {
            RotorDrive::Virtual(u) => model.rotors().rotor_command_from_virtual(state, u),
            RotorDrive::RotorSpeeds(cmd) => **cmd,
            RotorDrive::BodyRates {
                thrust_n,
                setpoint_radps,
                gains,
                state: rate_loop,
            } => {
                let alpha = rate_loop.update(
                    gains,
                    *setpoint_radps,
                    body_rates_radps(state),
                    substeps.dt_secs,
                );
                model
                    .rotors()
                    .rotor_command_from_virtual(state, &virtual_of_body_accel(*thrust_n, alpha))
            }
        };
        let next = model.step(
            substeps.integrator,
            state,
            rotor_cmd,
            force,
            substeps.dt_secs,
        );
        if !next.is_finite() {
            out.diverged[0] = true;
            out.first_non_finite[0] = next
                .to_full_array()
                .into_iter()
                .enumerate()
                .find(|(_, v)| !v.is_finite());
            break;
        }
        *state = next;
        out.taken[0] += 1;
        out.last_force_in_world_n[0] = force;
    }
    out
}
