//! Reference trajectories: position, velocity, acceleration, yaw and yaw rate as functions of time.
//!
//! A [`ReferenceConfig`] is what a scenario file holds; [`Reference::new`] turns it into a sampler (drawing the
//! random family's coefficients from a seed).

use std::f64::consts::{FRAC_PI_3, PI};

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

use crate::error::{Error, Result};
use crate::simd::SimdLevel;

/// One sample of a reference trajectory.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct RefSample {
    /// Desired position in the world frame, m.
    pub position_in_world_m: [f64; 3],
    /// Desired velocity, m/s.
    pub velocity_in_world_mps: [f64; 3],
    /// Desired acceleration, m/s².
    pub acceleration_in_world_mps2: [f64; 3],
    /// Desired yaw ψ_d, rad.
    pub yaw_rad: f64,
    /// Desired yaw rate, rad/s.
    pub yaw_rate_radps: f64,
    /// Desired yaw acceleration, rad/s².
    pub yaw_accel_radps2: f64,
}

impl RefSample {
    /// True when every component is finite.
    pub fn is_finite(&self) -> bool {
        self.position_in_world_m
            .iter()
            .chain(&self.velocity_in_world_mps)
            .chain(&self.acceleration_in_world_mps2)
            .chain(&[self.yaw_rad, self.yaw_rate_radps, self.yaw_accel_radps2])
            .all(|v| v.is_finite())
    }
}

/// A waypoint of a minimum-jerk trajectory.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Waypoint {
    /// Time at which the waypoint is reached, s (strictly increasing).
    pub time_secs: f64,
    /// Position, m.
    pub position_in_world_m: [f64; 3],
    /// Yaw, rad.
    #[serde(default)]
    pub yaw_rad: f64,
}

/// Settings of the seeded random smooth family (sums of sinusoids per axis).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct RandomSmoothConfig {
    /// Sinusoids per axis, 1 to [`MAX_HARMONICS`] (16). Default 3.
    pub harmonics: usize,
    /// Largest total amplitude per axis (x, y, z), m; each harmonic gets a random share. Default (1.5, 1.5, 0.5).
    pub max_amplitude_m: [f64; 3],
    /// Frequency range of the harmonics, Hz. Default 0.02 to 0.15.
    pub frequency_range_hz: [f64; 2],
    /// Mean position, m. Default (0, 0, 2).
    pub centre_in_world_m: [f64; 3],
    /// Largest yaw amplitude, rad (one harmonic). Default 0.5.
    pub max_yaw_amplitude_rad: f64,
}

impl Default for RandomSmoothConfig {
    fn default() -> Self {
        Self {
            harmonics: 3,
            max_amplitude_m: [1.5, 1.5, 0.5],
            frequency_range_hz: [0.02, 0.15],
            centre_in_world_m: [0.0, 0.0, 2.0],
            max_yaw_amplitude_rad: 0.5,
        }
    }
}

/// A reference trajectory as written in a scenario.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(tag = "type", rename_all = "kebab-case", deny_unknown_fields)]
pub enum ReferenceConfig {
    /// Hold a point.
    Hover {
        /// Position, m.
        position_in_world_m: [f64; 3],
        /// Yaw, rad.
        #[serde(default)]
        yaw_rad: f64,
    },
    /// The paper's "arc curves" (docs/paper.md §3): x = R sin ωt, y = R (1 − cos ωt), a quintic climb 0 → h over
    /// `climb_secs`, constant yaw.
    PaperArc {
        /// R, m. Default 2.
        radius_m: f64,
        /// ω, rad/s. Default π/30.
        angular_rate_radps: f64,
        /// Final altitude h, m. Default 2.
        climb_height_m: f64,
        /// Duration of the climb, s. Default 5.
        climb_secs: f64,
        /// ψ_d, rad. Default π/3.
        yaw_rad: f64,
    },
    /// A horizontal circle through `start_in_world_m` at t = 0: x = x0 + R sin ωt, y = y0 + R (1 − cos ωt).
    Circle {
        /// Point on the circle at t = 0, m.
        start_in_world_m: [f64; 3],
        /// R, m.
        radius_m: f64,
        /// ω, rad/s.
        angular_rate_radps: f64,
        /// Yaw, rad.
        #[serde(default)]
        yaw_rad: f64,
    },
    /// The circle with a constant climb rate.
    Helix {
        /// Point at t = 0, m.
        start_in_world_m: [f64; 3],
        /// R, m.
        radius_m: f64,
        /// ω, rad/s.
        angular_rate_radps: f64,
        /// ż, m/s.
        climb_rate_mps: f64,
        /// Yaw, rad.
        #[serde(default)]
        yaw_rad: f64,
    },
    /// Lemniscate of Gerono: x = x0 + A sin ωt, y = y0 + (A/2) sin 2ωt.
    Lemniscate {
        /// Centre (the crossing point, reached at t = 0), m.
        start_in_world_m: [f64; 3],
        /// A, m.
        amplitude_m: f64,
        /// ω, rad/s.
        angular_rate_radps: f64,
        /// Yaw, rad.
        #[serde(default)]
        yaw_rad: f64,
    },
    /// Minimum-jerk (quintic, rest-to-rest) segments through waypoints; holds the first before and the last after.
    MinimumJerk {
        /// At least one waypoint, times strictly increasing.
        waypoints: Vec<Waypoint>,
    },
    /// A seeded random smooth trajectory (for training).
    RandomSmooth(RandomSmoothConfig),
}

impl ReferenceConfig {
    /// The paper's arc with docs/paper.md §3 defaults.
    pub fn paper_arc() -> Self {
        Self::PaperArc {
            radius_m: 2.0,
            angular_rate_radps: PI / 30.0,
            climb_height_m: 2.0,
            climb_secs: 5.0,
            yaw_rad: FRAC_PI_3,
        }
    }

