//! N environments stepped in one call: blocks of [`LANES`] envs (see [`crate::env::lanes`]) on the
//! spin-then-park workers of [`crate::workers`], deterministically. Env i is seeded `seed + i` and its
//! trajectory equals a scalar env seeded `seed + i`, whatever N or the thread count: a block only holds its own
//! envs, each block is stepped by exactly one thread per call, and the lane arithmetic does not depend on the
//! number of lanes.

use std::sync::Arc;

use crate::batch::{BatchConfig, LANES, SimdLevel};
use crate::env::config::EnvConfig;
use crate::env::lanes::{AutoresetMode, Block, EnvProbe, Shared};
use crate::error::{Error, Result};
use crate::expert::ExpertSource;
use crate::state::State;
use crate::task::TerminationReason;
use crate::workers::Workers;

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Op {
    Step,
    Reset,
}

#[derive(Debug)]
struct Job {
    shared: Arc<Shared>,
    op: Op,
    mode: AutoresetMode,
    actions: Vec<f64>,
    seed: Option<u64>,
    mask: Vec<bool>,
}

fn run_block(job: &Job, b: usize, block: &mut Block<LANES>) {
    let first = b * LANES;
    let n = block.len();
    match job.op {
        Op::Reset => block.reset(&job.shared, &job.mask[first..first + n], |l| {
            job.seed.map(|s| s.wrapping_add((first + l) as u64))
        }),
        Op::Step => {
            let a = job.shared.action_size();
            block.step(
                &job.shared,
                &job.actions[first * a..(first + n) * a],
                job.mode,
            );
        }
    }
}

/// The batched results of one call, env-major.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct VecOutput {
    /// Observations, `num_envs × observation_size`.
    pub observations: Vec<f32>,
    /// Rewards.
    pub rewards: Vec<f64>,
    /// Terminated flags.
    pub terminated: Vec<bool>,
    /// Truncated flags.
    pub truncated: Vec<bool>,
    /// Reward terms: tracking, effort, smoothness, alive, crash, each `num_envs` long.
    pub terms: [Vec<f64>; 5],
    /// Termination reasons (`None` where not terminated).
    pub reasons: Vec<Option<TerminationReason>>,
    /// `SameStep` only: (env index, last observation) of the envs that were reset in this call.
    pub final_observations: Vec<(usize, Vec<f32>)>,
}

/// A batch of environments.
#[derive(Debug)]
pub struct VecQuadEnv {
    workers: Workers<Block<LANES>, Job>,
    shared: Arc<Shared>,
    num_envs: usize,
    is_reset: bool,
}

impl VecQuadEnv {
    /// `num_envs` copies of `config` with their experts from `source`, autoresetting by `mode`, on the threads
    /// and SIMD level of `batch` (threads by [`crate::resolve_threads`], the caller's included).
    ///
    /// # Errors
    /// The config's validation error, a bad thread count, or a thread that cannot be spawned.
    pub fn new(
        config: &EnvConfig,
        source: Arc<dyn ExpertSource>,
        num_envs: usize,
        batch: BatchConfig,
        mode: AutoresetMode,
    ) -> Result<Self> {
        if num_envs == 0 {
            return Err(Error::InvalidConfig {
                field: "num_envs".into(),
                reason: "0 must be >= 1".into(),
            });
        }
        let widest = SimdLevel::detect();
        let simd = batch.max_simd.map_or(widest, |cap| cap.min(widest));
        let shared = Arc::new(Shared::new(config.clone(), source, simd)?);
        let blocks = (0..num_envs.div_ceil(LANES))
            .map(|b| Block::new(&shared, LANES.min(num_envs - b * LANES)))
            .collect::<Result<Vec<_>>>()?;
        let threads = crate::resolve_threads(batch.threads, num_envs, crate::MIN_ENVS_PER_THREAD)?;
        let job = Job {
            shared: Arc::clone(&shared),
            op: Op::Reset,
            mode,
            actions: vec![0.0; num_envs * shared.action_size()],
            seed: None,
            mask: vec![true; num_envs],
        };
        Ok(Self {
            workers: Workers::new(blocks, threads, job, run_block)?,
            shared,
            num_envs,
            is_reset: false,
        })
    }

    /// Number of envs.
    pub fn num_envs(&self) -> usize {
        self.num_envs
    }

    /// Threads in use.
    pub fn threads(&self) -> usize {
        self.workers.threads()
    }

    /// The vector extension the physics runs with.
    pub fn simd_level(&self) -> SimdLevel {
        self.shared.simd
    }

    /// The config.
    pub fn config(&self) -> &EnvConfig {
        &self.shared.config
    }

    /// Action size of one env.
    pub fn action_size(&self) -> usize {
        self.shared.action_size()
    }

    /// Observation size of one env.
    pub fn observation_size(&self) -> usize {
        self.shared.observation_size()
    }

