//! Batched, multithreaded, deterministic stepping of many independent environments.
//!
//! **Layout.** Reduced-model envs are stored in blocks of [`LANES`] (array of structures of arrays): each block
//! holds its eight states component-major, so the RK4 stages run over eight lanes at once and vectorise
//! (the sin/cos are the branch-free kernels of [`crate::math`]; AVX2 / AVX-512 copies are picked at run time).
//! Full-model envs are stored as plain states. Everything is allocated once, in [`BatchSimulator::new`].
//!
//! **Threads.** Items are split into one fixed, contiguous partition per thread and stepped by
//! [`crate::workers::Workers`] (spin-then-park workers; the caller steps partition 0). With one thread nothing
//! is spawned.
//!
//! **Determinism.** Every env has its own wind (seeded `seed + i`) and parameters; a block only ever holds its
//! own envs, and the lane arithmetic is the very code the scalar [`crate::Simulator`] runs with one lane. So env
//! i's trajectory is bit-identical to a scalar simulator seeded `seed + i`, whatever N or the thread count.

use crate::error::{Error, Result, check_finite};
use crate::integrator::Integrator;
use crate::model::reduced::{LaneDrive, LaneScratch, rk_step_lanes};
use crate::model::{ModelConfig, RotorPlant};
use crate::params::QuadrotorParams;
use crate::scenario::Scenario;
use crate::simd::SimdLevel;
use crate::state::{PlantInput, STATE_DIM, State};
use crate::wind::Wind;
use crate::workers::{Workers, resolve_threads};

/// Environments per SIMD block.
pub const LANES: usize = 8;

/// Fewest envs per thread of the physics-only [`BatchSimulator`], whose step per env is about ten times cheaper
/// (four SIMD blocks of [`LANES`] envs for the reduced model).
pub const MIN_PHYSICS_ENVS_PER_THREAD: usize = 32;

/// Thread and vector settings of a batch.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct BatchConfig {
    /// Threads taking part in a step, the caller's included; `None` follows [`resolve_threads`]; `Some(1)` steps
    /// on the calling thread and spawns nothing. Default `None`.
    pub threads: Option<usize>,
    /// The widest vector extension to use, for tests and comparisons across CPUs; `None` (default) uses the
    /// widest the CPU has. A level the CPU lacks is never used. Every level gives the same bits.
    pub max_simd: Option<SimdLevel>,
}

#[derive(Clone, Debug)]
struct ReducedBlock {
    y: [[f64; LANES]; STATE_DIM],
    scratch: LaneScratch<LANES>,
    drive: LaneDrive<LANES>,
    winds: Vec<Wind>,
    forces: [[f64; 3]; LANES],
}

#[derive(Clone, Debug)]
struct FullEnv {
    model: RotorPlant,
    state: State,
    wind: Wind,
    force: [f64; 3],
}

/// Shared, read-only data of one batch step.
#[derive(Debug)]
struct BatchJob {
    inputs: Vec<PlantInput>,
    t_secs: f64,
    dt_secs: f64,
    integrator: Integrator,
    simd: SimdLevel,
}

#[derive(Debug)]
enum Storage {
    Reduced(Workers<ReducedBlock, BatchJob>),
    Full(Workers<FullEnv, BatchJob>),
}

fn reduced_block_step(job: &BatchJob, b: usize, block: &mut ReducedBlock) {
    step_block_dispatch(
        job.simd,
        block,
        &job.inputs[b * LANES..],
        job.integrator,
        job.t_secs,
        job.dt_secs,
    );
}

fn full_env_step(job: &BatchJob, i: usize, env: &mut FullEnv) {
    let force = env.wind.sample(job.t_secs, job.dt_secs);
    let cmd = env
        .model
        .rotors()
        .rotor_command_from_virtual(&env.state, &job.inputs[i]);
    env.state = env
        .model
        .step(job.integrator, &env.state, cmd, force, job.dt_secs);
    env.force = force;
}

/// N environments stepped together.
#[derive(Debug)]
pub struct BatchSimulator {
    storage: Storage,
    simd: SimdLevel,
    num_envs: usize,
    physics_dt_secs: f64,
    physics_step: u64,
}

impl BatchSimulator {
    /// `num_envs` copies of `scenario`; env i's wind is seeded `seed + i`.
    ///
    /// # Errors
    /// Scenario validation errors, [`Error::ThreadPool`].
    pub fn new(
        scenario: &Scenario,
        num_envs: usize,
        seed: u64,
        config: BatchConfig,
    ) -> Result<Self> {
        let params = vec![scenario.params.clone(); num_envs];
        Self::with_params(scenario, &params, seed, config)
    }

