//! PPO in Rust on env-core's batch: the native learner of `quadgym.train.native`.
//!
//! It exists because a measurement showed that no torch learner reaches the time-to-fly targets on a small CPU
//! (docs/training.md, "The native learner"): at 2,048-row minibatches through two 64×64 networks torch spends
//! about two thirds of an update outside its matrix products (per-operator overhead, `tanh_backward`, Adam over
//! many small tensors), and the sampling loop crosses into Python once per step. Here the rollout, the matrix
//! products (matrixmultiply's `sgemm`, as fast as torch's at these shapes), the element-wise passes and Adam run
//! in one loop over flat `f32` buffers, beside the env and with no Python.
//!
//! **Data flow of one update** (the settings' defaults are those of `quadgym.train.fast.FastPPO`):
//!
//! ```text
//! VecQuadEnv (SAME_STEP autoreset) ─obs─► running standardisation (clip ±5) ─x─┬► policy MLP ─► mean, σ ─► a ~ N
//!        ▲                                                                      └► value MLP ─► V(x)
//!        └── clamp(a, −1, 1) ◄──────────────────────────────────────────────────────────────────────┘
//! rollout (rollout_steps × n_envs) ─► GAE (truncation bootstrapped with V of the final observation)
//!   ─► epochs × shuffled minibatches: clipped surrogate + clipped value loss ─► backward ─► ‖g‖ ≤ 1 ─► Adam
//!   ─► learning rate × or ÷ 1.5 per epoch towards the target KL
//! ```
//!
//! The same seed and env thread count give the same bits (one thread of arithmetic, ChaCha8 draws).

mod net;

use std::sync::Arc;
use std::time::Instant;

use quadgym_env_core::{
    AutoresetMode, BatchConfig, ExpertSource, ValidConfig, VecOutput, VecQuadEnv,
};
use rand::seq::SliceRandom;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, StandardNormal};

use crate::{Error, Result};
use net::{Adam, Mlp, Tape};

/// The observation standardisation's clip, in standard deviations (skrl's `RunningStandardScaler`'s).
const OBS_CLIP: f32 = 5.0;
/// log σ is clamped to this range (skrl's Gaussian model's).
const LOG_STD_RANGE: (f32, f32) = (-20.0, 2.0);
/// The learning rate stays in this range while it follows the KL (skrl's `KLAdaptiveLR`'s).
const LR_RANGE: (f32, f32) = (1e-6, 1e-2);
/// The learner's threads: the policy's and the value network's passes side by side.
const LEARNER_THREADS: usize = 2;
/// ½ ln 2π, of the Gaussian log-density.
const HALF_LN_2PI: f32 = 0.918_938_5;

/// The envs of a native training by default: fewer than the fast backend's 256, because with updates this cheap
/// more gradient steps per env step fly sooner (docs/training.md, the time-to-fly table).
pub const DEFAULT_ENVS: usize = 64;

/// PPO's settings. The defaults are `quadgym.train.fast.FastPPO`'s, so that the two learners differ in their
/// arithmetic only.
#[derive(Debug, Clone, PartialEq)]
pub struct PpoSettings {
    /// Steps per env between updates (a rollout is `n_envs × rollout_steps` transitions).
    pub rollout_steps: usize,
    /// Passes over each rollout.
    pub epochs: usize,
    /// Minibatches per pass.
    pub minibatches: usize,
    /// Adam's initial learning rate, then multiplied or divided by 1.5 after each epoch whose mean KL is above
    /// twice or below half of `target_kl`.
    pub learning_rate: f32,
    /// The KL divergence per epoch that the learning rate aims at.
    pub target_kl: f32,
    /// Discount.
    pub gamma: f32,
    /// GAE's λ.
    pub gae_lambda: f32,
    /// The clip of the probability ratio and of the value's change.
    pub clip: f32,
    /// Hidden layer widths of the policy and of the value network (tanh).
    pub hidden: Vec<usize>,
    /// The global gradient norm is clipped to this.
    pub max_grad_norm: f32,
    /// The policy's initial log standard deviation, one per action.
    pub initial_log_std: f32,
}

impl Default for PpoSettings {
    fn default() -> Self {
        Self {
            rollout_steps: 32,
            epochs: 4,
            minibatches: 4,
            learning_rate: 1e-3,
            target_kl: 0.008,
            gamma: 0.99,
            gae_lambda: 0.95,
            clip: 0.2,
            hidden: vec![64, 64],
            max_grad_norm: 1.0,
            initial_log_std: -0.5,
        }
    }
}