    /// Checks the settings.
    ///
    /// # Errors
    /// [`Error::InvalidConfig`] / [`Error::InvalidParameter`] naming the field.
    pub fn validate(&self) -> Result<()> {
        let finite = |name: &str, values: &[f64]| -> Result<()> {
            match values.iter().find(|v| !v.is_finite()) {
                Some(v) => Err(Error::InvalidParameter {
                    field: format!("reference.{name}"),
                    value: *v,
                    reason: "must be finite",
                }),
                None => Ok(()),
            }
        };
        match self {
            Self::Hover {
                position_in_world_m,
                yaw_rad,
            } => {
                finite("position_in_world_m", position_in_world_m)?;
                finite("yaw_rad", &[*yaw_rad])
            }
            Self::PaperArc {
                radius_m,
                angular_rate_radps,
                climb_height_m,
                climb_secs,
                yaw_rad,
            } => {
                finite(
                    "radius_m",
                    &[*radius_m, *angular_rate_radps, *climb_height_m, *yaw_rad],
                )?;
                if !(climb_secs.is_finite() && *climb_secs > 0.0) {
                    return Err(Error::InvalidParameter {
                        field: "reference.climb_secs".into(),
                        value: *climb_secs,
                        reason: "must be finite and > 0",
                    });
                }
                Ok(())
            }
            Self::Circle {
                start_in_world_m,
                radius_m,
                angular_rate_radps,
                yaw_rad,
            }
            | Self::Lemniscate {
                start_in_world_m,
                amplitude_m: radius_m,
                angular_rate_radps,
                yaw_rad,
            } => {
                finite("start_in_world_m", start_in_world_m)?;
                finite("radius_m", &[*radius_m, *angular_rate_radps, *yaw_rad])
            }
            Self::Helix {
                start_in_world_m,
                radius_m,
                angular_rate_radps,
                climb_rate_mps,
                yaw_rad,
            } => {
                finite("start_in_world_m", start_in_world_m)?;
                finite(
                    "radius_m",
                    &[*radius_m, *angular_rate_radps, *climb_rate_mps, *yaw_rad],
                )
            }
            Self::MinimumJerk { waypoints } => {
                if waypoints.is_empty() {
                    return Err(Error::InvalidConfig {
                        field: "reference.waypoints".into(),
                        reason: "needs at least one waypoint".into(),
                    });
                }
                for (i, w) in waypoints.iter().enumerate() {
                    finite(&format!("waypoints[{i}]"), &[w.time_secs, w.yaw_rad])?;
                    finite(
                        &format!("waypoints[{i}].position_in_world_m"),
                        &w.position_in_world_m,
                    )?;
                    if i > 0 && w.time_secs <= waypoints[i - 1].time_secs {
                        return Err(Error::InvalidConfig {
                            field: format!("reference.waypoints[{i}].time_secs"),
                            reason: "waypoint times must strictly increase".into(),
                        });
                    }
                }
                Ok(())
            }
            Self::RandomSmooth(c) => {
                if c.harmonics == 0 || c.harmonics > MAX_HARMONICS {
                    return Err(Error::InvalidConfig {
                        field: "reference.harmonics".into(),
                        reason: format!("{} must be in 1..={MAX_HARMONICS}", c.harmonics),
                    });
                }
                finite("max_amplitude_m", &c.max_amplitude_m)?;
                finite("centre_in_world_m", &c.centre_in_world_m)?;
                finite("max_yaw_amplitude_rad", &[c.max_yaw_amplitude_rad])?;
                let [lo, hi] = c.frequency_range_hz;
                if !(lo.is_finite() && hi.is_finite() && lo > 0.0 && hi >= lo) {
                    return Err(Error::InvalidConfig {
                        field: "reference.frequency_range_hz".into(),
                        reason: format!("needs 0 < low <= high, got [{lo}, {hi}]"),
                    });
                }
                if c.max_amplitude_m.iter().any(|a| *a < 0.0) || c.max_yaw_amplitude_rad < 0.0 {
                    return Err(Error::InvalidConfig {
                        field: "reference.max_amplitude_m".into(),
                        reason: "amplitudes must be >= 0".into(),
                    });
                }
                Ok(())
            }
        }
    }
}

/// One sinusoid `a sin(ω t + φ)`.
#[derive(Clone, Copy, Debug, PartialEq)]
struct Harmonic {
    amplitude: f64,
    angular_rate_radps: f64,
    phase_rad: f64,
}

/// The harmonics of the four channels (x, y, z, yaw) one after another, structure of arrays in SIMD chunks
/// (padding has zero amplitude), with `sin φ` precomputed: one [`crate::math::sin_cos_lanes`] call per chunk
/// samples them all.
#[derive(Clone, Debug, PartialEq)]
struct Harmonics {
    chunks: Vec<HarmonicChunk>,
    /// Harmonics of channel c are the flat indices `starts[c]..starts[c + 1]`.
    starts: [usize; 5],
    /// The position axis (0, 1, 2) of each flat index below `starts[3]`.
    axis: [u8; 3 * MAX_HARMONICS],
}

const CHUNK: usize = 8;

/// Most chunks: three axes of at most [`MAX_HARMONICS`] and one yaw harmonic.
const MAX_CHUNKS: usize = (3 * MAX_HARMONICS + 1).div_ceil(CHUNK);

/// Most harmonics per axis of the random reference.
pub const MAX_HARMONICS: usize = 16;

#[derive(Clone, Copy, Debug, PartialEq)]
struct HarmonicChunk {
    amplitude: [f64; CHUNK],
    angular_rate_radps: [f64; CHUNK],
    phase_rad: [f64; CHUNK],
    sin_phase: [f64; CHUNK],
}

impl Harmonics {
    fn new(channels: [&[Harmonic]; 4]) -> Self {
        let flat: Vec<Harmonic> = channels.iter().flat_map(|c| c.iter().copied()).collect();
        let mut starts = [0; 5];
        for (c, ch) in channels.iter().enumerate() {
            starts[c + 1] = starts[c] + ch.len();
        }
        let chunks = flat
            .chunks(CHUNK)
            .map(|c| {
                let get = |f: &dyn Fn(&Harmonic) -> f64| -> [f64; CHUNK] {
                    std::array::from_fn(|k| c.get(k).map_or(0.0, f))
                };
                HarmonicChunk {
                    amplitude: get(&|h| h.amplitude),
                    angular_rate_radps: get(&|h| h.angular_rate_radps),
                    phase_rad: get(&|h| h.phase_rad),
                    // The same kernel as the samples, so that the reference starts exactly at its centre.
                    sin_phase: get(&|h| crate::math::sin_cos(h.phase_rad).0),
                }
            })
            .collect();
        let axis = std::array::from_fn(|i| u8::from(i >= starts[1]) + u8::from(i >= starts[2]));
        Self {
            chunks,
            starts,
            axis,
        }
    }

