//! The experts over lanes: [`CascadeLanes`] evaluates the cascade of [`crate::controllers`] with any of its
//! channel laws for up to [`MAX_EXPERT_LANES`] envs side by side, as env-core's [`LaneExpert`], so that an env
//! block asks its expert once per step for all its lanes.
//!
//! ```text
//! LaneInputs (t, state, reference per lane) ─► finiteness per lane (the scalar expert's errors)
//!   ─► compute over lanes, compiled per vector extension:
//!        altitude law ─► u3 ─► position laws ─► θ_d, φ_d ─► filtered θ̇_d, φ̇_d ─► attitude laws
//!        (PD-SMC's fuzzy tuner: SugenoSystem::infer_lanes; PID: its integrals per lane)
//!   ─► per lane: a finite command commits the lane's memory and internals, else the lane's error
//! ```
//!
//! The law (gains, tuner, fuzzy systems) is shared by the lanes; each lane has its own nominal vehicle (set at
//! every episode with a blended vehicle) and memory. Every lane runs the scalar cascade's IEEE operations in the
//! same order ([`SugenoSystem::infer_lanes`](crate::fuzzy::SugenoSystem::infer_lanes) skips the same rules by
//! selection instead of branching), so a lane equals the scalar [`crate::controllers::Cascade`] for its vehicle to
//! the last bit, at every SIMD level: `baselines/tests/lane_experts.rs` checks every controller and the gains
//! law against it. The scalar cascade stays the reference (and runs the paper benchmark).

use quadgym_env_core::expert::{
    Channel, ChannelInternals, ExpertSettings, Internals, LaneExpert, LaneInputs, MAX_EXPERT_LANES,
};
use quadgym_env_core::simd::SimdLevel;
use quadgym_env_core::{PlantInput, QuadrotorParams};

use crate::controllers::pd_smc::{Tuner, hard_switch};
use crate::controllers::{
    Controller, ControllerKind, NominalModel, PdSmcLaw, PidLaw, SmcLaw, non_finite_input,
    reference_components, sat, wrap_angle,
};
use crate::error::Error;
use crate::experts::hosted_error;

/// Lanes of the storage: the widest block.
const W: usize = MAX_EXPERT_LANES;

/// A value per lane.
type X = [f64; W];

/// The channel law of a [`CascadeLanes`], shared by its lanes.
#[derive(Clone, Debug)]
#[allow(clippy::large_enum_variant)] // one per block of envs, read in every call: no indirection
enum Law {
    Smc(SmcLaw),
    PdSmc(PdSmcLaw),
    Pid(PidLaw),
}

/// The nominal model of every lane, as the cascade uses it.
#[derive(Clone, Copy, Debug, Default)]
struct NominalLanes {
    mass_kg: X,
    gravity_mps2: X,
    /// a_i = K_i / m.
    drag_per_mass: [X; 3],
    thrust_min_n: X,
    thrust_max_n: X,
    /// sin of the tilt limit.
    max_tilt_sin: X,
    min_tilt_cosine: X,
    derivative_filter_secs: X,
}

/// What a control call changes, per lane (restored by not committing a failed lane).
#[derive(Clone, Copy, Debug, Default)]
struct Memory {
    has_previous: [bool; W],
    previous_t_secs: X,
    previous_pitch_rad: X,
    previous_roll_rad: X,
    pitch_rate_desired_radps: X,
    roll_rate_desired_radps: X,
    /// PID's ∫e per channel.
    integral: [X; 6],
}

/// One channel's results over lanes, as [`ChannelInternals`].
#[derive(Clone, Copy, Debug)]
struct ChannelLanes<const N: usize> {
    error: [f64; N],
    error_rate: [f64; N],
    surface: [f64; N],
    kp: [f64; N],
    kd: [f64; N],
    switching: [f64; N],
    command: [f64; N],
}

impl<const N: usize> ChannelLanes<N> {
    fn lane(&self, l: usize) -> ChannelInternals {
        ChannelInternals {
            error: self.error[l],
            error_rate: self.error_rate[l],
            surface: self.surface[l],
            kp: self.kp[l],
            kd: self.kd[l],
            switching: self.switching[l],
            command: self.command[l],
        }
    }
}

