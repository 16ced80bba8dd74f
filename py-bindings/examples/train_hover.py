"""Train a hovering policy on the CPU with the fast PPO backend, then fly it.

    python py-bindings/examples/train_hover.py                 # 10^6 env steps: about 11 s of training on 2 cores
    python py-bindings/examples/train_hover.py --steps 16384   # a smoke run (what the test suite runs)

Needs the ``fast`` extra (``pip install 'quadgym[fast]'``: skrl and torch).
"""

from __future__ import annotations

import argparse

import gymnasium as gym
import numpy as np
import quadgym  # noqa: F401  (registers the ids)
from quadgym.train.fast import train_ppo


def main(argv: list[str] | None = None) -> int:
    """Trains, flies 10 evaluation episodes and returns how many stayed within 5 cm of the set point for their last
    5 s (the milestone of the docs' time-to-fly table)."""
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--steps", type=int, default=1_000_000, help="env steps of training")
    p.add_argument("--n-envs", type=int, default=256, help="envs of the native batch")
    p.add_argument("--seed", type=int, default=0)
    args = p.parse_args(argv)

    trained = train_ppo("quadgym/Hover-v0", args.steps, n_envs=args.n_envs, seed=args.seed)
    print(f"trained {args.steps:,} env steps in {trained.wall_secs:.1f} s")
    hovered = 0
    with gym.make("quadgym/Hover-v0") as env:
        for episode in range(10):
            obs, _ = env.reset(seed=10_000 + episode)
            tail = []
            done = False
            while not done:
                action, _ = trained.predict(obs)
                obs, _, terminated, truncated, _ = env.step(action)
                done = terminated or truncated
                if env.unwrapped.time >= 5.0:
                    tail.append(np.linalg.norm(env.unwrapped.state[:3] - env.unwrapped.reference[:3]))
            hovered += int(not terminated and bool(tail) and max(tail) <= 0.05)
    print(f"{hovered} of 10 evaluation episodes held within 5 cm of the set point for their last 5 s")
    return hovered


if __name__ == "__main__":
    main()