impl PpoSettings {
    /// Checks every setting.
    ///
    /// # Errors
    /// [`Error::InvalidPpo`] naming the first setting out of range.
    pub fn check(&self) -> Result<()> {
        let bad = |field, value: f64, reason| {
            Err(Error::InvalidPpo {
                field,
                value,
                reason,
            })
        };
        for (field, v) in [
            ("rollout_steps", self.rollout_steps),
            ("epochs", self.epochs),
            ("minibatches", self.minibatches),
        ] {
            if v == 0 {
                return bad(field, 0.0, "must be >= 1");
            }
        }
        for (field, v) in [
            ("learning_rate", self.learning_rate),
            ("target_kl", self.target_kl),
            ("clip", self.clip),
            ("max_grad_norm", self.max_grad_norm),
        ] {
            if !(v.is_finite() && v > 0.0) {
                return bad(field, f64::from(v), "must be finite and > 0");
            }
        }
        for (field, v) in [("gamma", self.gamma), ("gae_lambda", self.gae_lambda)] {
            if !(0.0..=1.0).contains(&v) {
                return bad(field, f64::from(v), "must be in [0, 1]");
            }
        }
        if !self.initial_log_std.is_finite() {
            return bad(
                "initial_log_std",
                f64::from(self.initial_log_std),
                "must be finite",
            );
        }
        if self.hidden.is_empty() || self.hidden.contains(&0) {
            let first = self.hidden.iter().copied().find(|&h| h == 0).unwrap_or(0);
            return bad(
                "hidden",
                first as f64,
                "needs at least one layer, each of width >= 1",
            );
        }
        Ok(())
    }
}

/// One finished training episode of the learning curve.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CurvePoint {
    /// Env steps done when it ended (over all envs).
    pub timesteps: u64,
    /// Its undiscounted return.
    pub episode_return: f64,
    /// Its length, in control steps.
    pub length: u32,
    /// Seconds since training started.
    pub wall_secs: f64,
    /// Whether it succeeded (env-core's `episode_success`).
    pub success: Option<bool>,
}

/// A network's weights: per layer a row-major `inputs × outputs` weight matrix and the outputs' biases; tanh
/// between layers, the last layer linear.
#[derive(Debug, Clone)]
pub struct Network {
    mlp: Mlp,
    params: Vec<f32>,
}

impl Network {
    /// The layer widths, inputs first.
    pub fn sizes(&self) -> &[usize] {
        self.mlp.sizes()
    }

    /// Each layer's `(weights, biases)`: `sizes[l] × sizes[l + 1]` row-major, and `sizes[l + 1]`.
    pub fn layers(&self) -> Vec<(&[f32], &[f32])> {
        (0..self.sizes().len() - 1)
            .map(|l| self.mlp.layer(&self.params, l))
            .collect()
    }
}

/// A trained policy: the deterministic (mean) action of the Gaussian policy on standardised observations.
#[derive(Debug, Clone)]
pub struct PpoPolicy {
    net: Network,
    log_std: Vec<f32>,
    scaler: Standardiser,
    obs_mean: Vec<f32>,
    obs_std: Vec<f32>,
}

impl PpoPolicy {
    /// The observation size it takes.
    pub fn observation_size(&self) -> usize {
        self.net.sizes()[0]
    }

    /// The action size it gives.
    pub fn action_size(&self) -> usize {
        self.net.mlp.outputs()
    }

    /// The policy's mean network (on standardised observations).
    pub fn network(&self) -> &Network {
        &self.net
    }

    /// The policy's log standard deviations, one per action (as trained; clamped to [−20, 2] where used).
    pub fn log_std(&self) -> &[f32] {
        &self.log_std
    }

    /// The policy's standard deviations, one per action.
    pub fn action_std(&self) -> Vec<f32> {
        self.log_std
            .iter()
            .map(|l| l.clamp(LOG_STD_RANGE.0, LOG_STD_RANGE.1).exp())
            .collect()
    }

    /// The observation standardisation's running `(mean, variance, count)`: an observation `o` enters the
    /// network as `clamp((o − mean) / (√variance + 1e-8), ±5)`.
    pub fn observation_statistics(&self) -> (&[f64], &[f64], f64) {
        (&self.scaler.mean, &self.scaler.var, self.scaler.count)
    }

    /// The mean action of each row of `observations` (`rows × observation_size`), clamped to [−1, 1].
    ///
    /// # Errors
    /// [`Error::InvalidArgument`] when `observations` is not a whole number of rows.
    pub fn act(&self, observations: &[f32]) -> Result<Vec<f32>> {
        let o = self.observation_size();
        if !observations.len().is_multiple_of(o) {
            return Err(Error::InvalidArgument {
                flag: "observations",
                message: format!("{} values are not rows of {o}", observations.len()),
            });
        }
        let rows = observations.len() / o;
        let mut x = Vec::with_capacity(observations.len());
        standardise(observations, &self.obs_mean, &self.obs_std, &mut x);
        let mut tape = Tape::default();
        self.net.mlp.forward(&self.net.params, &x, rows, &mut tape);
        Ok(self
            .net
            .mlp
            .output(&tape)
            .iter()
            .map(|m| m.clamp(-1.0, 1.0))
            .collect())
    }
}