    /// The x, y, z offsets at the times `times(k)` for k in 0..out.len(), into `out`: every (time, harmonic)
    /// pair of the three axes is one SIMD lane, so the look-ahead points of an observation take a few chunks.
    /// The sum for each point is [`Self::sample_impl`]'s, term by term, so the bits are the same.
    #[allow(unsafe_code)]
    fn positions(&self, simd: SimdLevel, times: &dyn Fn(usize) -> f64, out: &mut [[f64; 3]]) {
        crate::simd::dispatch!(
            simd,
            self.positions_impl(times, out),
            avx2: self.positions_avx2(times, out),
            avx512: self.positions_avx512(times, out),
        );
    }

    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx512f")]
    fn positions_avx512(&self, times: &dyn Fn(usize) -> f64, out: &mut [[f64; 3]]) {
        self.positions_impl(times, out);
    }

    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2")]
    fn positions_avx2(&self, times: &dyn Fn(usize) -> f64, out: &mut [[f64; 3]]) {
        self.positions_impl(times, out);
    }

    #[inline(always)]
    #[allow(clippy::inline_always)] // inlined into each target-feature copy
    fn positions_impl(&self, times: &dyn Fn(usize) -> f64, out: &mut [[f64; 3]]) {
        // Point by point, a chunk of eight harmonics per vector pass, each added to its axis in flat order:
        // the operations (and so the bits) of any packing of (point, harmonic) pairs into lanes.
        let per_point = self.starts[3];
        for (k, p) in out.iter_mut().enumerate() {
            *p = [0.0; 3];
            let t_k = times(k);
            for (c, h) in self.chunks.iter().enumerate() {
                let first = c * CHUNK;
                if first >= per_point {
                    break;
                }
                let mut arg = [0.0; CHUNK];
                for m in 0..CHUNK {
                    arg[m] = h.angular_rate_radps[m] * t_k + h.phase_rad[m];
                }
                let (sin, _) = crate::math::sin_cos_lanes(&arg);
                for m in 0..CHUNK.min(per_point - first) {
                    p[usize::from(self.axis[first + m])] +=
                        h.amplitude[m] * (sin[m] - h.sin_phase[m]);
                }
            }
        }
    }

    /// [`Self::sample_impl`] compiled for the widest vector extension of this CPU (the same bits at every
    /// level: the same IEEE operations in the same order).
    #[allow(unsafe_code)]
    fn sample(&self, simd: SimdLevel, t: f64) -> [(f64, f64, f64); 4] {
        crate::simd::dispatch!(
            simd,
            self.sample_impl(t),
            avx2: self.sample_avx2(t),
            avx512: self.sample_avx512(t),
        )
    }

    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx512f")]
    fn sample_avx512(&self, t: f64) -> [(f64, f64, f64); 4] {
        self.sample_impl(t)
    }

    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2")]
    fn sample_avx2(&self, t: f64) -> [(f64, f64, f64); 4] {
        self.sample_impl(t)
    }

    /// (position, velocity, acceleration) of each channel at `t`: `Σ a (sin(ωt + φ) − sin φ)` and its
    /// derivatives, so that the trajectory passes through its start at t = 0.
    #[inline(always)]
    #[allow(clippy::inline_always)] // inlined into each target-feature copy
    fn sample_impl(&self, t: f64) -> [(f64, f64, f64); 4] {
        let mut sin = [[0.0; CHUNK]; MAX_CHUNKS];
        let mut cos = [[0.0; CHUNK]; MAX_CHUNKS];
        for (c, h) in self.chunks.iter().enumerate().take(MAX_CHUNKS) {
            let mut arg = [0.0; CHUNK];
            for k in 0..CHUNK {
                arg[k] = h.angular_rate_radps[k] * t + h.phase_rad[k];
            }
            (sin[c], cos[c]) = crate::math::sin_cos_lanes(&arg);
        }
        let mut out = [(0.0, 0.0, 0.0); 4];
        for (channel, (p, v, a)) in out.iter_mut().enumerate() {
            for i in self.starts[channel]..self.starts[channel + 1] {
                let (c, k) = (i / CHUNK, i % CHUNK);
                let h = &self.chunks[c];
                let (amp, w) = (h.amplitude[k], h.angular_rate_radps[k]);
                *p += amp * (sin[c][k] - h.sin_phase[k]);
                *v += amp * w * cos[c][k];
                *a -= amp * w * w * sin[c][k];
            }
        }
        out
    }
}

/// The random family's sampler for `L` envs side by side (structure of arrays: each lane has its own
/// coefficients): every harmonic is one vector pass over the lanes, so a block of envs samples its references
/// together instead of env by env. What the task reads (the position and velocity now, the look-ahead positions)
/// equals [`Reference::sample`] and [`Reference::positions_ahead`] of each lane to the last bit: each lane runs
/// the same IEEE operations in the same order.
#[derive(Clone, Debug, PartialEq)]
pub struct HarmonicLanes<const L: usize> {
    /// Per flat harmonic index (the x, y, z and yaw harmonics one after another): amplitude, ω (rad/s), φ (rad)
    /// and `sin φ`, each over the lanes.
    coefficients: Vec<[[f64; L]; 4]>,
    centre_in_world_m: [[f64; L]; 3],
    /// Harmonics of channel c are the flat indices `starts[c]..starts[c + 1]`.
    starts: [usize; 5],
    /// The lanes whose reference is held here (a lane given another kind of reference is not).
    held: [bool; L],
}