    /// Like [`Self::new`] with per-env parameters (domain randomisation); `params.len()` is the batch size.
    ///
    /// # Errors
    /// Scenario or parameter validation errors (naming the env), [`Error::ThreadPool`].
    pub fn with_params(
        scenario: &Scenario,
        params: &[QuadrotorParams],
        seed: u64,
        config: BatchConfig,
    ) -> Result<Self> {
        scenario.validate()?;
        for (i, p) in params.iter().enumerate() {
            p.validate().map_err(|e| match e {
                Error::InvalidParameter {
                    field,
                    value,
                    reason,
                } => Error::InvalidParameter {
                    field: format!("env[{i}].{field}"),
                    value,
                    reason,
                },
                other => other,
            })?;
        }
        let num_envs = params.len();
        let winds = (0..num_envs)
            .map(|i| Wind::new(&scenario.wind, seed.wrapping_add(i as u64)))
            .collect::<Result<Vec<_>>>()?;
        let threads = resolve_threads(config.threads, num_envs, MIN_PHYSICS_ENVS_PER_THREAD)?;
        let widest = SimdLevel::detect();
        let simd = config.max_simd.map_or(widest, |cap| cap.min(widest));
        let job = BatchJob {
            inputs: vec![PlantInput::default(); num_envs],
            t_secs: 0.0,
            dt_secs: scenario.physics_dt_secs,
            integrator: scenario.integrator,
            simd,
        };
        let storage = match scenario.model {
            ModelConfig::Reduced => {
                let num_blocks = num_envs.div_ceil(LANES);
                let mut blocks = Vec::with_capacity(num_blocks);
                let mut winds = winds.into_iter();
                let s0 = scenario.initial_state.to_array();
                for b in 0..num_blocks {
                    let mut y = [[0.0; LANES]; STATE_DIM];
                    let mut drive = LaneDrive::<LANES>::default();
                    for l in 0..LANES {
                        // Padding lanes copy the last env's parameters so they stay finite; they are never read.
                        let env = (b * LANES + l).min(num_envs - 1);
                        drive.set_params(l, &params[env]);
                        for i in 0..STATE_DIM {
                            y[i][l] = s0[i];
                        }
                    }
                    let active = LANES.min(num_envs - b * LANES);
                    blocks.push(ReducedBlock {
                        y,
                        scratch: LaneScratch::default(),
                        drive,
                        winds: winds.by_ref().take(active).collect(),
                        forces: [[0.0; 3]; LANES],
                    });
                }
                Storage::Reduced(Workers::new(blocks, threads, job, reduced_block_step)?)
            }
            rotors @ (ModelConfig::Full { .. } | ModelConfig::RigidBody { .. }) => {
                let tau = rotors.motor_time_constant_secs().unwrap_or(0.0);
                let envs = params
                    .iter()
                    .zip(winds)
                    .filter_map(|(p, wind)| {
                        Some(FullEnv {
                            model: RotorPlant::of(&rotors, p.clone(), tau)?,
                            state: scenario.initial_state,
                            wind,
                            force: [0.0; 3],
                        })
                    })
                    .collect();
                Storage::Full(Workers::new(envs, threads, job, full_env_step)?)
            }
        };
        Ok(Self {
            storage,
            simd,
            num_envs,
            physics_dt_secs: scenario.physics_dt_secs,
            physics_step: 0,
        })
    }

    /// Number of environments.
    pub fn num_envs(&self) -> usize {
        self.num_envs
    }

    /// The vector extension the block step runs with.
    pub fn simd_level(&self) -> SimdLevel {
        self.simd
    }

    /// Threads taking part in a step (1 when stepping on the caller's thread only). Small batches use fewer
    /// threads than requested ([`resolve_threads`] with [`MIN_PHYSICS_ENVS_PER_THREAD`]).
    pub fn threads(&self) -> usize {
        match &self.storage {
            Storage::Reduced(w) => w.threads(),
            Storage::Full(w) => w.threads(),
        }
    }

    /// Simulated time, s.
    pub fn time_secs(&self) -> f64 {
        self.physics_step as f64 * self.physics_dt_secs
    }

    /// The state of env `i`, or `None` if out of range.
    pub fn state(&self, i: usize) -> Option<State> {
        if i >= self.num_envs {
            return None;
        }
        match &self.storage {
            Storage::Reduced(w) => w.with_item(i / LANES, |b| {
                let l = i % LANES;
                State::from_array(&std::array::from_fn(|k| b.y[k][l]))
            }),
            Storage::Full(w) => w.with_item(i, |e| e.state),
        }
    }