/// What [`train`] returns.
#[derive(Debug, Clone)]
pub struct Trained {
    /// The policy after the last update.
    pub policy: PpoPolicy,
    /// The value network after the last update (on standardised observations).
    pub value: Network,
    /// One point per finished episode, in the order they ended.
    pub curve: Vec<CurvePoint>,
    /// Env steps done (whole updates).
    pub steps_done: u64,
    /// Seconds from the start of training to the end of the last update.
    pub wall_secs: f64,
    /// Seconds of it inside the env's step.
    pub env_secs: f64,
    /// Seconds of it in the updates (GAE, epochs).
    pub update_secs: f64,
}

/// Running mean and variance of the observations (Chan et al.'s parallel merge), counted from a small prior.
#[derive(Debug, Clone)]
struct Standardiser {
    mean: Vec<f64>,
    var: Vec<f64>,
    count: f64,
}

impl Standardiser {
    fn new(size: usize) -> Self {
        Self {
            mean: vec![0.0; size],
            var: vec![1.0; size],
            count: 1e-4,
        }
    }

    fn update(&mut self, rows: &[f32]) {
        let size = self.mean.len();
        let n = (rows.len() / size) as f64;
        let mut mean = vec![0.0; size];
        let mut var = vec![0.0; size];
        for row in rows.chunks_exact(size) {
            for (m, v) in mean.iter_mut().zip(row) {
                *m += f64::from(*v);
            }
        }
        for m in &mut mean {
            *m /= n;
        }
        for row in rows.chunks_exact(size) {
            for ((s, m), v) in var.iter_mut().zip(&mean).zip(row) {
                *s += (f64::from(*v) - m).powi(2);
            }
        }
        for s in &mut var {
            *s /= n;
        }
        let total = self.count + n;
        for k in 0..size {
            let delta = mean[k] - self.mean[k];
            let m2 = self.var[k] * self.count + var[k] * n + delta * delta * self.count * n / total;
            self.mean[k] += delta * n / total;
            self.var[k] = m2 / total;
        }
        self.count = total;
    }

    /// (mean, standard deviation + 1e-8) as `f32`.
    #[allow(clippy::cast_possible_truncation)]
    fn frozen(&self) -> (Vec<f32>, Vec<f32>) {
        (
            self.mean.iter().map(|m| *m as f32).collect(),
            self.var.iter().map(|v| (v.sqrt() + 1e-8) as f32).collect(),
        )
    }
}

fn standardise(raw: &[f32], mean: &[f32], std: &[f32], out: &mut Vec<f32>) {
    out.clear();
    for row in raw.chunks_exact(mean.len()) {
        out.extend(
            row.iter()
                .zip(mean)
                .zip(std)
                .map(|((x, m), s)| ((x - m) / s).clamp(-OBS_CLIP, OBS_CLIP)),
        );
    }
}

/// The rollout's buffers, `rollout_steps × n_envs` rows each.
struct Rollout {
    x: Vec<f32>,
    actions: Vec<f32>,
    log_probs: Vec<f32>,
    values: Vec<f32>,
    rewards: Vec<f32>,
    terminated: Vec<bool>,
    truncated: Vec<bool>,
    /// V of the final observation, for truncated rows.
    bootstrap: Vec<f32>,
    raw_obs: Vec<f32>,
}

