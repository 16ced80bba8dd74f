"""Environment throughput: ``python tests/bench/bench_env.py`` (after ``make py-develop``).

The cases of the env-core redesign issue, all with the reduced model, random actions in [-0.05, 0.05], 2 threads
and ``quadgym/Hover-v0`` unless a case names another id; the numpy and raw-batch rows run in the same process as
the rows they are compared with:

- ``make_vec``, 1024 envs, ``thrust_accel``, control dt = physics dt = 1 ms (``vector_1ms``);
- env-core's raw ``BatchSimulator``, 1024 envs, 1 ms (physics only, no task; ``raw_batch``);
- a plain-numpy implementation of the same reduced model (RK4), batched over 1024 and single (``numpy_*``);
- ``make_vec``, 1024 envs, the default control (100 Hz over 1 kHz physics; ``vector_default``);
- ``quadgym/Track-v0`` (Dryden wind, random references, randomisation, autoresets), 1024 envs, 1 ms
  (``track_1ms``);
- ``make_vec``, 1024 envs, ``residual`` mode (AF-PD-SMC inside every step), default control (``residual_default``);
- one env through ``gymnasium.make`` with gymnasium's default wrappers, 1 ms (``single``);
- with ``--sb3``: stable-baselines3 PPO on ``quadgym.sb3.QuadgymVecEnv`` (8 envs, ``Track-v0``, 100 k steps), and the
  share of its wall time spent inside the env's ``reset``/``step_wait``.

The numpy model below exists only as this benchmark's reference; quadgym itself never runs dynamics in Python.
"""

from __future__ import annotations

import argparse
import json
import time
from typing import Any

import gymnasium as gym
import numpy as np
import quadgym
from quadgym import _core

FAST = {"physics_dt_secs": 0.001, "control_decimation": 1, "action_mode": "thrust_accel", "episode_secs": 10.0}


def bench_single(steps: int) -> float:
    env = gym.make("quadgym/Hover-v0", **FAST)
    env.reset(seed=0)
    actions = np.random.default_rng(0).uniform(-0.05, 0.05, (steps, 4)).astype(np.float32)
    start = time.perf_counter()
    for a in actions:
        _, _, terminated, truncated, _ = env.step(a)
        if terminated or truncated:
            env.reset()
    return steps / (time.perf_counter() - start)


def bench_vector(env_id: str, num_envs: int, steps: int, threads: int, **kwargs: Any) -> float:
    env = gym.make_vec(env_id, num_envs=num_envs, threads=threads, **kwargs)
    env.reset(seed=0)
    shape = (8, num_envs, *env.single_action_space.shape)
    actions = np.random.default_rng(0).uniform(-0.05, 0.05, shape).astype(np.float32)
    env.step(actions[0])
    start = time.perf_counter()
    for k in range(steps):
        env.step(actions[k % 8])
    rate = num_envs * steps / (time.perf_counter() - start)
    env.close()
    return rate


def numpy_rk4_step(s: np.ndarray, u: np.ndarray, f: np.ndarray, dt: float) -> np.ndarray:
    """The reduced model (Eq. 2-3 with drag), RK4, for states (..., 12), inputs (..., 4), forces (..., 3)."""
    m, g = 1.5, 9.81
    k = np.array([5.567e-4, 5.567e-4, 6.354e-4])

    def deriv(y: np.ndarray) -> np.ndarray:
        th, ph = y[..., 3], y[..., 4]
        v = y[..., 6:9]
        u3 = u[..., 0]
        acc = np.stack(
            [
                (f[..., 0] - np.sin(th) * u3 - k[0] * v[..., 0]) / m,
                (f[..., 1] + np.sin(ph) * np.cos(th) * u3 - k[1] * v[..., 1]) / m,
                (f[..., 2] + np.cos(th) * np.cos(ph) * u3 - k[2] * v[..., 2]) / m - g,
            ],
            axis=-1,
        )
        return np.concatenate([y[..., 6:12], acc, u[..., 1:4]], axis=-1)

    k1 = deriv(s)
    k2 = deriv(s + 0.5 * dt * k1)
    k3 = deriv(s + 0.5 * dt * k2)
    k4 = deriv(s + dt * k3)
    return s + dt / 6.0 * (k1 + 2 * k2 + 2 * k3 + k4)


