"""The fast backend's hyperparameter sweep: ``OPENBLAS_NUM_THREADS=1 python tests/bench/fast_sweep.py``.

Varies one setting at a time around :class:`quadgym.train.fast.FastPPO`'s defaults (and the batch size around 256
envs), trains PPO on ``quadgym/Track-v0`` (``action_mode="thrust_accel"``, seed 0, CPU only) for a fixed budget of
env steps, and evaluates each policy on the 10 held-out references of the comparison (seeds 10000-10009).
Printed per configuration: the training wall time, the training throughput, the held-out successes and the mean
x/y RMSE over the successful episodes. ``--json FILE`` keeps the rows.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
from typing import Any

import gymnasium as gym
import numpy as np
import quadgym  # noqa: F401  (registers the ids)
from quadgym.train import compare
from quadgym.train.fast import FastPPO, train_ppo

EVAL_SEEDS = [10_000 + i for i in range(10)]

#: (label, n_envs, changes to FastPPO's defaults); the first row is the defaults.
GRID: list[tuple[str, int, dict[str, Any]]] = [
    ("defaults", 256, {}),
    ("n_envs=128", 128, {}),
    ("n_envs=512", 512, {}),
    ("n_envs=1024", 1024, {}),
    ("rollout_steps=16", 256, {"rollout_steps": 16}),
    ("rollout_steps=64", 256, {"rollout_steps": 64}),
    ("epochs=2", 256, {"epochs": 2}),
    ("epochs=8", 256, {"epochs": 8}),
    ("minibatches=2", 256, {"minibatches": 2}),
    ("minibatches=8", 256, {"minibatches": 8}),
    ("learning_rate=3e-4", 256, {"learning_rate": 3e-4}),
    ("learning_rate=3e-3", 256, {"learning_rate": 3e-3}),
    ("target_kl=0.016", 256, {"target_kl": 0.016}),
    ("hidden=(128, 128)", 256, {"hidden": (128, 128)}),
]


def evaluate(policy: Any) -> tuple[int, float, float]:
    """(successes of 10, mean RMSE x, mean RMSE y over the successful episodes)."""
    ok, rx, ry = 0, [], []
    with gym.make("quadgym/Track-v0", action_mode="thrust_accel") as env:
        for seed in EVAL_SEEDS:
            result = compare.rollout(env, lambda o: policy.predict(o)[0], seed)
            episode = compare._episode("fast", "heldout", seed, result)
            if episode.metrics["success"] == 1.0:
                ok += 1
                rx.append(episode.metrics["rmse_x_m"])
                ry.append(episode.metrics["rmse_y_m"])
    mean = lambda v: float(np.mean(v)) if v else float("nan")  # noqa: E731
    return ok, mean(rx), mean(ry)


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--steps", type=int, default=1_000_000)
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--only", nargs="+", help="labels of the grid rows to run")
    p.add_argument("--json", help="also write the rows to this file")
    args = p.parse_args()
    rows = []
    print("| setting | train s | steps/s | held-out successes | RMSE x | RMSE y |")
    print("|---|---|---|---|---|---|")
    for label, n_envs, changes in GRID:
        if args.only and label not in args.only:
            continue
        settings = dataclasses.replace(FastPPO(), **changes)
        t = train_ppo("quadgym/Track-v0", args.steps, n_envs, args.seed, {"action_mode": "thrust_accel"}, settings)
        ok, rx, ry = evaluate(t)
        row = {"setting": label, "n_envs": n_envs, **changes, "train_secs": t.wall_secs, "successes": ok}
        row.update({"steps_per_s": args.steps / t.wall_secs, "rmse_x_m": rx, "rmse_y_m": ry})
        rows.append(row)
        print(
            f"| {label} | {t.wall_secs:.1f} | {args.steps / t.wall_secs:,.0f} | {ok}/10 | {1000 * rx:.0f} mm |"
            f" {1000 * ry:.0f} mm |",
            flush=True,
        )
    if args.json:
        with open(args.json, "w") as fh:
            json.dump(rows, fh, indent=2, default=str)


if __name__ == "__main__":
    main()
