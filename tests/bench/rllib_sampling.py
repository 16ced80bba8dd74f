"""Sampling throughput of RLlib's EnvRunners on quadgym, beside SB3 and the raw native batch.

    OPENBLAS_NUM_THREADS=1 RAY_ENABLE_WINDOWS_OR_OSX_CLUSTER=0 python tests/bench/rllib_sampling.py

On ``quadgym/Track-v0`` (``action_mode="thrust_accel"``), each case collects env steps with a fresh (untrained)
policy and reports env-steps/s (the best of ``--repeats`` timed rounds after one warm-up round):

- ``rllib K×N``: PPO's ``K`` EnvRunners (one CPU each, ``N`` native envs each, ``quadgym.train.rllib``), all sampling
  at once (``EnvRunner.sample``, exploration on; module inference in torch, quadgym's columnar connectors, episode
  bookkeeping); ``default connectors``: the same with RLlib's default connector pipelines
  (``columnar_connectors=False``);
- ``sb3 8``: stable-baselines3 PPO's policy (``predict``) and ``QuadgymVecEnv`` with 8 envs, the loop that its
  ``collect_rollouts`` runs;
- ``raw make_vec N``: ``gym.make_vec`` on the native batch with random actions from numpy (no policy).
"""

from __future__ import annotations

import argparse
import time
from typing import Any

import gymnasium as gym
import numpy as np
import quadgym  # noqa: F401  (registers the ids)

ENV = "quadgym/Track-v0"
KWARGS = {"action_mode": "thrust_accel"}


def best_rate(run: Any, steps: int, repeats: int) -> float:
    run()  # warm-up
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        done = run()
        times.append(time.perf_counter() - t0)
    return (done or steps) / min(times)


def rllib_rate(runners: int, envs: int, steps_per_runner: int, repeats: int, columnar: bool = True) -> float:
    import ray
    from quadgym.train.rllib import algorithm_config

    ray.init(num_cpus=max(2, runners), include_dashboard=False, log_to_driver=False)
    try:
        algo = algorithm_config(
            "ppo", ENV, env_runners=runners, envs_per_runner=envs, env_kwargs=KWARGS, columnar_connectors=columnar
        ).build_algo()

        def run() -> int:
            counts = algo.env_runner_group.foreach_env_runner(
                lambda r: sum(len(e) for e in r.sample(num_timesteps=steps_per_runner)), local_env_runner=False
            )
            return int(sum(counts))

        rate = best_rate(run, runners * steps_per_runner, repeats)
        algo.stop()
        return rate
    finally:
        ray.shutdown()


def sb3_rate(steps: int, repeats: int) -> float:
    from quadgym.sb3 import QuadgymVecEnv
    from stable_baselines3 import PPO

    venv = QuadgymVecEnv(ENV, num_envs=8, seed=0, **KWARGS)
    model = PPO("MlpPolicy", venv, device="cpu", seed=0)
    obs = venv.reset()

    def run() -> int:
        nonlocal obs
        for _ in range(steps // 8):
            actions, _ = model.predict(obs)
            obs, *_ = venv.step(actions)
        return steps

    rate = best_rate(run, steps, repeats)
    venv.close()
    return rate


def raw_rate(envs: int, steps: int, repeats: int) -> float:
    env = gym.make_vec(ENV, num_envs=envs, vectorization_mode="vector_entry_point", threads=1, **KWARGS)
    env.reset(seed=0)
    rng = np.random.default_rng(0)
    actions = rng.uniform(-1, 1, (steps // envs, envs, env.single_action_space.shape[0]))

    def run() -> int:
        for a in actions:
            env.step(a)
        return steps

    rate = best_rate(run, steps, repeats)
    env.close()
    return rate


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--steps", type=int, default=32_768, help="env steps per round (rllib: per runner)")
    p.add_argument("--repeats", type=int, default=3)
    args = p.parse_args()
    rows = [
        ("rllib 1×64", lambda: rllib_rate(1, 64, args.steps, args.repeats)),
        ("rllib 1×64, default connectors", lambda: rllib_rate(1, 64, args.steps, args.repeats, columnar=False)),
        ("rllib 2×64", lambda: rllib_rate(2, 64, args.steps, args.repeats)),
        ("sb3 8", lambda: sb3_rate(args.steps // 4, args.repeats)),
        ("raw make_vec 64", lambda: raw_rate(64, args.steps * 4, args.repeats)),
    ]
    print("| case | env-steps/s |")
    print("|---|---|")
    for name, fn in rows:
        print(f"| {name} | {fn():,.0f} |", flush=True)


if __name__ == "__main__":
    main()