impl<const L: usize> HarmonicLanes<L> {
    /// A sampler for lanes whose references are built from `config`: `None` unless it is the random family.
    #[must_use]
    pub fn for_config(config: &ReferenceConfig) -> Option<Self> {
        let ReferenceConfig::RandomSmooth(c) = config else {
            return None;
        };
        let h = c.harmonics;
        Some(Self {
            coefficients: vec![[[0.0; L]; 4]; 3 * h + 1],
            centre_in_world_m: [[0.0; L]; 3],
            starts: [0, h, 2 * h, 3 * h, 3 * h + 1],
            held: [false; L],
        })
    }

    /// Takes lane `l`'s coefficients from `reference`; a reference of another kind or layout is not held (the
    /// caller samples it itself).
    pub fn set_lane(&mut self, l: usize, reference: &Reference) {
        if l >= L {
            return;
        }
        self.held[l] = false;
        if reference.transit.is_some() {
            return;
        }
        let RefKind::SumOfSines {
            centre_in_world_m,
            harmonics,
        } = &reference.kind
        else {
            return;
        };
        if harmonics.starts != self.starts {
            return;
        }
        for (i, c) in self.coefficients.iter_mut().enumerate() {
            let h = &harmonics.chunks[i / CHUNK];
            let k = i % CHUNK;
            c[0][l] = h.amplitude[k];
            c[1][l] = h.angular_rate_radps[k];
            c[2][l] = h.phase_rad[k];
            c[3][l] = h.sin_phase[k];
        }
        for a in 0..3 {
            self.centre_in_world_m[a][l] = centre_in_world_m[a];
        }
        self.held[l] = true;
    }

    /// Whether lane `l`'s reference is sampled here.
    #[must_use]
    pub fn holds(&self, l: usize) -> bool {
        l < L && self.held[l]
    }

    /// Every lane at its time `t_secs[l]`: the position (world frame, m) and velocity (m/s) into `position` and
    /// `velocity`, the yaw (rad) into `yaw` when given, and the positions at `t + k · lookahead_dt_secs` for
    /// k = 1..=ahead.len() into `ahead` (component-major, as the task reads them). Lanes that are not held get
    /// meaningless values.
    #[inline(always)]
    #[allow(clippy::inline_always)] // inlined into the env step's target-feature copies
    pub fn sample(
        &self,
        t_secs: &[f64; L],
        lookahead_dt_secs: f64,
        position: &mut [[f64; L]; 3],
        velocity: &mut [[f64; L]; 3],
        yaw: Option<&mut [f64; L]>,
        ahead: &mut [[[f64; L]; 3]],
    ) {
        if let Some(yaw) = yaw {
            // As the scalar sampler's yaw channel (channel 3): its terms added to 0 in order, no centre.
            *yaw = self.offsets(3, t_secs);
        }
        let mut p = [[0.0; L]; 3];
        let mut v = [[0.0; L]; 3];
        for axis in 0..3 {
            for [amp, w, phase, sin_phase] in
                &self.coefficients[self.starts[axis]..self.starts[axis + 1]]
            {
                let arg: [f64; L] = std::array::from_fn(|l| w[l] * t_secs[l] + phase[l]);
                let (sin, cos) = crate::math::sin_cos_lanes(&arg);
                for l in 0..L {
                    p[axis][l] += amp[l] * (sin[l] - sin_phase[l]);
                    v[axis][l] += amp[l] * w[l] * cos[l];
                }
            }
            for l in 0..L {
                position[axis][l] = self.centre_in_world_m[axis][l] + p[axis][l];
            }
            velocity[axis] = v[axis];
        }
        for (k, point) in ahead.iter_mut().enumerate() {
            let time: [f64; L] =
                std::array::from_fn(|l| t_secs[l] + (k + 1) as f64 * lookahead_dt_secs);
            for axis in 0..3 {
                let sum = self.offsets(axis, &time);
                for l in 0..L {
                    point[axis][l] = sum[l] + self.centre_in_world_m[axis][l];
                }
            }
        }
    }

    /// Channel `channel`'s `Σ a (sin(ωt + φ) − sin φ)` of every lane at its time `t_secs[l]`, its terms added to
    /// 0 in order (the scalar sampler's operations).
    #[inline(always)]
    #[allow(clippy::inline_always)] // inlined into the env step's target-feature copies
    fn offsets(&self, channel: usize, t_secs: &[f64; L]) -> [f64; L] {
        let mut sum = [0.0; L];
        for [amp, w, phase, sin_phase] in
            &self.coefficients[self.starts[channel]..self.starts[channel + 1]]
        {
            let arg: [f64; L] = std::array::from_fn(|l| w[l] * t_secs[l] + phase[l]);
            let (sin, _) = crate::math::sin_cos_lanes(&arg);
            for l in 0..L {
                sum[l] += amp[l] * (sin[l] - sin_phase[l]);
            }
        }
        sum
    }
}

/// A ready-to-sample reference.
#[derive(Clone, Debug, PartialEq)]
pub struct Reference {
    kind: RefKind,
    /// The vector extension the random family's sampler runs at (the same bits at every level).
    simd: SimdLevel,
    /// A constant shift of every position of a configured reference, m (world frame): a drone's place in a
    /// world's formation ([`Self::shifted`]); `None` for none, so an unshifted reference runs no addition.
    offset_in_world_m: Option<[f64; 3]>,
    /// A drone's way from its start to its place ([`Self::in_transit`]); `None` for none.
    transit: Option<Transit>,
    /// Whether [`Self::shifted`] or [`Self::in_transit`] moved this reference off its config.
    moved: bool,
}

/// The gap between a drone's start and its place that its reference closes over `duration_secs`.
#[derive(Clone, Copy, Debug, PartialEq)]
struct Transit {
    from_in_world_m: [f64; 3],
    duration_secs: f64,
}

impl Transit {
    /// (position, velocity, acceleration) shifts at `t`: the gap times 1 − s, −s′ / T and −s″ / T² of the quintic
    /// rest-to-rest blend s(t / T).
    #[inline]
    fn at(&self, t: f64) -> ([f64; 3], [f64; 3], [f64; 3]) {
        let big_t = self.duration_secs;
        let (q, dq, ddq) = quintic(t / big_t);
        let g = self.from_in_world_m;
        (
            g.map(|v| v * (1.0 - q)),
            g.map(|v| -v * dq / big_t),
            g.map(|v| -v * ddq / (big_t * big_t)),
        )
    }
}