/// Trains PPO for about `steps` env steps (whole updates: at least one) on `n_envs` envs of `config`, the env
/// on `env_threads` threads and the learner on a two-thread pool of its own (the policy's and the value network's
/// passes side by side; the env steps on the pool's thread that runs the loop). `on_update(steps done, training secs so far, policy)` is called after every update but the
/// last; its own time is not counted in any of the seconds reported (so a caller can evaluate the policy there),
/// and an error it returns stops the training and is returned. Nothing depends on `steps` but the number of
/// updates, so the policy given after `k` updates is the policy of a training of `k` updates.
///
/// # Errors
/// A bad setting ([`Error::InvalidPpo`]), an env that cannot be built or stepped ([`Error::Env`]), or the error of
/// `on_update`.
#[allow(clippy::too_many_arguments, clippy::cast_possible_truncation)]
pub fn train(
    config: ValidConfig,
    source: Arc<dyn ExpertSource>,
    steps: u64,
    n_envs: usize,
    seed: u64,
    settings: &PpoSettings,
    env_threads: usize,
    on_update: &mut (dyn FnMut(u64, f64, PpoPolicy) -> Result<()> + Send),
) -> Result<Trained> {
    settings.check()?;
    // The loop runs on a thread of a two-thread pool of its own, so that each `join` of the two networks runs
    // one half in place and the other on the second thread (a `join` from outside a pool waits for both).
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(LEARNER_THREADS)
        .build()
        .map_err(|e| quadgym_env_core::Error::ThreadPool {
            threads: LEARNER_THREADS,
            message: e.to_string(),
        })?;
    pool.install(|| {
        let batch = BatchConfig {
            threads: Some(env_threads),
            max_simd: None,
        };
        let mut env =
            VecQuadEnv::from_valid(config, source, n_envs, batch, AutoresetMode::SameStep)?;
        let (o, a) = (env.observation_size(), env.action_size());
        let sizes = |out| [vec![o], settings.hidden.clone(), vec![out]].concat();
        let (actor, critic) = (Mlp::new(sizes(a)), Mlp::new(sizes(1)));
        let (na, nc) = (actor.len(), critic.len());
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let mut params = vec![0.0_f32; na + nc + a];
        actor.init(&mut params[..na], || rng.random::<f32>());
        critic.init(&mut params[na..na + nc], || rng.random::<f32>());
        params[na + nc..].fill(settings.initial_log_std);
        let mut adam = Adam::new(params.len());
        let mut lr = settings.learning_rate;
        let mut scaler = Standardiser::new(o);

        let t_len = settings.rollout_steps;
        let rows = t_len * n_envs;
        let mut ro = Rollout {
            x: vec![0.0; rows * o],
            actions: vec![0.0; rows * a],
            log_probs: vec![0.0; rows],
            values: vec![0.0; rows],
            rewards: vec![0.0; rows],
            terminated: vec![false; rows],
            truncated: vec![false; rows],
            bootstrap: vec![0.0; rows],
            raw_obs: vec![0.0; rows * o],
        };
        let updates = (steps / rows as u64).max(1);
        let start = Instant::now();
        let (mut env_secs, mut update_secs) = (0.0, 0.0);
        let mut out = VecOutput::default();
        let first = env.reset(Some(seed), None)?;
        let mut obs = first.observations;
        let mut actions64 = vec![0.0_f64; n_envs * a];
        let mut returns = vec![0.0_f64; n_envs];
        let mut lengths = vec![0_u32; n_envs];
        let mut curve = Vec::new();
        let (mut tape_a, mut tape_c) = (Tape::default(), Tape::default());
        let mut x = Vec::new();
        let mut done: u64 = 0;
        let mut paused = 0.0; // seconds spent in `on_update`, not counted

        for update in 0..updates {
            let (mean, std) = scaler.frozen();
            let log_std: Vec<f32> = params[na + nc..]
                .iter()
                .map(|l| l.clamp(LOG_STD_RANGE.0, LOG_STD_RANGE.1))
                .collect();
            let sigma: Vec<f32> = log_std.iter().map(|l| l.exp()).collect();
            for t in 0..t_len {
                let r0 = t * n_envs;
                ro.raw_obs[r0 * o..(r0 + n_envs) * o].copy_from_slice(&obs);
                standardise(&obs, &mean, &std, &mut x);
                let (pa, pc) = (&params[..na], &params[na..na + nc]);
                rayon::join(
                    || actor.forward(pa, &x, n_envs, &mut tape_a),
                    || critic.forward(pc, &x, n_envs, &mut tape_c),
                );
                ro.x[r0 * o..(r0 + n_envs) * o].copy_from_slice(&x);
                ro.values[r0..r0 + n_envs].copy_from_slice(critic.output(&tape_c));
                let mu = actor.output(&tape_a);
                for i in 0..n_envs {
                    let mut logp = 0.0;
                    for j in 0..a {
                        let eps: f32 = StandardNormal.sample(&mut rng);
                        let act = mu[i * a + j] + sigma[j] * eps;
                        ro.actions[(r0 + i) * a + j] = act;
                        actions64[i * a + j] = f64::from(act.clamp(-1.0, 1.0));
                        logp += -0.5 * eps * eps - log_std[j] - HALF_LN_2PI;
                    }
                    ro.log_probs[r0 + i] = logp;
                }
                let t0 = Instant::now();
                env.step_into(&actions64, &mut out)?;
                env_secs += t0.elapsed().as_secs_f64();
                done += n_envs as u64;
                for i in 0..n_envs {
                    let r = f64::from(out.rewards[i] as f32);
                    ro.rewards[r0 + i] = out.rewards[i] as f32;
                    ro.terminated[r0 + i] = out.terminated[i];
                    ro.truncated[r0 + i] = out.truncated[i] && !out.terminated[i];
                    returns[i] += r;
                    lengths[i] += 1;
                    if out.terminated[i] || out.truncated[i] {
                        curve.push(CurvePoint {
                            timesteps: done,
                            episode_return: returns[i],
                            length: lengths[i],
                            wall_secs: start.elapsed().as_secs_f64() - paused,
                            success: out.success[i],
                        });
                        returns[i] = 0.0;
                        lengths[i] = 0;
                    }
                }
                // Truncated episodes are bootstrapped with the value of their final observation.
                let finals: Vec<&(usize, Vec<f32>)> = out
                    .final_observations
                    .iter()
                    .filter(|(i, _)| ro.truncated[r0 + i])
                    .collect();
                if !finals.is_empty() {
                    let raw: Vec<f32> =
                        finals.iter().flat_map(|(_, f)| f.iter().copied()).collect();
                    standardise(&raw, &mean, &std, &mut x);
                    critic.forward(&params[na..na + nc], &x, finals.len(), &mut tape_c);
                    for ((i, _), v) in finals.iter().zip(critic.output(&tape_c)) {
                        ro.bootstrap[r0 + i] = *v;
                    }
                }
                std::mem::swap(&mut obs, &mut out.observations);
            }
            let t_up = Instant::now();
            standardise(&obs, &mean, &std, &mut x);
            critic.forward(&params[na..na + nc], &x, n_envs, &mut tape_c);
            let last = critic.output(&tape_c).to_vec();
            scaler.update(&ro.raw_obs);
            let (advantages, targets) = gae(&ro, &last, n_envs, settings);
            lr = optimise(
                &mut params,
                &mut adam,
                lr,
                &ro,
                &advantages,
                &targets,
                Nets {
                    actor: &actor,
                    critic: &critic,
                    actions: a,
                },
                settings,
                &mut rng,
            );
            update_secs += t_up.elapsed().as_secs_f64();
            if update + 1 < updates {
                let now = start.elapsed().as_secs_f64() - paused;
                let t_cb = Instant::now();
                on_update(
                    done,
                    now,
                    policy_of(&actor, &params[..na], &params[na + nc..], &scaler),
                )?;
                paused += t_cb.elapsed().as_secs_f64();
            }
        }
        let wall_secs = start.elapsed().as_secs_f64() - paused;
        Ok(Trained {
            policy: policy_of(&actor, &params[..na], &params[na + nc..], &scaler),
            value: Network {
                mlp: critic,
                params: params[na..na + nc].to_vec(),
            },
            curve,
            steps_done: done,
            wall_secs,
            env_secs,
            update_secs,
        })
    })
}

