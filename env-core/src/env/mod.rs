//! The RL environment: the plant, the task of [`crate::task`], an action mode and an expert source, scalar
//! ([`QuadEnv`]) and batched ([`VecQuadEnv`]), both running the one engine of [`lanes`].
//!
//! **Action modes** (every action is in [−1, 1]^n; values outside are clipped; m is the nominal mass):
//!
//! | mode | n | mapping |
//! |---|---|---|
//! | `thrust-accel` | 4 | u3 = m g (1 + a0) clamped to the thrust limits; u4..u6 = a · `max_angular_accel_radps2` |
//! | `rotor-speeds` | 4 | Ω_i = Ω_hover (1 + `rotor_speed_range` · a_i); full model only |
//! | `residual` | 4 | the residual base's command (AF-PD-SMC) + (a0 · `residual_thrust_fraction` · m g, a1..3 · `residual_angular_accel_radps2`) |
//! | `gains` | 12 | the gains law (PD-SMC) with k_p = M (1 + `gain_range` · a_c), k_d = M (1 + `gain_range` · a_{6+c}) for channels x, y, z, θ, φ, ψ |
//!
//! The experts of `residual`, `gains` and `expert_action` come from the env's [`crate::expert::ExpertSource`]
//! (`quadgym-baselines` provides the paper's); they see the state the policy sees.
//!
//! **Episodes.** `reset(seed)` reseeds the env's generator; every episode then draws its own seed, from which
//! the plant mass and drag (domain randomisation), the reference (random family), the wind and the start-state
//! spread follow. An episode is therefore fully determined by its seed and its actions, which is also how the
//! scalar env is serialised ([`EnvSnapshot`]).
//!
//! **Autoreset** ([`AutoresetMode`]) is written once, in [`lanes::Block::step`]: `NextStep` (gymnasium) resets a
//! finished env on the step after, `SameStep` (stable-baselines3) within the same step, keeping its final
//! observation; the scalar env never autoresets.

mod config;
pub mod lanes;
mod scalar;
mod vector;

pub use config::{ActionMode, ActionScaling, EnvConfig, Randomisation};
pub use lanes::{AutoresetMode, EnvProbe};
pub use scalar::{EnvSnapshot, QuadEnv, StepResult};
pub use vector::{VecOutput, VecQuadEnv};