#[derive(Clone, Debug, PartialEq)]
enum RefKind {
    Config(ReferenceConfig),
    SumOfSines {
        centre_in_world_m: [f64; 3],
        harmonics: Harmonics,
    },
}

impl Reference {
    /// Builds a sampler; the random family draws its coefficients from `seed`.
    ///
    /// # Errors
    /// The first invalid setting.
    pub fn new(config: &ReferenceConfig, seed: u64) -> Result<Self> {
        config.validate()?;
        let kind = match config {
            ReferenceConfig::RandomSmooth(c) => {
                let mut rng = ChaCha8Rng::seed_from_u64(seed);
                let [lo, hi] = c.frequency_range_hz;
                let mut draw = |max_amp: f64, n: usize| -> Vec<Harmonic> {
                    let shares: Vec<f64> = (0..n).map(|_| rng.random::<f64>()).collect();
                    let total: f64 = shares.iter().sum::<f64>().max(1e-12);
                    shares
                        .iter()
                        .map(|s| Harmonic {
                            amplitude: max_amp * s / total,
                            angular_rate_radps: 2.0 * PI * (lo + (hi - lo) * rng.random::<f64>()),
                            phase_rad: 2.0 * PI * rng.random::<f64>(),
                        })
                        .collect()
                };
                let axes = [
                    draw(c.max_amplitude_m[0], c.harmonics),
                    draw(c.max_amplitude_m[1], c.harmonics),
                    draw(c.max_amplitude_m[2], c.harmonics),
                ];
                let yaw = draw(c.max_yaw_amplitude_rad, 1);
                RefKind::SumOfSines {
                    centre_in_world_m: c.centre_in_world_m,
                    harmonics: Harmonics::new([&axes[0], &axes[1], &axes[2], &yaw]),
                }
            }
            other => RefKind::Config(other.clone()),
        };
        Ok(Self {
            kind,
            simd: SimdLevel::detect(),
            offset_in_world_m: None,
            transit: None,
            moved: false,
        })
    }

    /// This reference starting `from_in_world_m` (m, world frame) away from itself and closing the gap over
    /// `duration_secs` on the quintic rest-to-rest blend s(τ) = 10τ³ − 15τ⁴ + 6τ⁵, τ = t / T: every position
    /// sample and look-ahead point gains `from · (1 − s)`, the velocity `−from · s′ / T` and the acceleration
    /// `−from · s″ / T²`; from T on it is the reference itself. A drone of a world with a start offset flies this
    /// way from its start to its place (`transit_secs`). A zero gap or a duration that is not positive changes
    /// nothing, to the bit.
    #[must_use]
    pub fn in_transit(mut self, from_in_world_m: [f64; 3], duration_secs: f64) -> Self {
        if from_in_world_m.iter().all(|v| *v == 0.0)
            || duration_secs.is_nan()
            || duration_secs <= 0.0
        {
            return self;
        }
        self.transit = Some(Transit {
            from_in_world_m,
            duration_secs,
        });
        self.moved = true;
        self
    }

    /// Whether this reference moves over time off its config's own motion ([`Self::in_transit`]): such a
    /// reference is sampled lane by lane, never from a shared hover point or the random family's lane sampler.
    #[must_use]
    pub fn has_transit(&self) -> bool {
        self.transit.is_some()
    }

    /// Whether [`Self::shifted`] or [`Self::in_transit`] moved this reference off its config.
    #[must_use]
    pub fn is_moved(&self) -> bool {
        self.moved
    }

    /// This reference moved by `offset_in_world_m` (m, world frame): every position sample and look-ahead point
    /// gains the offset; velocities, accelerations and yaw are unchanged. A zero offset changes nothing, to the
    /// bit. The random family moves its centre, so the lane sampler reads the moved reference too.
    #[must_use]
    pub fn shifted(mut self, offset_in_world_m: [f64; 3]) -> Self {
        if offset_in_world_m.iter().all(|v| *v == 0.0) {
            return self;
        }
        self.moved = true;
        match &mut self.kind {
            RefKind::SumOfSines {
                centre_in_world_m, ..
            } => {
                for a in 0..3 {
                    centre_in_world_m[a] += offset_in_world_m[a];
                }
            }
            RefKind::Config(_) => self.offset_in_world_m = Some(offset_in_world_m),
        }
        self
    }

    /// This sampler at the env's vector level `simd` (capped at what this CPU has), instead of the widest this
    /// CPU offers: the env's `BatchConfig::max_simd` then holds for its references too.
    #[must_use]
    pub fn with_simd(mut self, simd: SimdLevel) -> Self {
        self.simd = simd.min(SimdLevel::detect());
        self
    }

    /// The positions at `t0_secs + k · dt_secs` for k = 1..=out.len(), into `out`, world frame, m: the same
    /// values as [`Self::sample`] at those times, computed together.
    pub fn positions_ahead(&self, t0_secs: f64, dt_secs: f64, out: &mut [[f64; 3]]) {
        let time = |k: usize| t0_secs + (k + 1) as f64 * dt_secs;
        match &self.kind {
            RefKind::SumOfSines {
                centre_in_world_m,
                harmonics,
            } => {
                harmonics.positions(self.simd, &time, out);
                for p in out.iter_mut() {
                    for a in 0..3 {
                        p[a] += centre_in_world_m[a];
                    }
                }
            }
            RefKind::Config(c) => {
                for (k, p) in out.iter_mut().enumerate() {
                    *p = sample_config(c, time(k)).position_in_world_m;
                    if let Some(o) = self.offset_in_world_m {
                        for a in 0..3 {
                            p[a] += o[a];
                        }
                    }
                }
            }
        }
        if let Some(transit) = &self.transit {
            for (k, p) in out.iter_mut().enumerate() {
                let (shift, _, _) = transit.at(time(k));
                for a in 0..3 {
                    p[a] += shift[a];
                }
            }
        }
    }