/// The lanes' inputs of one call, component-major.
struct Seen<const N: usize> {
    t: [f64; N],
    /// `State::to_array` order.
    y: [[f64; N]; 12],
    /// Reference position, velocity, acceleration (world), yaw, yaw rate, yaw acceleration.
    r: [[f64; N]; 12],
}

/// One call's results before they are committed.
struct Computed<const N: usize> {
    u: [[f64; N]; 4],
    memory: Memory,
    channels: [ChannelLanes<N>; 6],
    pitch_desired_rad: [f64; N],
    roll_desired_rad: [f64; N],
}

/// The cascade of [`crate::controllers`] over lanes (see the module docs).
#[derive(Clone, Debug)]
pub struct CascadeLanes {
    /// The name env-core's `Expert` gives (`af-pd-smc`, `pd-smc (gains)`, …).
    hosted_name: &'static str,
    law: Law,
    yaw_aware_tilt: bool,
    lanes: usize,
    nominal: NominalLanes,
    memory: Memory,
    /// The gains of the `gains` law, per lane and channel.
    external_kp: [X; 6],
    external_kd: [X; 6],
    internals: [Internals; W],
}

impl CascadeLanes {
    /// `lanes` (1..=[`MAX_EXPERT_LANES`]) copies of `controller` (a built controller, whose nominal model every
    /// lane takes until [`LaneExpert::set_lane`]).
    pub fn new(controller: &ControllerKind, settings: &ExpertSettings, lanes: usize) -> Self {
        let hosted_name = Controller::name(controller);
        let (law, nominal) = match controller {
            ControllerKind::Smc(c) => (Law::Smc(c.law().clone()), c.nominal()),
            ControllerKind::APdSmc(c) | ControllerKind::AfPdSmc(c) => {
                (Law::PdSmc(c.law().clone()), c.nominal())
            }
            ControllerKind::Pid(c) => (Law::Pid(c.law().clone()), c.nominal()),
        };
        Self::from_law(law, nominal, hosted_name, settings, lanes)
    }

    /// The `gains` law (PD-SMC whose gains are set per lane) over `lanes` lanes.
    pub fn gains_law(
        law: &PdSmcLaw,
        nominal: &NominalModel,
        settings: &ExpertSettings,
        lanes: usize,
    ) -> Self {
        Self::from_law(
            Law::PdSmc(law.clone()),
            nominal,
            "pd-smc (gains)",
            settings,
            lanes,
        )
    }

    fn from_law(
        law: Law,
        nominal: &NominalModel,
        hosted_name: &'static str,
        settings: &ExpertSettings,
        lanes: usize,
    ) -> Self {
        let mut lane_expert = Self {
            hosted_name,
            law,
            yaw_aware_tilt: settings.yaw_aware_tilt,
            lanes: lanes.clamp(1, W),
            nominal: NominalLanes::default(),
            memory: Memory::default(),
            external_kp: [[0.0; W]; 6],
            external_kd: [[0.0; W]; 6],
            internals: [Internals::default(); W],
        };
        for l in 0..W {
            lane_expert.set_nominal(l, nominal);
        }
        lane_expert
    }