fn policy_of(actor: &Mlp, params: &[f32], log_std: &[f32], scaler: &Standardiser) -> PpoPolicy {
    let (obs_mean, obs_std) = scaler.frozen();
    PpoPolicy {
        net: Network {
            mlp: actor.clone(),
            params: params.to_vec(),
        },
        log_std: log_std.to_vec(),
        scaler: scaler.clone(),
        obs_mean,
        obs_std,
    }
}

/// GAE's advantages (normalised over the rollout) and the value targets (advantage + value, before normalising).
fn gae(ro: &Rollout, last: &[f32], n: usize, s: &PpoSettings) -> (Vec<f32>, Vec<f32>) {
    let rows = ro.values.len();
    let mut adv = vec![0.0_f32; rows];
    let mut next_adv = vec![0.0_f32; n];
    for t in (0..rows / n).rev() {
        for i in 0..n {
            let k = t * n + i;
            let next_value = if t + 1 == rows / n {
                last[i]
            } else {
                ro.values[k + n]
            };
            let delta = if ro.terminated[k] {
                next_adv[i] = 0.0;
                ro.rewards[k] - ro.values[k]
            } else if ro.truncated[k] {
                next_adv[i] = 0.0;
                ro.rewards[k] + s.gamma * ro.bootstrap[k] - ro.values[k]
            } else {
                ro.rewards[k] + s.gamma * next_value - ro.values[k]
            };
            next_adv[i] = delta + s.gamma * s.gae_lambda * next_adv[i];
            adv[k] = next_adv[i];
        }
    }
    let targets: Vec<f32> = adv.iter().zip(&ro.values).map(|(a, v)| a + v).collect();
    let mean = adv.iter().map(|a| f64::from(*a)).sum::<f64>() / rows as f64;
    let var = adv
        .iter()
        .map(|a| (f64::from(*a) - mean).powi(2))
        .sum::<f64>()
        / (rows as f64 - 1.0).max(1.0);
    #[allow(clippy::cast_possible_truncation)]
    let (mean, scale) = (mean as f32, (var.sqrt() + 1e-8) as f32);
    for a in &mut adv {
        *a = (*a - mean) / scale;
    }
    (adv, targets)
}