    /// The reference at `t_secs`.
    #[inline]
    pub fn sample(&self, t: f64) -> RefSample {
        let mut r = self.sample_unmoving(t);
        if let Some(transit) = &self.transit {
            let (p, v, acc) = transit.at(t);
            for a in 0..3 {
                r.position_in_world_m[a] += p[a];
                r.velocity_in_world_mps[a] += v[a];
                r.acceleration_in_world_mps2[a] += acc[a];
            }
        }
        r
    }

    /// The reference at `t_secs` without its transit.
    #[inline]
    fn sample_unmoving(&self, t: f64) -> RefSample {
        match &self.kind {
            RefKind::SumOfSines {
                centre_in_world_m,
                harmonics,
            } => {
                let mut r = RefSample::default();
                let channels = harmonics.sample(self.simd, t);
                for a in 0..3 {
                    let (p, v, acc) = channels[a];
                    r.position_in_world_m[a] = centre_in_world_m[a] + p;
                    r.velocity_in_world_mps[a] = v;
                    r.acceleration_in_world_mps2[a] = acc;
                }
                (r.yaw_rad, r.yaw_rate_radps, r.yaw_accel_radps2) = channels[3];
                r
            }
            RefKind::Config(c) => {
                let mut r = sample_config(c, t);
                if let Some(o) = self.offset_in_world_m {
                    for a in 0..3 {
                        r.position_in_world_m[a] += o[a];
                    }
                }
                r
            }
        }
    }
}

/// Quintic rest-to-rest blend: (s, ds/dτ, d²s/dτ²) at τ ∈ [0, 1].
fn quintic(tau: f64) -> (f64, f64, f64) {
    let t = tau.clamp(0.0, 1.0);
    let (t2, t3) = (t * t, t * t * t);
    (
        10.0 * t3 - 15.0 * t3 * t + 6.0 * t3 * t2,
        30.0 * t2 - 60.0 * t3 + 30.0 * t3 * t,
        60.0 * t - 180.0 * t2 + 120.0 * t3,
    )
}

fn sample_config(c: &ReferenceConfig, t: f64) -> RefSample {
    let mut r = RefSample::default();
    match c {
        ReferenceConfig::Hover {
            position_in_world_m,
            yaw_rad,
        } => {
            r.position_in_world_m = *position_in_world_m;
            r.yaw_rad = *yaw_rad;
        }
        ReferenceConfig::PaperArc {
            radius_m,
            angular_rate_radps: w,
            climb_height_m,
            climb_secs,
            yaw_rad,
        } => {
            let (s, co) = (w * t).sin_cos();
            r.position_in_world_m[0] = radius_m * s;
            r.position_in_world_m[1] = radius_m * (1.0 - co);
            r.velocity_in_world_mps[0] = radius_m * w * co;
            r.velocity_in_world_mps[1] = radius_m * w * s;
            r.acceleration_in_world_mps2[0] = -radius_m * w * w * s;
            r.acceleration_in_world_mps2[1] = radius_m * w * w * co;
            if t < *climb_secs {
                let (q, dq, ddq) = quintic(t / climb_secs);
                r.position_in_world_m[2] = climb_height_m * q;
                r.velocity_in_world_mps[2] = climb_height_m * dq / climb_secs;
                r.acceleration_in_world_mps2[2] = climb_height_m * ddq / (climb_secs * climb_secs);
            } else {
                r.position_in_world_m[2] = *climb_height_m;
            }
            r.yaw_rad = *yaw_rad;
        }
        ReferenceConfig::Circle {
            start_in_world_m,
            radius_m,
            angular_rate_radps,
            yaw_rad,
        } => circle(
            &mut r,
            *start_in_world_m,
            *radius_m,
            *angular_rate_radps,
            0.0,
            *yaw_rad,
            t,
        ),
        ReferenceConfig::Helix {
            start_in_world_m,
            radius_m,
            angular_rate_radps,
            climb_rate_mps,
            yaw_rad,
        } => circle(
            &mut r,
            *start_in_world_m,
            *radius_m,
            *angular_rate_radps,
            *climb_rate_mps,
            *yaw_rad,
            t,
        ),
        ReferenceConfig::Lemniscate {
            start_in_world_m: p0,
            amplitude_m: a,
            angular_rate_radps: w,
            yaw_rad,
        } => {
            let (s, c) = (w * t).sin_cos();
            let (s2, c2) = (2.0 * w * t).sin_cos();
            r.position_in_world_m = [p0[0] + a * s, p0[1] + 0.5 * a * s2, p0[2]];
            r.velocity_in_world_mps = [a * w * c, a * w * c2, 0.0];
            r.acceleration_in_world_mps2 = [-a * w * w * s, -2.0 * a * w * w * s2, 0.0];
            r.yaw_rad = *yaw_rad;
        }
        ReferenceConfig::MinimumJerk { waypoints } => minimum_jerk(&mut r, waypoints, t),
        ReferenceConfig::RandomSmooth(_) => {}
    }
    r
}

fn circle(r: &mut RefSample, p0: [f64; 3], radius: f64, w: f64, climb: f64, yaw: f64, t: f64) {
    let (s, c) = (w * t).sin_cos();
    r.position_in_world_m = [
        p0[0] + radius * s,
        p0[1] + radius * (1.0 - c),
        p0[2] + climb * t,
    ];
    r.velocity_in_world_mps = [radius * w * c, radius * w * s, climb];
    r.acceleration_in_world_mps2 = [-radius * w * w * s, radius * w * w * c, 0.0];
    r.yaw_rad = yaw;
}