    /// The law's name, as the scalar cascade's errors give it.
    fn controller(&self) -> &'static str {
        match &self.law {
            Law::Smc(_) => "smc",
            Law::Pid(_) => "pid",
            Law::PdSmc(law) => match law.tuner {
                Tuner::External { .. } => "pd-smc-gains",
                Tuner::HardSwitching { .. } => "a-pd-smc",
                Tuner::Fuzzy { .. } => "af-pd-smc",
            },
        }
    }

    /// Lane `l` takes the (validated) nominal model `nm` and forgets its memory.
    fn set_nominal(&mut self, l: usize, nm: &NominalModel) {
        let n = &mut self.nominal;
        let m = nm.mass_kg;
        n.mass_kg[l] = m;
        n.gravity_mps2[l] = nm.gravity_mps2;
        for (i, k) in nm.translational_drag_n_s_per_m.iter().enumerate() {
            n.drag_per_mass[i][l] = k / m;
        }
        [n.thrust_min_n[l], n.thrust_max_n[l]] = nm.thrust_limits_n;
        n.max_tilt_sin[l] = nm.max_tilt_rad.sin();
        n.min_tilt_cosine[l] = nm.min_tilt_cosine;
        n.derivative_filter_secs[l] = nm.derivative_filter_secs;
        if let Law::PdSmc(law) = &self.law {
            // A freshly built gains law starts at the middle gains.
            let (kp, kd) = law.middle_gains();
            for c in 0..6 {
                self.external_kp[c][l] = kp[c];
                self.external_kd[c][l] = kd[c];
            }
        }
        self.reset_lane(l);
    }

    /// The channel law over lanes (the scalar laws' `channel`, lane by lane).
    #[inline(always)]
    #[allow(clippy::inline_always)] // inlined into the target-feature copies of `compute`
    #[allow(clippy::too_many_arguments)]
    fn channel<const N: usize>(
        &self,
        c: Channel,
        e: &[f64; N],
        e_dot: &[f64; N],
        feedforward: &[f64; N],
        dt: &[f64; N],
        integral: &mut [f64; N],
    ) -> ChannelLanes<N> {
        let i = c as usize;
        let mut out = ChannelLanes {
            error: *e,
            error_rate: *e_dot,
            surface: [0.0; N],
            kp: [0.0; N],
            kd: [0.0; N],
            switching: [0.0; N],
            command: [0.0; N],
        };
        match &self.law {
            Law::Smc(law) => {
                let g = law.gains.channel(c);
                for l in 0..N {
                    let s = e[l] + g.lambda_secs * e_dot[l];
                    let switching = g.switching_gain / g.lambda_secs * sat(s / g.boundary_layer);
                    out.surface[l] = s;
                    out.kd[l] = 1.0 / g.lambda_secs;
                    out.switching[l] = switching;
                    out.command[l] = feedforward[l] + e_dot[l] / g.lambda_secs + switching;
                }
            }
            Law::Pid(law) => {
                let g = law.gains[i];
                for l in 0..N {
                    integral[l] =
                        (integral[l] + e[l] * dt[l]).clamp(-g.integral_limit, g.integral_limit);
                    let integral_term = g.ki * integral[l];
                    out.kp[l] = g.kp;
                    out.kd[l] = g.kd;
                    out.switching[l] = integral_term;
                    out.command[l] = feedforward[l] + g.kp * e[l] + integral_term + g.kd * e_dot[l];
                }
            }
            Law::PdSmc(law) => {
                let g = &law.gains[i];
                for l in 0..N {
                    out.surface[l] = e[l] + g.lambda_secs * e_dot[l];
                    out.switching[l] = g.switching_gain * sat(out.surface[l] / g.boundary_layer);
                }
                let s = &out.surface;
                match &law.tuner {
                    Tuner::External { .. } => {
                        out.kp.copy_from_slice(&self.external_kp[i][..N]);
                        out.kd.copy_from_slice(&self.external_kd[i][..N]);
                    }
                    Tuner::HardSwitching { threshold } => {
                        for l in 0..N {
                            out.kp[l] = hard_switch(e[l] * s[l], *threshold, law.kp_levels[i]);
                            out.kd[l] = hard_switch(e_dot[l] * s[l], *threshold, law.kd_levels[i]);
                        }
                    }
                    Tuner::Fuzzy { kp, kd, scaling } => {
                        let (scale, rate_scale) = if c.is_angle() {
                            (scaling.angle_rad, scaling.angle_rate_radps)
                        } else {
                            (scaling.position_m, scaling.position_rate_mps)
                        };
                        let s_n: [f64; N] = std::array::from_fn(|l| s[l] / scale);
                        let e_n: [f64; N] = std::array::from_fn(|l| e[l] / scale);
                        let e_dot_n: [f64; N] = std::array::from_fn(|l| e_dot[l] / rate_scale);
                        out.kp = kp[i].infer_lanes(&s_n, &e_n);
                        out.kd = kd[i].infer_lanes(&s_n, &e_dot_n);
                    }
                }
                for l in 0..N {
                    out.command[l] = out.switching[l] + out.kp[l] * e[l] + out.kd[l] * e_dot[l];
                }
            }
        }
        out
    }

    /// The cascade over `N` lanes (the scalar `Cascade::compute`, lane by lane); nothing is committed.
    #[inline(always)]
    #[allow(clippy::inline_always)] // inlined into its target-feature copies
    #[allow(clippy::similar_names)] // θ and φ, x and y: the cascade's own names
    fn compute<const N: usize>(&self, seen: &Seen<N>) -> Computed<N> {
        let nm = &self.nominal;
        let mut memory = self.memory;
        let (t, y, r) = (&seen.t, &seen.y, &seen.r);
        let dt: [f64; N] = std::array::from_fn(|l| {
            if self.memory.has_previous[l] {
                (t[l] - self.memory.previous_t_secs[l]).max(0.0)
            } else {
                0.0
            }
        });
        let mut integral: [[f64; N]; 6] =
            std::array::from_fn(|c| std::array::from_fn(|l| self.memory.integral[c][l]));
        let error = |k: usize| -> [f64; N] { std::array::from_fn(|l| r[k][l] - y[k][l]) };
        let error_rate =
            |k: usize| -> [f64; N] { std::array::from_fn(|l| r[3 + k][l] - y[6 + k][l]) };

        // 1. Altitude.
        let cz = self.channel(
            Channel::Z,
            &error(2),
            &error_rate(2),
            &r[8],
            &dt,
            &mut integral[2],
        );
        let mut u3 = [0.0; N];
        for l in 0..N {
            let tilt_cos = (y[3][l].cos() * y[4][l].cos()).max(nm.min_tilt_cosine[l]);
            u3[l] = (nm.mass_kg[l]
                * (cz.command[l] + nm.gravity_mps2[l] + nm.drag_per_mass[2][l] * y[8][l])
                / tilt_cos)
                .clamp(nm.thrust_min_n[l], nm.thrust_max_n[l]);
        }
        // 2. Position → tilt commands.
        let cx = self.channel(
            Channel::X,
            &error(0),
            &error_rate(0),
            &r[6],
            &dt,
            &mut integral[0],
        );
        let cy = self.channel(
            Channel::Y,
            &error(1),
            &error_rate(1),
            &r[7],
            &dt,
            &mut integral[1],
        );
        let mut theta_d = [0.0; N];
        let mut phi_d = [0.0; N];
        for l in 0..N {
            let (m, max_sin) = (nm.mass_kg[l], nm.max_tilt_sin[l]);
            let u3_safe = u3[l].max(1e-9);
            let (mut nu_x, mut nu_y) = (
                cx.command[l] + nm.drag_per_mass[0][l] * y[6][l],
                cy.command[l] + nm.drag_per_mass[1][l] * y[7][l],
            );
            if self.yaw_aware_tilt {
                let (sin_psi, cos_psi) = y[5][l].sin_cos();
                (nu_x, nu_y) = (
                    cos_psi * nu_x + sin_psi * nu_y,
                    -sin_psi * nu_x + cos_psi * nu_y,
                );
            }
            theta_d[l] = -(m * nu_x / u3_safe).clamp(-max_sin, max_sin).asin();
            phi_d[l] = (m * nu_y / (u3_safe * theta_d[l].cos()))
                .clamp(-max_sin, max_sin)
                .asin();
        }
        // 3. Filtered derivatives of the tilt commands.
        for l in 0..N {
            if self.memory.has_previous[l] && dt[l] > 0.0 {
                let alpha = dt[l] / (nm.derivative_filter_secs[l] + dt[l]);
                memory.pitch_rate_desired_radps[l] += alpha
                    * ((theta_d[l] - self.memory.previous_pitch_rad[l]) / dt[l]
                        - memory.pitch_rate_desired_radps[l]);
                memory.roll_rate_desired_radps[l] += alpha
                    * ((phi_d[l] - self.memory.previous_roll_rad[l]) / dt[l]
                        - memory.roll_rate_desired_radps[l]);
            }
            memory.has_previous[l] = true;
            memory.previous_t_secs[l] = t[l];
            memory.previous_pitch_rad[l] = theta_d[l];
            memory.previous_roll_rad[l] = phi_d[l];
        }
        // 4. Attitude.
        let zero = [0.0; N];
        let pitch_error: [f64; N] = std::array::from_fn(|l| theta_d[l] - y[3][l]);
        let pitch_rate_error: [f64; N] =
            std::array::from_fn(|l| memory.pitch_rate_desired_radps[l] - y[9][l]);
        let c_theta = self.channel(
            Channel::Pitch,
            &pitch_error,
            &pitch_rate_error,
            &zero,
            &dt,
            &mut integral[3],
        );
        let roll_error: [f64; N] = std::array::from_fn(|l| phi_d[l] - y[4][l]);
        let roll_rate_error: [f64; N] =
            std::array::from_fn(|l| memory.roll_rate_desired_radps[l] - y[10][l]);
        let c_phi = self.channel(
            Channel::Roll,
            &roll_error,
            &roll_rate_error,
            &zero,
            &dt,
            &mut integral[4],
        );
        let yaw_error: [f64; N] = std::array::from_fn(|l| wrap_angle(r[9][l] - y[5][l]));
        let yaw_rate_error: [f64; N] = std::array::from_fn(|l| r[10][l] - y[11][l]);
        let c_psi = self.channel(
            Channel::Yaw,
            &yaw_error,
            &yaw_rate_error,
            &r[11],
            &dt,
            &mut integral[5],
        );
        for c in 0..6 {
            memory.integral[c][..N].copy_from_slice(&integral[c]);
        }
        Computed {
            u: [u3, c_theta.command, c_phi.command, c_psi.command],
            memory,
            channels: [cx, cy, cz, c_theta, c_phi, c_psi],
            pitch_desired_rad: theta_d,
            roll_desired_rad: phi_d,
        }
    }
}