/// The two networks and the action size.
#[derive(Clone, Copy)]
struct Nets<'n> {
    actor: &'n Mlp,
    critic: &'n Mlp,
    actions: usize,
}

/// One minibatch, its rows gathered: standardised observations, actions, and the rollout's log-probabilities,
/// values, advantages and value targets.
#[derive(Default)]
struct Minibatch {
    x: Vec<f32>,
    actions: Vec<f32>,
    log_probs: Vec<f32>,
    values: Vec<f32>,
    advantages: Vec<f32>,
    targets: Vec<f32>,
}

impl Minibatch {
    fn gather(
        &mut self,
        ro: &Rollout,
        advantages: &[f32],
        targets: &[f32],
        idx: &[usize],
        o: usize,
        a: usize,
    ) {
        self.x.clear();
        self.actions.clear();
        for &k in idx {
            self.x.extend_from_slice(&ro.x[k * o..(k + 1) * o]);
            self.actions
                .extend_from_slice(&ro.actions[k * a..(k + 1) * a]);
        }
        for (out, from) in [
            (&mut self.log_probs, &ro.log_probs[..]),
            (&mut self.values, &ro.values[..]),
            (&mut self.advantages, advantages),
            (&mut self.targets, targets),
        ] {
            out.clear();
            out.extend(idx.iter().map(|&k| from[k]));
        }
    }
}

/// The forward passes' tapes and the output gradients, reused across minibatches.
#[derive(Default)]
struct Scratch {
    tape_a: Tape,
    tape_c: Tape,
    d_mu: Vec<f32>,
    d_v: Vec<f32>,
}

/// The loss of a minibatch (the clipped surrogate, negated, plus the clipped value loss) and its approximate KL
/// from the rollout's policy, both means over the rows; the loss's gradient is written into `grad` (`params`'
/// layout: policy, value network, log σ).
#[allow(clippy::cast_possible_truncation)]
fn minibatch_grad(
    nets: Nets<'_>,
    params: &[f32],
    mb: &Minibatch,
    s: &PpoSettings,
    scratch: &mut Scratch,
    grad: &mut [f32],
) -> (f64, f64) {
    let Nets {
        actor,
        critic,
        actions: a,
    } = nets;
    let (na, nc) = (actor.len(), critic.len());
    let m = mb.values.len();
    let (pa, pc) = (&params[..na], &params[na..na + nc]);
    let Scratch {
        tape_a,
        tape_c,
        d_mu,
        d_v,
    } = scratch;
    rayon::join(
        || actor.forward(pa, &mb.x, m, tape_a),
        || critic.forward(pc, &mb.x, m, tape_c),
    );
    let raw_log_std = &params[na + nc..];
    let log_std: Vec<f32> = raw_log_std
        .iter()
        .map(|l| l.clamp(LOG_STD_RANGE.0, LOG_STD_RANGE.1))
        .collect();
    let inv_var: Vec<f32> = log_std.iter().map(|l| (-2.0 * l).exp()).collect();
    let mu = actor.output(tape_a);
    let v = critic.output(tape_c);
    d_mu.resize(m * a, 0.0);
    d_v.resize(m, 0.0);
    let mut d_log_std = vec![0.0_f32; a];
    let inv_m = 1.0 / m as f32;
    let (mut kl, mut loss) = (0.0_f64, 0.0_f64);
    for r in 0..m {
        let act = &mb.actions[r * a..(r + 1) * a];
        let mut logp = 0.0;
        for j in 0..a {
            let z = act[j] - mu[r * a + j];
            logp += -0.5 * z * z * inv_var[j] - log_std[j] - HALF_LN_2PI;
        }
        let diff = logp - mb.log_probs[r];
        let ratio = diff.exp();
        kl += f64::from(ratio - 1.0 - diff);
        let adv = mb.advantages[r];
        let clipped = ratio.clamp(1.0 - s.clip, 1.0 + s.clip);
        // d(−min(A r, A clip(r)))/d log p: −A r where the unclipped term is the minimum (or equal), else 0.
        let unclipped = adv * ratio <= adv * clipped;
        let d_logp = if unclipped { -adv * ratio * inv_m } else { 0.0 };
        for j in 0..a {
            let z = act[j] - mu[r * a + j];
            d_mu[r * a + j] = d_logp * z * inv_var[j];
            d_log_std[j] += d_logp * (z * z * inv_var[j] - 1.0);
        }
        // Value loss (V_clipped − target)², V_clipped = V_old + clip(V − V_old, ±clip).
        let change = v[r] - mb.values[r];
        let predicted = mb.values[r] + change.clamp(-s.clip, s.clip);
        d_v[r] = if change.abs() < s.clip {
            2.0 * (predicted - mb.targets[r]) * inv_m
        } else {
            0.0
        };
        loss += f64::from(-(adv * ratio).min(adv * clipped))
            + f64::from(predicted - mb.targets[r]).powi(2);
    }
    grad.fill(0.0);
    let (ga, gc) = grad.split_at_mut(na);
    rayon::join(
        || actor.backward(pa, tape_a, &d_mu[..m * a], ga),
        || critic.backward(pc, tape_c, &d_v[..m], &mut gc[..nc]),
    );
    for j in 0..a {
        let inside = (LOG_STD_RANGE.0..=LOG_STD_RANGE.1).contains(&raw_log_std[j]);
        grad[na + nc + j] = if inside { d_log_std[j] } else { 0.0 };
    }
    (loss / m as f64, kl / m as f64)
}

