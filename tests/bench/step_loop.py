"""A bare step loop for instruction counting: ``python tests/bench/step_loop.py N`` steps ``quadgym/Hover-v0``
(1 ms control, zero actions, through ``gymnasium.make``) N times; ``python tests/bench/step_loop.py N --vector ID``
steps ``gymnasium.make_vec(ID, num_envs=1024, threads=1)`` instead (1 ms control, ``thrust_accel``, random actions in
[-0.05, 0.05], episodes of 10 s, as ``bench_env.py``'s 1 ms rows).

Run it under ``valgrind --tool=callgrind`` with N = 0 and N = 20000 (the vector loop: N = 20 and N = 120); the
difference of the two totals divided by the difference of the Ns is the cost of one step, repeatable to the
instruction, unlike wall time on a shared VM.
"""

from __future__ import annotations

import argparse

import gymnasium as gym
import numpy as np
import quadgym  # noqa: F401  (registers the ids)


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("steps", type=int, nargs="?", default=20_000)
    p.add_argument("--vector", metavar="ID", help="step a batch of 1024 envs of this id")
    args = p.parse_args()
    if args.vector is None:
        env = gym.make("quadgym/Hover-v0", physics_dt_secs=0.001, control_decimation=1, episode_secs=1000.0)
        env.reset(seed=0)
        action = np.zeros(4, dtype=np.float32)
        for _ in range(args.steps):
            env.step(action)
        return
    fast = {"physics_dt_secs": 0.001, "control_decimation": 1, "action_mode": "thrust_accel", "episode_secs": 10.0}
    batch = gym.make_vec(args.vector, num_envs=1024, threads=1, **fast)
    batch.reset(seed=0)
    actions = np.random.default_rng(0).uniform(-0.05, 0.05, (8, 1024, 4)).astype(np.float32)
    for k in range(args.steps):
        batch.step(actions[k % 8])


if __name__ == "__main__":
    main()