/// The lanes' inputs, gathered component-major; lanes outside `active` (or past `inputs`) read zeros.
fn gather<const N: usize>(inputs: &LaneInputs<'_>, active: &[bool; N]) -> Seen<N> {
    let mut seen = Seen {
        t: [0.0; N],
        y: [[0.0; N]; 12],
        r: [[0.0; N]; 12],
    };
    for l in 0..N {
        if !active[l] {
            continue;
        }
        let (state, r) = (&inputs.states[l], &inputs.references[l]);
        seen.t[l] = inputs.t_secs[l];
        for (k, v) in state.to_array().into_iter().enumerate() {
            seen.y[k][l] = v;
        }
        for (k, v) in reference_components(r).into_iter().enumerate() {
            seen.r[k][l] = v;
        }
    }
    seen
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
fn compute_avx2<const N: usize>(expert: &CascadeLanes, seen: &Seen<N>) -> Computed<N> {
    expert.compute(seen)
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx512f")]
fn compute_avx512<const N: usize>(expert: &CascadeLanes, seen: &Seen<N>) -> Computed<N> {
    expert.compute(seen)
}

impl CascadeLanes {
    /// One control call over `N` lanes (see [`LaneExpert::control`]).
    #[allow(unsafe_code)]
    fn control_n<const N: usize>(
        &mut self,
        simd: SimdLevel,
        inputs: &LaneInputs<'_>,
        out: &mut [quadgym_env_core::Result<PlantInput>],
    ) {
        let controller = self.controller();
        let hosted_name = self.hosted_name;
        let fail = |e: Error| hosted_error(hosted_name, &e);
        let mut active = [false; N];
        for l in 0..N.min(self.lanes).min(inputs.active.len()) {
            if !inputs.active[l] {
                continue;
            }
            let checked = non_finite_input(
                controller,
                inputs.t_secs[l],
                &inputs.states[l],
                &inputs.references[l],
            );
            match checked {
                Some(e) => out[l] = Err(fail(e)),
                None => active[l] = true,
            }
        }
        if !active.iter().any(|a| *a) {
            return;
        }
        let seen = gather(inputs, &active);
        // A level is only ever used where this CPU has it (`SimdLevel::detect`), whoever built `simd`.
        let computed = match simd.min(SimdLevel::detect()) {
            #[cfg(target_arch = "x86_64")]
            // SAFETY: capped at the detected level just above, so the CPU has AVX-512F.
            SimdLevel::Avx512 => unsafe { compute_avx512(self, &seen) },
            #[cfg(target_arch = "x86_64")]
            // SAFETY: capped at the detected level just above, so the CPU has AVX2.
            SimdLevel::Avx2 => unsafe { compute_avx2(self, &seen) },
            SimdLevel::Baseline => self.compute(&seen),
        };
        for l in 0..N {
            if !active[l] {
                continue;
            }
            let u = [
                computed.u[0][l],
                computed.u[1][l],
                computed.u[2][l],
                computed.u[3][l],
            ];
            if let Some(index) = u.iter().position(|v| !v.is_finite()) {
                out[l] = Err(fail(Error::NonFiniteCommand {
                    controller,
                    index: index + 3,
                    value: u[index],
                }));
                continue;
            }
            let m = &computed.memory;
            let memory = &mut self.memory;
            memory.has_previous[l] = m.has_previous[l];
            memory.previous_t_secs[l] = m.previous_t_secs[l];
            memory.previous_pitch_rad[l] = m.previous_pitch_rad[l];
            memory.previous_roll_rad[l] = m.previous_roll_rad[l];
            memory.pitch_rate_desired_radps[l] = m.pitch_rate_desired_radps[l];
            memory.roll_rate_desired_radps[l] = m.roll_rate_desired_radps[l];
            for c in 0..6 {
                memory.integral[c][l] = m.integral[c][l];
            }
            self.internals[l] = Internals {
                channels: std::array::from_fn(|c| computed.channels[c].lane(l)),
                pitch_desired_rad: computed.pitch_desired_rad[l],
                roll_desired_rad: computed.roll_desired_rad[l],
                pitch_rate_desired_radps: m.pitch_rate_desired_radps[l],
                roll_rate_desired_radps: m.roll_rate_desired_radps[l],
            };
            out[l] = Ok(PlantInput {
                thrust_n: u[0],
                angular_accel_radps2: [u[1], u[2], u[3]],
            });
        }
    }
}

impl LaneExpert for CascadeLanes {
    fn name(&self) -> &str {
        self.hosted_name
    }

    fn lanes(&self) -> usize {
        self.lanes
    }

    fn set_lane(&mut self, l: usize, nominal: &QuadrotorParams) -> quadgym_env_core::Result<()> {
        let nm = NominalModel {
            yaw_aware_tilt: self.yaw_aware_tilt,
            ..NominalModel::from_params(nominal)
        };
        nm.validate()
            .map_err(|e| hosted_error(self.hosted_name, &e))?;
        if l < self.lanes {
            self.set_nominal(l, &nm);
        }
        Ok(())
    }

    fn reset_lane(&mut self, l: usize) {
        if l >= W {
            return;
        }
        let m = &mut self.memory;
        m.has_previous[l] = false;
        m.previous_t_secs[l] = 0.0;
        m.previous_pitch_rad[l] = 0.0;
        m.previous_roll_rad[l] = 0.0;
        m.pitch_rate_desired_radps[l] = 0.0;
        m.roll_rate_desired_radps[l] = 0.0;
        for c in 0..6 {
            m.integral[c][l] = 0.0;
        }
        self.internals[l] = Internals::default();
    }

    fn control(
        &mut self,
        simd: SimdLevel,
        inputs: &LaneInputs<'_>,
        out: &mut [quadgym_env_core::Result<PlantInput>],
    ) {
        if self.lanes == 1 {
            self.control_n::<1>(simd, inputs, out);
        } else {
            self.control_n::<W>(simd, inputs, out);
        }
    }

    fn internals(&self, l: usize) -> Internals {
        self.internals.get(l).copied().unwrap_or_default()
    }

    fn clone_box(&self) -> Box<dyn LaneExpert> {
        Box::new(self.clone())
    }

    fn middle_gains(&self) -> Option<([f64; 6], [f64; 6])> {
        match &self.law {
            Law::PdSmc(law) => Some(law.middle_gains()),
            Law::Smc(_) | Law::Pid(_) => None,
        }
    }

    fn set_gains(&mut self, l: usize, kp: [f64; 6], kd: [f64; 6]) -> quadgym_env_core::Result<()> {
        if let Law::PdSmc(law) = &self.law
            && matches!(law.tuner, Tuner::External { .. })
        {
            if l < W {
                for c in 0..6 {
                    self.external_kp[c][l] = kp[c];
                    self.external_kd[c][l] = kd[c];
                }
            }
            return Ok(());
        }
        Err(quadgym_env_core::Error::Expert {
            expert: self.hosted_name.to_string(),
            message: "its gains are not set from outside".into(),
            bad_input: true,
        })
    }
}
