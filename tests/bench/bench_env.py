"""Environment throughput: ``python tests/bench/bench_env.py`` (after ``make py-develop``).

Measures env steps/s with physics dt = control dt = 1 ms, reduced model, random actions:
- one env through ``gymnasium.make`` (with gymnasium's default wrappers);
- ``gymnasium.make_vec`` with 1024 envs (the native VectorEnv);
- env-core's raw ``BatchSimulator`` with 1024 envs (physics only, no task), for the binding overhead;
- a plain-numpy implementation of the same reduced model (RK4), single and batched over 1024, in the same run.

The numpy model below exists only as this benchmark's reference; quadgym itself never runs dynamics in Python.
"""

from __future__ import annotations

import argparse
import json
import time

import gymnasium as gym
import numpy as np
import quadgym
from quadgym import _core

KW = {"physics_dt": 0.001, "control_decimation": 1, "action_mode": "thrust_accel", "episode_secs": 10.0}


def bench_single(steps: int) -> float:
    env = gym.make("quadgym/Hover-v0", **KW)
    env.reset(seed=0)
    actions = np.random.default_rng(0).uniform(-0.05, 0.05, (steps, 4)).astype(np.float32)
    start = time.perf_counter()
    for a in actions:
        _, _, terminated, truncated, _ = env.step(a)
        if terminated or truncated:
            env.reset()
    return steps / (time.perf_counter() - start)


def bench_vector(num_envs: int, steps: int, threads: int | None) -> float:
    env = gym.make_vec("quadgym/Hover-v0", num_envs=num_envs, threads=threads, **KW)
    env.reset(seed=0)
    actions = np.random.default_rng(0).uniform(-0.05, 0.05, (8, num_envs, 4)).astype(np.float32)
    start = time.perf_counter()
    for k in range(steps):
        env.step(actions[k % 8])
    return num_envs * steps / (time.perf_counter() - start)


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


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--single-steps", type=int, default=200_000)
    p.add_argument("--vector-steps", type=int, default=2_000)
    p.add_argument("--threads", type=int, default=None)
    p.add_argument("--json", help="also write the results to this file")
    args = p.parse_args()
    threads = quadgym.vector.resolve_threads(args.threads)
    results = {
        "single_env_gymnasium_make_steps_per_s": bench_single(args.single_steps),
        "vector_1024_env_steps_per_s": bench_vector(1024, args.vector_steps, threads),
        "raw_batch_1024_env_steps_per_s": _core._bench_raw_batch(1024, args.vector_steps * 5, threads),
        "numpy_single_steps_per_s": bench_numpy(None, 20_000),
        "numpy_1024_env_steps_per_s": bench_numpy(1024, 500),
        "threads": threads,
    }
    r = results
    print(f"single env (gymnasium.make):       {r['single_env_gymnasium_make_steps_per_s']:>14,.0f} steps/s")
    print(f"make_vec, 1024 envs:               {r['vector_1024_env_steps_per_s']:>14,.0f} env-steps/s")
    print(f"env-core raw batch, 1024 envs:     {r['raw_batch_1024_env_steps_per_s']:>14,.0f} env-steps/s")
    print(f"plain numpy, single:               {r['numpy_single_steps_per_s']:>14,.0f} steps/s")
    print(f"plain numpy, 1024 batched:         {r['numpy_1024_env_steps_per_s']:>14,.0f} env-steps/s")
    single_ratio = r["single_env_gymnasium_make_steps_per_s"] / r["numpy_single_steps_per_s"]
    batch_ratio = r["vector_1024_env_steps_per_s"] / r["numpy_1024_env_steps_per_s"]
    print(f"ratio single (quadgym / numpy):    {single_ratio:>14.1f} x")
    print(f"ratio 1024 (quadgym / numpy):      {batch_ratio:>14.1f} x")
    overhead = 1 - r["vector_1024_env_steps_per_s"] / r["raw_batch_1024_env_steps_per_s"]
    print(f"vector env vs raw physics batch:   {100 * overhead:>13.0f} % slower (task, experts' API, Python)")
    if args.json:
        with open(args.json, "w") as fh:
            json.dump(results, fh, indent=2)


if __name__ == "__main__":
    main()
