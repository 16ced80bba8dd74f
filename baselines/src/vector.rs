//! N [`QuadEnv`]s stepped in one call, on the spin-then-park workers of `env-core` (see
//! `quadgym_env_core::workers`), deterministically: env i is seeded `seed + i` and its trajectory equals a
//! scalar env seeded `seed + i`, whatever N or the thread count (each env is stepped by exactly one thread per
//! call, and envs share nothing).
//!
//! **Autoreset.** [`AutoresetMode::NextStep`] (gymnasium's `NEXT_STEP`): the step after an episode ends resets
//! that env instead of stepping it (its action is ignored; reward 0, not done). [`AutoresetMode::SameStep`]
//! (stable-baselines3's convention): an env that ends is reset within the same call; its last observation is
//! kept in [`VecOutput::final_observations`].

use quadgym_env_core::task::{RewardTerms, TerminationReason};
use quadgym_env_core::workers::Workers;

use crate::env::{EnvConfig, QuadEnv};
use crate::error::{Error, Result};

/// When a finished env is reset.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum AutoresetMode {
    /// On the next step (gymnasium `AutoresetMode.NEXT_STEP`).
    NextStep,
    /// Within the same step (stable-baselines3).
    SameStep,
}

#[derive(Debug)]
struct Slot {
    env: QuadEnv,
    observation: Vec<f32>,
    final_observation: Option<Vec<f32>>,
    reward: f64,
    terms: RewardTerms,
    terminated: bool,
    truncated: bool,
    reason: Option<TerminationReason>,
    pending_reset: bool,
    error: Option<Error>,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Op {
    Step,
    Reset,
}

#[derive(Debug)]
struct Job {
    op: Op,
    mode: AutoresetMode,
    action_size: usize,
    actions: Vec<f64>,
    seed: Option<u64>,
    mask: Vec<bool>,
}

fn run_slot(job: &Job, i: usize, slot: &mut Slot) {
    slot.final_observation = None;
    let reset = |slot: &mut Slot, seed: Option<u64>| match slot.env.reset(seed) {
        Ok(obs) => {
            slot.observation = obs;
            slot.reward = 0.0;
            slot.terms = RewardTerms::default();
            slot.terminated = false;
            slot.truncated = false;
            slot.reason = None;
            slot.pending_reset = false;
        }
        Err(e) => slot.error = Some(e),
    };
    match job.op {
        Op::Reset => {
            if job.mask[i] {
                reset(slot, job.seed.map(|s| s.wrapping_add(i as u64)));
            }
        }
        Op::Step => {
            if slot.pending_reset {
                reset(slot, None);
                return;
            }
            let action = &job.actions[i * job.action_size..(i + 1) * job.action_size];
            match slot.env.step_into(action, &mut slot.observation) {
                Ok(r) => {
                    slot.reward = r.reward;
                    slot.terms = r.terms;
                    slot.terminated = r.terminated;
                    slot.truncated = r.truncated;
                    slot.reason = r.reason;
                    if r.terminated || r.truncated {
                        match job.mode {
                            AutoresetMode::NextStep => slot.pending_reset = true,
                            AutoresetMode::SameStep => {
                                let last = slot.observation.clone();
                                let (reward, terms, terminated, truncated, reason) = (
                                    slot.reward,
                                    slot.terms,
                                    slot.terminated,
                                    slot.truncated,
                                    slot.reason,
                                );
                                reset(slot, None);
                                (
                                    slot.reward,
                                    slot.terms,
                                    slot.terminated,
                                    slot.truncated,
                                    slot.reason,
                                ) = (reward, terms, terminated, truncated, reason);
                                slot.final_observation = Some(last);
                            }
                        }
                    }
                }
                Err(e) => slot.error = Some(e),
            }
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
    workers: Workers<Slot, Job>,
    num_envs: usize,
    action_size: usize,
    observation_size: usize,
    is_reset: bool,
}

impl VecQuadEnv {
    /// `num_envs` copies of `config` on the threads that [`quadgym_env_core::resolve_threads`] gives for
    /// `threads` (the caller's included).
    ///
    /// # Errors
    /// The config's validation error, a bad thread count, or a thread that cannot be spawned.
    pub fn new(
        config: &EnvConfig,
        num_envs: usize,
        threads: Option<usize>,
        mode: AutoresetMode,
    ) -> Result<Self> {
        if num_envs == 0 {
            return Err(Error::InvalidConfig {
                field: "num_envs".into(),
                value: 0.0,
                reason: "must be >= 1",
            });
        }
        let mut slots = Vec::with_capacity(num_envs);
        for _ in 0..num_envs {
            let mut env = QuadEnv::new(config.clone())?;
            env.set_record_actions(false);
            let observation = vec![0.0; env.observation_size()];
            slots.push(Slot {
                env,
                observation,
                final_observation: None,
                reward: 0.0,
                terms: RewardTerms::default(),
                terminated: false,
                truncated: false,
                reason: None,
                pending_reset: false,
                error: None,
            });
        }
        let action_size = config.action_mode.size();
        let observation_size = config.task.observation_size(action_size);
        let job = Job {
            op: Op::Reset,
            mode,
            action_size,
            actions: vec![0.0; num_envs * action_size],
            seed: None,
            mask: vec![true; num_envs],
        };
        let threads = quadgym_env_core::resolve_threads(
            threads,
            num_envs,
            quadgym_env_core::MIN_ENVS_PER_THREAD,
        )?;
        Ok(Self {
            workers: Workers::new(slots, threads, job, run_slot)?,
            num_envs,
            action_size,
            observation_size,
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

    /// Action size of one env.
    pub fn action_size(&self) -> usize {
        self.action_size
    }

    /// Observation size of one env.
    pub fn observation_size(&self) -> usize {
        self.observation_size
    }

    fn collect(&self) -> Result<VecOutput> {
        let n = self.num_envs;
        let mut out = VecOutput {
            observations: Vec::with_capacity(n * self.observation_size),
            rewards: Vec::with_capacity(n),
            terminated: Vec::with_capacity(n),
            truncated: Vec::with_capacity(n),
            terms: std::array::from_fn(|_| Vec::with_capacity(n)),
            reasons: Vec::with_capacity(n),
            final_observations: Vec::new(),
        };
        let mut first_error = None;
        self.workers.for_each(|i, s| {
            out.observations.extend_from_slice(&s.observation);
            out.rewards.push(s.reward);
            out.terminated.push(s.terminated);
            out.truncated.push(s.truncated);
            for (k, (_, v)) in s.terms.named().iter().enumerate() {
                out.terms[k].push(*v);
            }
            out.reasons.push(s.reason);
            if let Some(f) = &s.final_observation {
                out.final_observations.push((i, f.clone()));
            }
            if first_error.is_none()
                && let Some(e) = &s.error
            {
                first_error = Some((i, e.clone()));
            }
        });
        if let Some((env, source)) = first_error {
            return Err(Error::Batch {
                env,
                source: Box::new(source),
            });
        }
        Ok(out)
    }

    /// Resets the envs in `mask` (all if `None`); with `Some(seed)` env i is reseeded `seed + i`.
    ///
    /// # Errors
    /// [`Error::InvalidConfig`] for a mask of the wrong length; an env's reset error.
    pub fn reset(&mut self, seed: Option<u64>, mask: Option<&[bool]>) -> Result<VecOutput> {
        if let Some(m) = mask
            && m.len() != self.num_envs
        {
            return Err(Error::InvalidConfig {
                field: "reset_mask".into(),
                value: m.len() as f64,
                reason: "must have one entry per env",
            });
        }
        if mask.is_some() && !self.is_reset {
            return Err(Error::NotReset);
        }
        self.workers.run(|job| {
            job.op = Op::Reset;
            job.seed = seed;
            job.mask.clear();
            job.mask
                .extend(mask.map_or_else(|| vec![true; self.num_envs], <[bool]>::to_vec));
        })?;
        self.is_reset = true;
        self.collect()
    }

    /// Steps every env with its row of `actions` (`num_envs × action_size`, env-major).
    ///
    /// # Errors
    /// [`Error::NotReset`], [`Error::BatchShape`], or [`Error::Batch`] around [`Error::NonFiniteAction`] naming the
    /// env and its component (nothing moves).
    pub fn step(&mut self, actions: &[f64]) -> Result<VecOutput> {
        if !self.is_reset {
            return Err(Error::NotReset);
        }
        if actions.len() != self.num_envs * self.action_size {
            return Err(Error::BatchShape {
                expected: [self.num_envs, self.action_size],
                got: actions.len(),
            });
        }
        if let Some(k) = actions.iter().position(|a| !a.is_finite()) {
            return Err(Error::Batch {
                env: k / self.action_size,
                source: Box::new(Error::NonFiniteAction {
                    index: k % self.action_size,
                    value: actions[k],
                }),
            });
        }
        self.workers.run(|job| {
            job.op = Op::Step;
            job.actions.copy_from_slice(actions);
        })?;
        self.collect()
    }

    /// Expert `name`'s action for every env, env-major (see [`QuadEnv::expert_action`]).
    ///
    /// # Errors
    /// As [`QuadEnv::expert_action`], naming the env.
    pub fn expert_actions(&mut self, name: &str) -> Result<Vec<f64>> {
        let mut out = Vec::with_capacity(self.num_envs * self.action_size);
        for i in 0..self.num_envs {
            let a = self
                .workers
                .with_item_mut(i, |s| s.env.expert_action(name))
                .ok_or(Error::NotReset)?
                .map_err(|e| Error::Batch {
                    env: i,
                    source: Box::new(e),
                })?;
            out.extend(a);
        }
        Ok(out)
    }

    /// Calls `f` on env `i`.
    pub fn with_env<R>(&self, i: usize, f: impl FnOnce(&QuadEnv) -> R) -> Option<R> {
        self.workers.with_item(i, |s| f(&s.env))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::controllers::PdSmcConfig;
    use crate::env::{ActionMode, ActionScaling, Randomisation};
    use quadgym_env_core::Scenario;
    use quadgym_env_core::task::TaskConfig;

    fn config() -> EnvConfig {
        EnvConfig {
            scenario: Scenario {
                duration_secs: 0.3,
                control_decimation: 10,
                ..Scenario::hover()
            },
            task: TaskConfig::default(),
            action_mode: ActionMode::ThrustAccel,
            action_scaling: ActionScaling::default(),
            randomisation: Randomisation {
                start_position_spread_m: 0.1,
                ..Randomisation::default()
            },
            start_at_reference: true,
            expert: PdSmcConfig::default(),
        }
    }

    #[test]
    fn vector_equals_scalar_and_autoresets() {
        for (threads, mode) in [
            (1, AutoresetMode::NextStep),
            (2, AutoresetMode::NextStep),
            (2, AutoresetMode::SameStep),
        ] {
            let mut v = VecQuadEnv::new(&config(), 40, Some(threads), mode).unwrap();
            let first = v.reset(Some(7), None).unwrap();
            let mut scalar = QuadEnv::new(config()).unwrap();
            let obs0 = scalar.reset(Some(7 + 13)).unwrap();
            assert_eq!(
                &first.observations[13 * obs0.len()..14 * obs0.len()],
                &obs0[..]
            );
            let actions = vec![0.05; 40 * 4];
            for k in 0..30 {
                let out = v.step(&actions).unwrap();
                let s = scalar.step(&actions[..4]).unwrap();
                assert_eq!(out.rewards[13], s.reward, "{mode:?} step {k}");
                assert_eq!(out.truncated[13], s.truncated);
                if s.truncated {
                    match mode {
                        AutoresetMode::SameStep => assert!(
                            out.final_observations
                                .iter()
                                .any(|(i, o)| *i == 13 && *o == s.observation)
                        ),
                        AutoresetMode::NextStep => {
                            let next = v.step(&actions).unwrap();
                            assert_eq!(next.rewards[13], 0.0);
                            assert!(!next.truncated[13]);
                        }
                    }
                    break;
                }
            }
        }
    }

    #[test]
    fn bad_batches_are_rejected_before_anything_moves() {
        let mut v = VecQuadEnv::new(&config(), 3, Some(1), AutoresetMode::NextStep).unwrap();
        assert!(matches!(v.step(&[0.0; 12]), Err(Error::NotReset)));
        v.reset(Some(0), None).unwrap();
        assert!(matches!(
            v.step(&[0.0; 11]),
            Err(Error::BatchShape {
                expected: [3, 4],
                got: 11
            })
        ));
        let mut bad = [0.0; 12];
        bad[6] = f64::NAN;
        let e = v.step(&bad).unwrap_err();
        assert!(matches!(e, Error::Batch { env: 1, .. }), "{e:?}");
        assert!(matches!(e.root(), Error::NonFiniteAction { index: 2, .. }));
        assert!(v.reset(None, Some(&[true, false])).is_err());
    }
}