    /// Writes the results of the last call into `out` (its buffers are reused).
    ///
    /// # Errors
    /// [`Error::Batch`] naming the first env that failed in the last call.
    pub fn collect_into(&self, out: &mut VecOutput) -> Result<()> {
        let n = self.num_envs;
        let o = self.observation_size();
        out.observations.resize(n * o, 0.0);
        out.rewards.resize(n, 0.0);
        out.terminated.resize(n, false);
        out.truncated.resize(n, false);
        for t in &mut out.terms {
            t.resize(n, 0.0);
        }
        out.reasons.resize(n, None);
        out.final_observations.clear();
        let mut first_error = None;
        self.workers.for_each(|b, block| {
            let first = b * LANES;
            let count = block.len();
            let r = &block.out;
            out.observations[first * o..(first + count) * o]
                .copy_from_slice(&r.observations[..count * o]);
            for l in 0..count {
                let i = first + l;
                out.rewards[i] = r.terms[l].total();
                out.terminated[i] = r.terminated[l];
                out.truncated[i] = r.truncated[l];
                for (k, (_, v)) in r.terms[l].named().iter().enumerate() {
                    out.terms[k][i] = *v;
                }
                out.reasons[i] = r.reasons[l];
            }
            for (l, f) in &r.final_observations {
                out.final_observations.push((first + l, f.clone()));
            }
            if first_error.is_none()
                && let Some((l, e)) = &r.error
            {
                first_error = Some((first + l, e.clone()));
            }
        });
        if let Some((env, source)) = first_error {
            return Err(Error::Batch {
                env,
                source: Box::new(source),
            });
        }
        Ok(())
    }

    fn collect(&self) -> Result<VecOutput> {
        let mut out = VecOutput::default();
        self.collect_into(&mut out)?;
        Ok(out)
    }

    /// Resets the envs in `mask` (all if `None`); with `Some(seed)` env i is reseeded `seed + i`.
    ///
    /// # Errors
    /// [`Error::InvalidConfig`] for a mask of the wrong length; an env's reset error.
    pub fn reset(&mut self, seed: Option<u64>, mask: Option<&[bool]>) -> Result<VecOutput> {
        self.reset_only(seed, mask)?;
        self.collect()
    }

    /// [`Self::reset`] without collecting the results (read them with [`Self::collect_into`]).
    ///
    /// # Errors
    /// As [`Self::reset`].
    pub fn reset_only(&mut self, seed: Option<u64>, mask: Option<&[bool]>) -> Result<()> {
        if let Some(m) = mask
            && m.len() != self.num_envs
        {
            return Err(Error::InvalidConfig {
                field: "reset_mask".into(),
                reason: format!(
                    "has {} entries; must have one per env ({})",
                    m.len(),
                    self.num_envs
                ),
            });
        }
        if mask.is_some() && !self.is_reset {
            return Err(Error::NotReset);
        }
        self.workers.run(|job| {
            job.op = Op::Reset;
            job.seed = seed;
            job.mask.clear();
            match mask {
                Some(m) => job.mask.extend_from_slice(m),
                None => job.mask.resize(self.num_envs, true),
            }
        })?;
        self.is_reset = true;
        Ok(())
    }

    /// Steps every env with its row of `actions` (`num_envs × action_size`, env-major).
    ///
    /// # Errors
    /// [`Error::NotReset`], [`Error::BatchShape`], or [`Error::Batch`] around [`Error::NonFiniteAction`] naming the
    /// env and its component (nothing moves).
    pub fn step(&mut self, actions: &[f64]) -> Result<VecOutput> {
        self.step_only(actions)?;
        self.collect()
    }

    /// [`Self::step`] without collecting the results (read them with [`Self::collect_into`]).
    ///
    /// # Errors
    /// As [`Self::step`].
    pub fn step_only(&mut self, actions: &[f64]) -> Result<()> {
        if !self.is_reset {
            return Err(Error::NotReset);
        }
        let a = self.action_size();
        if actions.len() != self.num_envs * a {
            return Err(Error::BatchShape {
                expected: [self.num_envs, a],
                got: actions.len(),
            });
        }
        if let Some(k) = actions.iter().position(|v| !v.is_finite()) {
            return Err(Error::Batch {
                env: k / a,
                source: Box::new(Error::NonFiniteAction {
                    index: k % a,
                    value: actions[k],
                }),
            });
        }
        self.workers.run(|job| {
            job.op = Op::Step;
            job.actions.copy_from_slice(actions);
        })?;
        Ok(())
    }

    /// Expert `name`'s action for every env, env-major (see [`crate::env::lanes::Block::expert_action`]).
    ///
    /// # Errors
    /// As the scalar env's `expert_action`, naming the env.
    pub fn expert_actions(&mut self, name: &str) -> Result<Vec<f64>> {
        let mut out = Vec::with_capacity(self.num_envs * self.action_size());
        for i in 0..self.num_envs {
            let a = self
                .workers
                .with_item_mut(i / LANES, |b| {
                    b.expert_action(&self.shared, i % LANES, name)
                })
                .ok_or(Error::NotReset)?
                .map_err(|e| Error::Batch {
                    env: i,
                    source: Box::new(e),
                })?;
            out.extend(a);
        }
        Ok(out)
    }

    /// The view of env `i`, `None` before its first reset or out of range.
    pub fn probe(&self, i: usize) -> Option<EnvProbe> {
        if i >= self.num_envs {
            return None;
        }
        self.workers
            .with_item(i / LANES, |b| b.probe(&self.shared, i % LANES))
            .flatten()
    }

    /// The states of every env, in env order (the initial state before the first reset).
    pub fn states(&self) -> Vec<State> {
        let mut out = Vec::with_capacity(self.num_envs);
        self.workers.for_each(|_, b| {
            for l in 0..b.len() {
                out.extend(b.state(l));
            }
        });
        out
    }
}