def bench_numpy(num_envs: int | None, steps: int) -> float:
    shape = () if num_envs is None else (num_envs,)
    s = np.zeros((*shape, 12))
    s[..., 2] = 2.0
    u = np.zeros((*shape, 4))
    u[..., 0] = 1.5 * 9.81
    f = np.zeros((*shape, 3))
    start = time.perf_counter()
    for _ in range(steps):
        s = numpy_rk4_step(s, u, f, 1e-3)
    return (num_envs or 1) * steps / (time.perf_counter() - start)


def bench_sb3(steps: int, threads: int) -> dict[str, float]:
    """PPO on 8 Track-v0 envs; the env's share is the time inside reset and step_wait."""
    from quadgym.sb3 import QuadgymVecEnv
    from stable_baselines3 import PPO

    class Timed(QuadgymVecEnv):
        env_secs = 0.0

        def reset(self) -> Any:
            start = time.perf_counter()
            out = super().reset()
            Timed.env_secs += time.perf_counter() - start
            return out

        def step_wait(self) -> Any:
            start = time.perf_counter()
            out = super().step_wait()
            Timed.env_secs += time.perf_counter() - start
            return out

    env = Timed("quadgym/Track-v0", num_envs=8, seed=0, threads=threads)
    model = PPO("MlpPolicy", env, seed=0, device="cpu", verbose=0)
    start = time.perf_counter()
    model.learn(total_timesteps=steps)
    wall = time.perf_counter() - start
    env.close()
    return {"sb3_ppo_steps_per_s": steps / wall, "sb3_ppo_env_share": Timed.env_secs / wall}


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--single-steps", type=int, default=200_000)
    p.add_argument("--vector-steps", type=int, default=2_000)
    p.add_argument("--threads", type=int, default=2)
    p.add_argument("--sb3", action="store_true", help="also time SB3 PPO for 100 k steps (needs quadgym[sb3])")
    p.add_argument("--json", help="also write the results to this file")
    args = p.parse_args()
    t, n = args.threads, args.vector_steps
    r: dict[str, Any] = {"threads": t}
    r["vector_1ms"] = bench_vector("quadgym/Hover-v0", 1024, n, t, **FAST)
    r["raw_batch"] = _core._bench_raw_batch(1024, n * 5, t)
    r["numpy_1024"] = bench_numpy(1024, 500)
    r["numpy_single"] = bench_numpy(None, 20_000)
    r["vector_default"] = bench_vector("quadgym/Hover-v0", 1024, n // 4, t)
    r["track_1ms"] = bench_vector("quadgym/Track-v0", 1024, n, t, **FAST)
    r["residual_default"] = bench_vector("quadgym/Hover-v0", 1024, n // 8, t, action_mode="residual")
    r["single"] = bench_single(args.single_steps)
    if args.sb3:
        r.update(bench_sb3(100_000, t))
    rows = [
        ("make_vec 1024, thrust_accel, 1 ms", r["vector_1ms"], "env-steps/s"),
        ("  / plain numpy batched (same run)", r["vector_1ms"] / r["numpy_1024"], "x"),
        ("  / raw BatchSimulator (same run)", r["vector_1ms"] / r["raw_batch"], "x"),
        ("raw BatchSimulator 1024, 1 ms", r["raw_batch"], "env-steps/s"),
        ("plain numpy 1024 batched", r["numpy_1024"], "env-steps/s"),
        ("make_vec 1024, default control", r["vector_default"], "env-steps/s"),
        ("Track-v0 1024, 1 ms", r["track_1ms"], "env-steps/s"),
        ("  / Hover-v0 at 1 ms", r["track_1ms"] / r["vector_1ms"], "x"),
        ("make_vec 1024, residual, default control", r["residual_default"], "env-steps/s"),
        ("single env (gymnasium.make), 1 ms", r["single"], "steps/s"),
        ("plain numpy, single", r["numpy_single"], "steps/s"),
    ]
    if args.sb3:
        rows += [
            ("SB3 PPO, 8 envs, Track-v0", r["sb3_ppo_steps_per_s"], "steps/s"),
            ("  share of wall time in the env", 100 * r["sb3_ppo_env_share"], "%"),
        ]
    print(f"quadgym {quadgym.__version__}, {t} threads, SIMD {_core._simd_level()}")
    for name, value, unit in rows:
        text = f"{value:,.2f}" if unit in ("x", "%") else f"{value:,.0f}"
        print(f"{name:<44} {text:>14} {unit}")
    if args.json:
        with open(args.json, "w") as fh:
            json.dump(r, fh, indent=2)


if __name__ == "__main__":
    main()