/// The epochs of one update; returns the learning rate after the KL schedule.
#[allow(clippy::too_many_arguments, clippy::cast_possible_truncation)]
fn optimise(
    params: &mut [f32],
    adam: &mut Adam,
    mut lr: f32,
    ro: &Rollout,
    advantages: &[f32],
    targets: &[f32],
    nets: Nets<'_>,
    s: &PpoSettings,
    rng: &mut ChaCha8Rng,
) -> f32 {
    let o = nets.actor.sizes()[0];
    let rows = ro.values.len();
    let size = rows.div_ceil(s.minibatches);
    let mut order: Vec<usize> = (0..rows).collect();
    let mut grad = vec![0.0_f32; params.len()];
    let mut mb = Minibatch::default();
    let mut scratch = Scratch::default();
    for _ in 0..s.epochs {
        order.shuffle(rng);
        let (mut kl_sum, mut batches) = (0.0_f64, 0_u32);
        for idx in order.chunks(size) {
            mb.gather(ro, advantages, targets, idx, o, nets.actions);
            let (_, kl) = minibatch_grad(nets, params, &mb, s, &mut scratch, &mut grad);
            kl_sum += kl;
            batches += 1;
            let norm = grad
                .iter()
                .map(|g| f64::from(*g).powi(2))
                .sum::<f64>()
                .sqrt() as f32;
            if norm > s.max_grad_norm {
                let scale = s.max_grad_norm / (norm + 1e-6);
                for g in &mut grad {
                    *g *= scale;
                }
            }
            adam.step(params, &grad, lr);
        }
        let kl = (kl_sum / f64::from(batches)) as f32;
        if kl > 2.0 * s.target_kl {
            lr = (lr / 1.5).max(LR_RANGE.0);
        } else if kl < 0.5 * s.target_kl {
            lr = (lr * 1.5).min(LR_RANGE.1);
        }
    }
    lr
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The minibatch gradient against central differences of its loss, with rows on both sides of the ratio
    /// clip and of the value clip (none near a clip's edge, where the loss has a kink).
    #[test]
    fn minibatch_gradient_matches_finite_differences() {
        let (o, a, m) = (3, 2, 8);
        let (actor, critic) = (Mlp::new(vec![o, 5, a]), Mlp::new(vec![o, 5, 1]));
        let (na, nc) = (actor.len(), critic.len());
        let mut rng = ChaCha8Rng::seed_from_u64(7);
        let mut params = vec![0.0_f32; na + nc + a];
        actor.init(&mut params[..na], || rng.random::<f32>());
        critic.init(&mut params[na..na + nc], || rng.random::<f32>());
        params[na + nc..].copy_from_slice(&[-0.5, -0.3]);
        let s = PpoSettings::default();
        let nets = Nets {
            actor: &actor,
            critic: &critic,
            actions: a,
        };
        let mut mb = Minibatch {
            x: (0..m * o)
                .map(|_| rng.random::<f32>() * 2.0 - 1.0)
                .collect(),
            actions: (0..m * a)
                .map(|_| rng.random::<f32>() * 2.0 - 1.0)
                .collect(),
            advantages: (0..m)
                .map(|r| if r % 2 == 0 { 1.0 } else { -0.7 })
                .collect(),
            targets: (0..m).map(|_| rng.random::<f32>()).collect(),
            ..Minibatch::default()
        };
        // The rollout's log-probabilities and values: the current ones, shifted inside or far outside the clips.
        let mut scratch = Scratch::default();
        actor.forward(&params[..na], &mb.x, m, &mut scratch.tape_a);
        critic.forward(&params[na..na + nc], &mb.x, m, &mut scratch.tape_c);
        let mu = actor.output(&scratch.tape_a).to_vec();
        let sigma = [(-0.5_f32).exp(), (-0.3_f32).exp()];
        for r in 0..m {
            let logp: f32 = (0..a)
                .map(|j| {
                    let z = (mb.actions[r * a + j] - mu[r * a + j]) / sigma[j];
                    -0.5 * z * z - sigma[j].ln() - HALF_LN_2PI
                })
                .sum();
            let shift = [0.05, -0.04, 0.7, -0.7][r % 4];
            mb.log_probs.push(logp - shift);
            let change = [0.05, -0.5, -0.03, 0.6][r % 4];
            mb.values.push(critic.output(&scratch.tape_c)[r] - change);
        }
        let mut grad = vec![0.0_f32; params.len()];
        let mut probe = vec![0.0_f32; params.len()];
        minibatch_grad(nets, &params, &mb, &s, &mut scratch, &mut grad);
        assert!(grad.iter().any(|g| g.abs() > 1e-3), "a gradient of zeros");
        for k in 0..params.len() {
            let mut p = params.clone();
            p[k] += 1e-2;
            let (up, _) = minibatch_grad(nets, &p, &mb, &s, &mut scratch, &mut probe);
            p[k] -= 2e-2;
            let (down, _) = minibatch_grad(nets, &p, &mb, &s, &mut scratch, &mut probe);
            let numeric = (up - down) / 2e-2;
            assert!(
                (numeric - f64::from(grad[k])).abs() < 3e-3 * (1.0 + numeric.abs()),
                "parameter {k}: gradient {} against finite differences {numeric}",
                grad[k]
            );
        }
    }

    #[test]
    fn gae_bootstraps_truncations_and_stops_at_terminations() {
        // Two envs, three steps: env 0 terminates at t = 1, env 1 is truncated at t = 0.
        let ro = Rollout {
            x: Vec::new(),
            actions: Vec::new(),
            log_probs: Vec::new(),
            values: vec![0.5, 0.2, 0.4, 0.1, 0.3, 0.6],
            rewards: vec![1.0, 2.0, 1.0, 0.5, 0.0, 1.0],
            terminated: vec![false, false, true, false, false, false],
            truncated: vec![false, true, false, false, false, false],
            bootstrap: vec![0.0, 0.9, 0.0, 0.0, 0.0, 0.0],
            raw_obs: Vec::new(),
        };
        let s = PpoSettings {
            gamma: 0.5,
            gae_lambda: 0.5,
            ..PpoSettings::default()
        };
        let (_, targets) = gae(&ro, &[0.8, 0.7], 2, &s);
        // env 0: t=2 δ = 0 + 0.5·0.8 − 0.3 = 0.1; t=1 terminated: δ = 1 − 0.4 = 0.6; t=0: δ = 1 + 0.5·0.4 − 0.5
        // = 0.7, A = 0.7 + 0.25·0.6 = 0.85.
        // env 1: t=2 δ = 1 + 0.35 − 0.6 = 0.75; t=1 δ = 0.5 + 0.3 − 0.1 = 0.7, A = 0.7 + 0.25·0.75 = 0.8875;
        // t=0 truncated: δ = 2 + 0.5·0.9 − 0.2 = 2.25 (no continuation).
        let expected = [
            0.85 + 0.5,
            2.25 + 0.2,
            0.6 + 0.4,
            0.8875 + 0.1,
            0.1 + 0.3,
            0.75 + 0.6,
        ];
        for (t, e) in targets.iter().zip(expected) {
            assert!((t - e).abs() < 1e-6, "{targets:?} against {expected:?}");
        }
    }

    #[test]
    fn bad_settings_name_the_setting() {
        let s = PpoSettings {
            minibatches: 0,
            ..PpoSettings::default()
        };
        assert!(
            s.check()
                .unwrap_err()
                .to_string()
                .contains("`minibatches` = 0")
        );
        let s = PpoSettings {
            gamma: 1.5,
            ..PpoSettings::default()
        };
        assert!(s.check().unwrap_err().to_string().contains("`gamma` = 1.5"));
        let s = PpoSettings {
            hidden: vec![64, 0],
            ..PpoSettings::default()
        };
        assert!(s.check().unwrap_err().to_string().contains("`hidden`"));
        assert!(PpoSettings::default().check().is_ok());
    }
}
