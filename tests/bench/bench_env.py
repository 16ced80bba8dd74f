"""Environment throughput: ``python tests/bench/bench_env.py`` (after ``make py-develop``).

The cases of the env-core redesign issue, all with the reduced model, random actions in [-0.05, 0.05], 2 threads
and ``quadgym/Hover-v0`` unless a case names another id; the numpy and raw-batch rows run in the same invocation
as the rows they are compared with:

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

Each row runs in a fresh Python process of its own, ``--repeat`` times (3 by default), the rows taken in turn
(row 1, row 2, ..., row 1, row 2, ...), and the median is reported. On this project's 2-core machines one
process running every row in sequence read the same build up to 25 % apart from one process to the next, the
slow row moving from run to run; rows in fresh processes agree to within a few per cent. ``--in-process``
runs every row once in this process, as the script did before. ``--baseline DIR`` times another build too (its
``quadgym`` package in ``DIR``, as ``pip install --target`` or an unpacked wheel leaves it), each run of a row
paired with one of that build in alternating order, and prints each row's change.

The numpy model below exists only as this benchmark's reference; quadgym itself never runs dynamics in Python.
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import time
from collections.abc import Callable
from pathlib import Path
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


def cases(t: int, n: int, single_steps: int) -> dict[str, Callable[[], float]]:
    """Every row, by name: a call that times it once and returns its rate."""
    return {
        "vector_1ms": lambda: bench_vector("quadgym/Hover-v0", 1024, n, t, **FAST),
        "raw_batch": lambda: _core._bench_raw_batch(1024, n * 5, t),
        "numpy_1024": lambda: bench_numpy(1024, 500),
        "numpy_single": lambda: bench_numpy(None, 20_000),
        "vector_default": lambda: bench_vector("quadgym/Hover-v0", 1024, n // 4, t),
        "track_1ms": lambda: bench_vector("quadgym/Track-v0", 1024, n, t, **FAST),
        "residual_default": lambda: bench_vector("quadgym/Hover-v0", 1024, n // 8, t, action_mode="residual"),
        "single": lambda: bench_single(single_steps),
    }


def in_fresh_processes(
    names: list[str], repeat: int, argv: list[str], baseline: str | None = None
) -> tuple[dict[str, Any], dict[str, Any]]:
    """The median of ``repeat`` runs of each row, each run a fresh process, the rows taken in turn; with
    ``baseline`` (a folder holding another build's ``quadgym`` package) each run of a row is paired with one of
    that build, the order alternating, so that both builds of a row meet the same machine."""
    runs: dict[str, list[float]] = {name: [] for name in names}
    base: dict[str, list[float]] = {name: [] for name in names}

    def once(name: str, pythonpath: str | None) -> float:
        env = dict(os.environ)
        if pythonpath is not None:
            env["PYTHONPATH"] = os.pathsep.join(p for p in (pythonpath, env.get("PYTHONPATH")) if p)
        cmd = [sys.executable, __file__, *argv, "--row", name]
        out = subprocess.run(cmd, check=True, capture_output=True, text=True, env=env)
        return float(out.stdout.strip().splitlines()[-1])

    for k in range(repeat):
        for name in names:
            if baseline is None:
                runs[name].append(once(name, None))
                continue
            for which in ("this", "base") if k % 2 == 0 else ("base", "this"):
                (runs if which == "this" else base)[name].append(once(name, None if which == "this" else baseline))
    median: dict[str, Any] = {name: statistics.median(rates) for name, rates in runs.items()}
    median["runs"] = runs
    paired: dict[str, Any] = {name: statistics.median(rates) for name, rates in base.items() if rates}
    if paired:
        paired["runs"] = base
    return median, paired


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--single-steps", type=int, default=200_000)
    p.add_argument("--vector-steps", type=int, default=2_000)
    p.add_argument("--threads", type=int, default=2)
    p.add_argument("--repeat", type=int, default=3, help="fresh processes per row; the median is reported")
    p.add_argument("--in-process", action="store_true", help="every row once, in this process")
    p.add_argument(
        "--baseline",
        metavar="DIR",
        help="also time another build, whose quadgym package is in DIR, each run paired with one of this build",
    )
    p.add_argument("--row", help=argparse.SUPPRESS)  # one row, printed: what each fresh process runs
    p.add_argument("--sb3", action="store_true", help="also time SB3 PPO for 100 k steps (needs quadgym[sb3])")
    p.add_argument("--json", help="also write the results to this file")
    args = p.parse_args()
    if args.repeat < 1:
        p.error(f"--repeat must be at least 1, got {args.repeat}")
    t, n = args.threads, args.vector_steps
    table = cases(t, n, args.single_steps)
    if args.row is not None:
        if args.row not in table:
            p.error(f"--row must be one of {', '.join(table)}, got {args.row!r}")
        print(table[args.row]())
        return
    r: dict[str, Any] = {"threads": t}
    if args.in_process:
        r.update({name: case() for name, case in table.items()})
    else:
        argv = ["--threads", str(t), "--vector-steps", str(n), "--single-steps", str(args.single_steps)]
        if args.baseline is not None and not (Path(args.baseline) / "quadgym" / "__init__.py").is_file():
            p.error(f"--baseline {args.baseline!r} holds no quadgym package (no quadgym/__init__.py)")
        median, base = in_fresh_processes(list(table), args.repeat, argv, args.baseline)
        r.update(median)
        r["repeat"] = args.repeat
        if base:
            r["baseline"] = {"dir": args.baseline, **base}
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
    how = "in this process" if args.in_process else f"median of {args.repeat} fresh processes per row"
    print(f"quadgym {quadgym.__version__}, {t} threads, SIMD {_core._simd_level()}, {how}")
    for name, value, unit in rows:
        text = f"{value:,.2f}" if unit in ("x", "%") else f"{value:,.0f}"
        print(f"{name:<44} {text:>14} {unit}")
    if "baseline" in r:
        print(f"against the build in {args.baseline} (paired runs, the same medians):")
        for name in table:
            print(f"{name:<44} {100 * (r[name] / r['baseline'][name] - 1):>+13.1f} %")
    if args.json:
        with open(args.json, "w") as fh:
            json.dump(r, fh, indent=2)


if __name__ == "__main__":
    main()