fn minimum_jerk(r: &mut RefSample, waypoints: &[Waypoint], t: f64) {
    let Some(first) = waypoints.first() else {
        return;
    };
    let seg = waypoints
        .windows(2)
        .find(|w| t < w[1].time_secs && t >= w[0].time_secs);
    if let Some([a, b]) = seg {
        {
            let span = b.time_secs - a.time_secs;
            let (q, dq, ddq) = quintic((t - a.time_secs) / span);
            for i in 0..3 {
                let d = b.position_in_world_m[i] - a.position_in_world_m[i];
                r.position_in_world_m[i] = a.position_in_world_m[i] + d * q;
                r.velocity_in_world_mps[i] = d * dq / span;
                r.acceleration_in_world_mps2[i] = d * ddq / (span * span);
            }
            let dy = b.yaw_rad - a.yaw_rad;
            r.yaw_rad = a.yaw_rad + dy * q;
            r.yaw_rate_radps = dy * dq / span;
            r.yaw_accel_radps2 = dy * ddq / (span * span);
        }
    } else {
        let hold = if t < first.time_secs {
            first
        } else {
            waypoints.last().unwrap_or(first)
        };
        r.position_in_world_m = hold.position_in_world_m;
        r.yaw_rad = hold.yaw_rad;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn check_derivatives(reference: &Reference, t_end: f64) {
        let h = 1e-5;
        let mut t = 0.1;
        while t < t_end {
            let (a, b, c) = (
                reference.sample(t - h),
                reference.sample(t),
                reference.sample(t + h),
            );
            for i in 0..3 {
                let v = (c.position_in_world_m[i] - a.position_in_world_m[i]) / (2.0 * h);
                let acc = (c.velocity_in_world_mps[i] - a.velocity_in_world_mps[i]) / (2.0 * h);
                assert!(
                    (v - b.velocity_in_world_mps[i]).abs() < 1e-5,
                    "vel {i} at {t}"
                );
                assert!(
                    (acc - b.acceleration_in_world_mps2[i]).abs() < 1e-4,
                    "acc {i} at {t}"
                );
            }
            let yr = (c.yaw_rad - a.yaw_rad) / (2.0 * h);
            assert!((yr - b.yaw_rate_radps).abs() < 1e-5);
            t += 0.37;
        }
    }

    #[test]
    fn every_reference_is_differentiated_consistently() {
        let configs = [
            ReferenceConfig::paper_arc(),
            ReferenceConfig::Circle {
                start_in_world_m: [0.0, 0.0, 1.0],
                radius_m: 1.0,
                angular_rate_radps: 0.5,
                yaw_rad: 0.0,
            },
            ReferenceConfig::Helix {
                start_in_world_m: [0.0, 0.0, 1.0],
                radius_m: 1.0,
                angular_rate_radps: 0.5,
                climb_rate_mps: 0.1,
                yaw_rad: 0.0,
            },
            ReferenceConfig::Lemniscate {
                start_in_world_m: [0.0, 0.0, 1.0],
                amplitude_m: 1.0,
                angular_rate_radps: 0.4,
                yaw_rad: 0.0,
            },
            ReferenceConfig::MinimumJerk {
                waypoints: vec![
                    Waypoint {
                        time_secs: 0.0,
                        position_in_world_m: [0.0; 3],
                        yaw_rad: 0.0,
                    },
                    Waypoint {
                        time_secs: 4.0,
                        position_in_world_m: [1.0, 2.0, 3.0],
                        yaw_rad: 1.0,
                    },
                ],
            },
            ReferenceConfig::RandomSmooth(RandomSmoothConfig::default()),
        ];
        for c in &configs {
            check_derivatives(&Reference::new(c, 7).unwrap(), 10.0);
            // On its way from a drone's start: the transit's derivatives join the reference's own.
            let moving = Reference::new(c, 7)
                .unwrap()
                .shifted([0.5, 0.0, 0.0])
                .in_transit([1.0, -2.0, 0.5], 3.0);
            check_derivatives(&moving, 10.0);
        }
    }

    #[test]
    fn a_reference_in_transit_starts_at_the_start_and_ends_at_its_place() {
        let hover = ReferenceConfig::Hover {
            position_in_world_m: [0.0, 0.0, 2.0],
            yaw_rad: 0.0,
        };
        let place = Reference::new(&hover, 0).unwrap().shifted([1.0, 0.0, 0.0]);
        let moving = place.clone().in_transit([-2.0, 0.0, 0.0], 4.0);
        assert!(moving.has_transit() && moving.is_moved() && !place.has_transit());
        let at = |t: f64| moving.sample(t);
        assert_eq!(at(0.0).position_in_world_m, [-1.0, 0.0, 2.0]);
        assert_eq!(at(0.0).velocity_in_world_mps, [0.0; 3]);
        // Half-way in time is half-way in space (the blend is symmetric), fastest there: 1.875 · gap / T.
        assert!((at(2.0).position_in_world_m[0]).abs() < 1e-12);
        assert!((at(2.0).velocity_in_world_mps[0] - 1.875 * 2.0 / 4.0).abs() < 1e-12);
        for t in [4.0, 7.5] {
            assert_eq!(
                at(t),
                place.sample(t),
                "at {t} s it is at its place, at rest"
            );
        }
        // No gap, or no time: nothing changes, to the bit.
        assert_eq!(place.clone().in_transit([0.0; 3], 4.0), place);
        assert_eq!(place.clone().in_transit([1.0, 0.0, 0.0], 0.0), place);
    }

    #[test]
    fn paper_arc_starts_at_the_origin_and_climbs_to_two_metres() {
        let r = Reference::new(&ReferenceConfig::paper_arc(), 0).unwrap();
        assert_eq!(r.sample(0.0).position_in_world_m, [0.0; 3]);
        assert!((r.sample(5.0).position_in_world_m[2] - 2.0).abs() < 1e-12);
        assert!((r.sample(30.0).position_in_world_m[1] - 4.0).abs() < 1e-12);
        assert!((r.sample(1.0).yaw_rad - FRAC_PI_3).abs() < 1e-15);
    }

    #[test]
    #[allow(unsafe_code)]
    fn the_random_family_gives_the_same_bits_at_every_simd_level() {
        let c = ReferenceConfig::RandomSmooth(RandomSmoothConfig {
            harmonics: MAX_HARMONICS,
            ..RandomSmoothConfig::default()
        });
        let RefKind::SumOfSines { harmonics, .. } = Reference::new(&c, 3).unwrap().kind else {
            panic!("the random family is a sum of sines");
        };
        for level in crate::simd::SimdLevel::available() {
            for k in 0..2000 {
                let t = f64::from(k) * 0.0137;
                let baseline = harmonics.sample_impl(t);
                let at_level = crate::simd::dispatch!(
                    level,
                    harmonics.sample_impl(t),
                    avx2: harmonics.sample_avx2(t),
                    avx512: harmonics.sample_avx512(t),
                );
                assert_eq!(baseline, at_level, "{level:?} at t = {t}");
                let times = |k: usize| t + (k + 1) as f64 * 0.1;
                let (mut base_points, mut level_points) = ([[0.0; 3]; 3], [[0.0; 3]; 3]);
                harmonics.positions_impl(&times, &mut base_points);
                crate::simd::dispatch!(
                    level,
                    harmonics.positions_impl(&times, &mut level_points),
                    avx2: harmonics.positions_avx2(&times, &mut level_points),
                    avx512: harmonics.positions_avx512(&times, &mut level_points),
                );
                assert_eq!(base_points, level_points, "{level:?} look-ahead at t = {t}");
            }
        }
    }

    #[test]
    fn positions_ahead_are_the_samples_bit_for_bit() {
        let mut c = RandomSmoothConfig::default();
        for harmonics in [1, 3, 16] {
            c.harmonics = harmonics;
            for config in [
                ReferenceConfig::RandomSmooth(c),
                ReferenceConfig::paper_arc(),
            ] {
                let plain = Reference::new(&config, 9).unwrap();
                let moving = plain.clone().in_transit([0.3, 0.0, -0.2], 4.0);
                for r in [plain, moving] {
                    let mut out = vec![[0.0; 3]; 7];
                    r.positions_ahead(3.7, 0.1, &mut out);
                    for (k, p) in out.iter().enumerate() {
                        let t = 3.7 + (k + 1) as f64 * 0.1;
                        assert_eq!(*p, r.sample(t).position_in_world_m, "{config:?}, point {k}");
                    }
                }
            }
        }
    }

    #[test]
    fn the_lane_sampler_gives_each_lane_the_scalar_bits() {
        for harmonics in [1, 3, MAX_HARMONICS] {
            let config = ReferenceConfig::RandomSmooth(RandomSmoothConfig {
                harmonics,
                centre_in_world_m: [0.5, -1.25, 2.0],
                ..RandomSmoothConfig::default()
            });
            let mut lanes = HarmonicLanes::<8>::for_config(&config).unwrap();
            let references: Vec<Reference> = (0..8)
                .map(|l| Reference::new(&config, 100 + l).unwrap())
                .collect();
            for (l, r) in references.iter().enumerate() {
                lanes.set_lane(l, r);
            }
            // A reference of another kind, or of another layout, is not held.
            lanes.set_lane(
                5,
                &Reference::new(&ReferenceConfig::paper_arc(), 0).unwrap(),
            );
            let other = ReferenceConfig::RandomSmooth(RandomSmoothConfig {
                harmonics: harmonics % MAX_HARMONICS + 1,
                ..RandomSmoothConfig::default()
            });
            lanes.set_lane(6, &Reference::new(&other, 0).unwrap());
            assert!(!lanes.holds(5) && !lanes.holds(6) && lanes.holds(7) && !lanes.holds(8));
            for k in 0..400 {
                // Every lane at its own time, as after autoresets; some far out, where the fallback runs.
                let t: [f64; 8] = std::array::from_fn(|l| {
                    let t = f64::from(k) * 0.0137 + 3.1 * l as f64;
                    if k % 97 == 0 && l == 3 { t * 1e5 } else { t }
                });
                let (mut position, mut velocity) = ([[0.0; 8]; 3], [[0.0; 8]; 3]);
                let mut ahead = vec![[[0.0; 8]; 3]; 4];
                let mut yaw = [0.0; 8];
                lanes.sample(
                    &t,
                    0.1,
                    &mut position,
                    &mut velocity,
                    Some(&mut yaw),
                    &mut ahead,
                );
                for (l, r) in references.iter().enumerate() {
                    if !lanes.holds(l) {
                        continue;
                    }
                    let now = r.sample(t[l]);
                    let mut points = vec![[0.0; 3]; 4];
                    r.positions_ahead(t[l], 0.1, &mut points);
                    assert_eq!(yaw[l].to_bits(), now.yaw_rad.to_bits(), "yaw of lane {l}");
                    for a in 0..3 {
                        assert_eq!(
                            position[a][l].to_bits(),
                            now.position_in_world_m[a].to_bits()
                        );
                        assert_eq!(
                            velocity[a][l].to_bits(),
                            now.velocity_in_world_mps[a].to_bits()
                        );
                        for (p, q) in ahead.iter().zip(&points) {
                            assert_eq!(
                                p[a][l].to_bits(),
                                q[a].to_bits(),
                                "lane {l} at t = {}",
                                t[l]
                            );
                        }
                    }
                }
            }
        }
        assert!(HarmonicLanes::<8>::for_config(&ReferenceConfig::paper_arc()).is_none());
    }

    #[test]
    fn random_family_is_seeded() {
        let c = ReferenceConfig::RandomSmooth(RandomSmoothConfig::default());
        let a = Reference::new(&c, 1).unwrap().sample(3.0);
        let b = Reference::new(&c, 1).unwrap().sample(3.0);
        let d = Reference::new(&c, 2).unwrap().sample(3.0);
        assert_eq!(a, b);
        assert_ne!(a, d);
        assert_eq!(
            Reference::new(&c, 5)
                .unwrap()
                .sample(0.0)
                .position_in_world_m,
            [0.0, 0.0, 2.0]
        );
    }

    #[test]
    fn bad_waypoints_are_named() {
        let c = ReferenceConfig::MinimumJerk {
            waypoints: vec![
                Waypoint {
                    time_secs: 1.0,
                    position_in_world_m: [0.0; 3],
                    yaw_rad: 0.0,
                },
                Waypoint {
                    time_secs: 1.0,
                    position_in_world_m: [0.0; 3],
                    yaw_rad: 0.0,
                },
            ],
        };
        let err = Reference::new(&c, 0).unwrap_err();
        assert!(
            matches!(err, Error::InvalidConfig { ref field, .. } if field == "reference.waypoints[1].time_secs")
        );
    }
}
