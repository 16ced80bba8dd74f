//! Batched, multithreaded, deterministic stepping of many independent environments.
//!
//! **Layout.** Reduced-model envs are stored in blocks of [`LANES`] (array of structures of arrays): each block
//! holds its eight states component-major, so the RK4 stages run over eight lanes at once and vectorise
//! (the sin/cos are the branch-free kernels of [`crate::math`]). Full-model envs are stored as plain states.
//! Everything is allocated once, in [`BatchSimulator::new`].
//!
//! **Determinism.** Every env has its own wind (seeded `seed + i`) and parameters; a block only ever holds its
//! own envs, threads only decide *which* thread steps a block, and the lane arithmetic is the very code the
//! scalar [`crate::Simulator`] runs with one lane. So env i's trajectory is bit-identical to a scalar simulator
//! seeded `seed + i`, whatever N, the thread count or the split.

use rayon::prelude::*;

use crate::error::{Error, Result, check_finite};
use crate::integrator::Integrator;
use crate::model::reduced::{LaneDrive, Lanes, ReducedLanes};
use crate::model::{FullModel, ModelConfig, integrate};
use crate::params::QuadrotorParams;
use crate::scenario::Scenario;
use crate::state::{PlantInput, STATE_DIM, State};
use crate::wind::Wind;

/// Environments per SIMD block.
pub const LANES: usize = 8;

/// Thread settings of a batch.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
pub struct BatchConfig {
    /// Worker threads; `None` = the available cores; `Some(1)` steps on the calling thread and spawns nothing.
    pub threads: Option<usize>,
}

#[derive(Clone, Debug)]
struct ReducedBlock {
    y: Lanes<LANES>,
    drive: LaneDrive<LANES>,
    winds: Vec<Wind>,
    forces: [[f64; 3]; LANES],
}

#[derive(Clone, Debug)]
struct FullEnv {
    model: FullModel,
    state: State,
    wind: Wind,
    force: [f64; 3],
}

#[derive(Clone, Debug)]
enum Storage {
    Reduced(Vec<ReducedBlock>),
    Full(Vec<FullEnv>),
}

/// N environments stepped together.
#[derive(Debug)]
pub struct BatchSimulator {
    storage: Storage,
    num_envs: usize,
    integrator: Integrator,
    physics_dt_secs: f64,
    physics_step: u64,
    pool: Option<rayon::ThreadPool>,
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
        let storage = match scenario.model {
            ModelConfig::Reduced => {
                let mut blocks = Vec::with_capacity(num_envs.div_ceil(LANES));
                let mut winds = winds.into_iter();
                for b in 0..num_envs.div_ceil(LANES) {
                    let mut y = Lanes([[0.0; LANES]; STATE_DIM]);
                    let mut drive = LaneDrive::<LANES>::default();
                    let s0 = scenario.initial_state.to_array();
                    for l in 0..LANES {
                        // Padding lanes copy env 0's parameters so they stay finite; their results are ignored.
                        let env = (b * LANES + l).min(num_envs - 1);
                        drive.set_params(l, &params[env]);
                        for i in 0..STATE_DIM {
                            y.0[i][l] = s0[i];
                        }
                    }
                    let active = LANES.min(num_envs - b * LANES);
                    blocks.push(ReducedBlock {
                        y,
                        drive,
                        winds: winds.by_ref().take(active).collect(),
                        forces: [[0.0; 3]; LANES],
                    });
                }
                Storage::Reduced(blocks)
            }
            ModelConfig::Full {
                motor_time_constant_secs,
            } => Storage::Full(
                params
                    .iter()
                    .zip(winds)
                    .map(|(p, wind)| FullEnv {
                        model: FullModel::new(p.clone(), motor_time_constant_secs),
                        state: scenario.initial_state,
                        wind,
                        force: [0.0; 3],
                    })
                    .collect(),
            ),
        };
        let threads = config
            .threads
            .unwrap_or_else(rayon::current_num_threads)
            .max(1);
        let pool = if threads > 1 {
            Some(
                rayon::ThreadPoolBuilder::new()
                    .num_threads(threads)
                    .build()
                    .map_err(|e| Error::ThreadPool {
                        threads,
                        message: e.to_string(),
                    })?,
            )
        } else {
            None
        };
        Ok(Self {
            storage,
            num_envs,
            integrator: scenario.integrator,
            physics_dt_secs: scenario.physics_dt_secs,
            physics_step: 0,
            pool,
        })
    }

    /// Number of environments.
    pub fn num_envs(&self) -> usize {
        self.num_envs
    }

    /// Worker threads in use (1 when stepping on the caller's thread).
    pub fn threads(&self) -> usize {
        self.pool
            .as_ref()
            .map_or(1, rayon::ThreadPool::current_num_threads)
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
        Some(match &self.storage {
            Storage::Reduced(blocks) => {
                let b = &blocks[i / LANES];
                let l = i % LANES;
                State::from_array(&std::array::from_fn(|k| b.y.0[k][l]))
            }
            Storage::Full(envs) => envs[i].state,
        })
    }

    /// All states in env order.
    pub fn states(&self) -> Vec<State> {
        (0..self.num_envs).filter_map(|i| self.state(i)).collect()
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
        for (i, row) in out.chunks_exact_mut(STATE_DIM).enumerate() {
            if let Some(s) = self.state(i) {
                row.copy_from_slice(&s.to_array());
            }
        }
        Ok(())
    }

    /// The wind force env `i` felt over the last step, N.
    pub fn last_wind_force_in_world_n(&self, i: usize) -> Option<[f64; 3]> {
        if i >= self.num_envs {
            return None;
        }
        Some(match &self.storage {
            Storage::Reduced(blocks) => blocks[i / LANES].forces[i % LANES],
            Storage::Full(envs) => envs[i].force,
        })
    }

    /// One physics step of every env under the virtual inputs `inputs[i]` (u3..u6).
    ///
    /// # Errors
    /// [`Error::BatchSize`], or [`Error::NonFinite`] for a non-finite input (checked before anything moves).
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
        let dt = self.physics_dt_secs;
        let integrator = self.integrator;
        let full_step = |env: &mut FullEnv, u: &PlantInput| {
            let force = env.wind.sample(t, dt);
            let cmd = env.model.rotor_command_from_virtual(&env.state, u);
            env.state = env.model.step(integrator, &env.state, cmd, force, dt);
            env.force = force;
        };
        let block_step = |(b, block): (usize, &mut ReducedBlock)| {
            step_block(block, &inputs[b * LANES..], integrator, t, dt)
        };
        match (&mut self.storage, &self.pool) {
            (Storage::Reduced(blocks), Some(pool)) => {
                pool.install(|| {
                    blocks
                        .par_iter_mut()
                        .enumerate()
                        .with_min_len(4)
                        .for_each(block_step)
                });
            }
            (Storage::Reduced(blocks), None) => blocks.iter_mut().enumerate().for_each(block_step),
            (Storage::Full(envs), Some(pool)) => pool.install(|| {
                envs.par_iter_mut()
                    .zip(inputs)
                    .with_min_len(32)
                    .for_each(|(env, u)| full_step(env, u));
            }),
            (Storage::Full(envs), None) => envs
                .iter_mut()
                .zip(inputs)
                .for_each(|(env, u)| full_step(env, u)),
        }
        self.physics_step += 1;
        Ok(())
    }
}

#[inline]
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
    block.y = integrate(
        &ReducedLanes::<LANES>,
        integrator,
        &block.y,
        &block.drive,
        dt,
    );
}