    /// All states in env order.
    pub fn states(&self) -> Vec<State> {
        let mut out = Vec::with_capacity(self.num_envs);
        match &self.storage {
            Storage::Reduced(w) => w.for_each(|_, b| {
                for l in 0..b.winds.len() {
                    out.push(State::from_array(&std::array::from_fn(|k| b.y[k][l])));
                }
            }),
            Storage::Full(w) => w.for_each(|_, e| out.push(e.state)),
        }
        out
    }

    /// Writes the 12 rigid-body components of every env into `out` (row-major, `num_envs × 12`).
    ///
    /// # Errors
    /// [`Error::BatchSize`] if `out` has the wrong length.
    pub fn write_states(&self, out: &mut [f64]) -> Result<()> {
        if out.len() != self.num_envs * STATE_DIM {
            return Err(Error::BatchSize {
                what: "state buffer (num_envs * 12)",
                expected: self.num_envs * STATE_DIM,
                got: out.len(),
            });
        }
        match &self.storage {
            Storage::Reduced(w) => w.for_each(|b, block| {
                for l in 0..block.winds.len() {
                    let row = &mut out[(b * LANES + l) * STATE_DIM..][..STATE_DIM];
                    for k in 0..STATE_DIM {
                        row[k] = block.y[k][l];
                    }
                }
            }),
            Storage::Full(w) => w.for_each(|i, e| {
                out[i * STATE_DIM..][..STATE_DIM].copy_from_slice(&e.state.to_array());
            }),
        }
        Ok(())
    }

    /// The wind force env `i` felt over the last step, N.
    pub fn last_wind_force_in_world_n(&self, i: usize) -> Option<[f64; 3]> {
        if i >= self.num_envs {
            return None;
        }
        match &self.storage {
            Storage::Reduced(w) => w.with_item(i / LANES, |b| b.forces[i % LANES]),
            Storage::Full(w) => w.with_item(i, |e| e.force),
        }
    }

    /// One physics step of every env under the virtual inputs `inputs[i]` (u3..u6).
    ///
    /// # Errors
    /// [`Error::BatchSize`], or [`Error::InvalidConfig`] naming `inputs[i]` for a non-finite input (checked
    /// before anything moves); [`Error::ThreadPool`] if a worker died.
    pub fn step(&mut self, inputs: &[PlantInput]) -> Result<()> {
        if inputs.len() != self.num_envs {
            return Err(Error::BatchSize {
                what: "inputs",
                expected: self.num_envs,
                got: inputs.len(),
            });
        }
        for (i, u) in inputs.iter().enumerate() {
            check_finite("input", self.physics_step, &u.to_array()).map_err(|e| {
                Error::InvalidConfig {
                    field: format!("inputs[{i}]"),
                    reason: e.to_string(),
                }
            })?;
        }
        let t = self.time_secs();
        let update = |job: &mut BatchJob| {
            job.inputs.copy_from_slice(inputs);
            job.t_secs = t;
        };
        match &self.storage {
            Storage::Reduced(w) => w.run(update)?,
            Storage::Full(w) => w.run(update)?,
        }
        self.physics_step += 1;
        Ok(())
    }
}

#[inline(always)]
#[allow(clippy::inline_always)] // inlined into each target-feature copy below
fn step_block(
    block: &mut ReducedBlock,
    inputs: &[PlantInput],
    integrator: Integrator,
    t: f64,
    dt: f64,
) {
    for (l, wind) in block.winds.iter_mut().enumerate() {
        let force = wind.sample(t, dt);
        block.forces[l] = force;
        block.drive.set_input(l, &inputs[l], force);
    }
    rk_step_lanes(
        integrator,
        &mut block.y,
        &block.drive,
        dt,
        &mut block.scratch,
    );
}

/// Runs the block step compiled for the detected vector width. The arithmetic is the same IEEE operations in
/// the same order in every copy (Rust never contracts `a * b + c` into an FMA), so results are bit-identical
/// across CPUs and equal to the scalar path.
#[allow(unsafe_code)]
fn step_block_dispatch(
    simd: SimdLevel,
    block: &mut ReducedBlock,
    inputs: &[PlantInput],
    integrator: Integrator,
    t: f64,
    dt: f64,
) {
    crate::simd::dispatch!(
        simd,
        step_block(block, inputs, integrator, t, dt),
        avx2: step_block_avx2(block, inputs, integrator, t, dt),
        avx512: step_block_avx512(block, inputs, integrator, t, dt),
    );
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
fn step_block_avx2(
    block: &mut ReducedBlock,
    inputs: &[PlantInput],
    integrator: Integrator,
    t: f64,
    dt: f64,
) {
    step_block(block, inputs, integrator, t, dt);
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx512f")]
fn step_block_avx512(
    block: &mut ReducedBlock,
    inputs: &[PlantInput],
    integrator: Integrator,
    t: f64,
    dt: f64,
) {
    step_block(block, inputs, integrator, t, dt);
}
