"""A bare step loop for instruction counting: ``python tests/bench/step_loop.py N`` steps ``quadgym/Hover-v0``
(1 ms control, zero actions, through ``gymnasium.make``) N times.

Run it under ``valgrind --tool=callgrind`` with N = 0 and N = 20000; the difference of the two totals divided by
20000 is the cost of one step, repeatable to the instruction, unlike wall time on a shared VM.
"""

from __future__ import annotations

import sys

import gymnasium as gym
import numpy as np
import quadgym  # noqa: F401  (registers the ids)


def main() -> None:
    steps = int(sys.argv[1]) if len(sys.argv) > 1 else 20_000
    env = gym.make("quadgym/Hover-v0", physics_dt_secs=0.001, control_decimation=1, episode_secs=1000.0)
    env.reset(seed=0)
    action = np.zeros(4, dtype=np.float32)
    for _ in range(steps):
        env.step(action)


if __name__ == "__main__":
    main()
