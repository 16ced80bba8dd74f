"""Time to fly: ``OPENBLAS_NUM_THREADS=1 python tests/bench/time_to_fly.py [--backend fast|sb3|native]``.

Trains PPO on growing budgets and reports, per milestone, the first budget whose policy meets it and that
training's wall time (training only, from its start; evaluation is not counted). ``--backend fast`` (the default)
is skrl's PPO (``quadgym.train.fast.train_ppo``, its default settings, 256 envs); ``--backend sb3`` is
stable-baselines3's PPO as ``quadgym-compare`` trains it (``quadgym.train.compare.train``, 8 envs). Seed 0, CPU only.
The milestones:

- ``Hover-v0``: the policy holds within 5 cm of the target for the last 5 s of every one of 10 evaluation
  episodes (seeds 10000-10009);
- ``Track-v0``: at least 9 of the 10 held-out references (seeds 10000-10009) succeed, with the comparison's
  success definition (``quadgym.train.compare``: the episode runs to its end without a termination and stays within
  0.5 m of the reference).

``--backend native`` (the Rust learner, ``quadgym.train.native.train_ppo``, its defaults: 64 envs) trains once per
milestone up to the largest budget and evaluates the policy every ``--eval-every`` env steps from inside the run
(the evaluation's time is not counted): nothing in a native run depends on its budget but the number of updates, so
the policy after ``k`` updates is that of a ``k``-update training, and the milestone's time is that of the first
evaluation that meets it.

For the other backends each budget is a separate training from scratch, so a milestone's time is that of the
smallest budget tried that meets it (an upper bound on the time to the milestone within one longer run). Also
printed: the training throughput and the env's share of the training wall time (the fast and native backends
time their env calls; SB3's share is measured by ``tests/bench/bench_env.py --sb3``). ``--curves DIR`` writes each
training's learning curve as CSV (``timesteps, episode_return, episode_length, wall_secs``) for
``tests/bench/curves_vs_wall.py``.
"""

from __future__ import annotations

import argparse
import csv
import json
import tempfile
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np
import quadgym  # noqa: F401  (registers the ids)
from quadgym.train import compare
from quadgym.train.fast import FastPPO, train_ppo

HOVER_TOLERANCE_M = 0.05
HOVER_WINDOW_SECS = 5.0
EVAL_SEEDS = [10_000 + i for i in range(10)]


def hover_passes(policy: Any) -> int:
    """Episodes (of 10) that run to their end and hold within 5 cm over their last 5 s."""
    passed = 0
    with gym.make("quadgym/Hover-v0") as env:
        # Hover-v0 controls at 100 Hz (the options' default control rate).
        window = round(HOVER_WINDOW_SECS / 0.01)
        for seed in EVAL_SEEDS:
            obs, _ = env.reset(seed=seed)
            errors, done, terminated = [], False, False
            while not done:
                obs, _, terminated, truncated, _ = env.step(policy.predict(obs)[0])
                errors.append(float(np.linalg.norm(obs[:3])))
                done = terminated or truncated
            passed += int(not terminated and max(errors[-window:]) <= HOVER_TOLERANCE_M)
    return passed


def track_successes(policy: Any) -> int:
    """Held-out references (of 10) that succeed by the comparison's definition."""
    ok = 0
    with gym.make("quadgym/Track-v0", action_mode="thrust_accel") as env:
        for seed in EVAL_SEEDS:
            result = compare.rollout(env, lambda o: policy.predict(o)[0], seed)
            episode = compare._episode("fast", "heldout", seed, result)
            ok += int(episode.metrics["success"] == 1.0)
    return ok


def train(
    backend: str, env_id: str, budget: int, n_envs: int, seed: int, kwargs: dict[str, Any], settings: Any = None
) -> Any:
    """(policy with ``predict``, curve, training wall secs, env secs or NaN); ``settings``: the fast backend's
    :class:`FastPPO` (None: its defaults)."""
    if backend == "fast":
        t = train_ppo(env_id, budget, n_envs, seed, kwargs, settings=settings)
        return t, t.curve, t.wall_secs, t.env_secs
    with tempfile.TemporaryDirectory() as out:
        t = compare.train("ppo", budget, n_envs, seed, kwargs, Path(out), env_id=env_id)
    model = t.model

    class Deterministic:  # the comparison evaluates SB3's policies with their deterministic action
        def predict(self, observation: Any) -> Any:
            return model.predict(observation, deterministic=True)

    return Deterministic(), t.curve, t.wall_secs, float("nan")


def native_milestone(
    env_id: str,
    kwargs: dict[str, Any],
    budget: int,
    n_envs: int,
    every: int,
    seed: int,
    score: Any,
    needed: int,
    settings: dict[str, Any],
) -> list[dict[str, Any]]:
    """The native learner's evaluations (``budget_steps``, ``train_secs``, ``passed``, ...) up to the first that
    meets the milestone, in one run of at most ``budget`` steps (the last update's policy evaluated too)."""
    from quadgym.train.native import train_ppo as native_train

    tried: list[dict[str, Any]] = []
    next_eval = [every]

    class MetError(Exception):
        """Stops the run at the first evaluation that meets the milestone."""

    def evaluate(done: int, secs: float, policy: Any) -> bool:
        passed = score(policy)
        tried.append({"budget_steps": done, "train_secs": secs, "steps_per_s": done / secs, "passed": passed})
        print(f"  {done:>9,} steps, {secs:5.2f} s of training: {passed}/10")
        return passed >= needed

    def on_update(done: int, secs: float, policy: Any) -> None:
        if done >= next_eval[0]:
            next_eval[0] += every
            if evaluate(done, secs, policy):
                raise MetError

    try:
        t = native_train(env_id, budget, n_envs, seed, kwargs, progress=False, on_update=on_update, **settings)
    except MetError:
        return tried
    evaluate(t.steps_done, t.wall_secs, t)
    tried[-1]["env_share"] = t.env_secs / t.wall_secs
    return tried


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--backend", choices=("fast", "sb3", "native"), default="fast")
    p.add_argument("--eval-every", type=int, default=65_536, help="native: env steps between evaluations")
    p.add_argument("--n-envs", type=int, help="default: 256 (fast), 8 (sb3), 64 (native)")
    p.add_argument("--curves", type=Path, help="write each training's learning curve here")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--hover-budgets", type=int, nargs="+", default=[250_000, 500_000, 1_000_000, 2_000_000])
    p.add_argument("--track-budgets", type=int, nargs="+", default=[500_000, 1_000_000, 2_000_000])
    p.add_argument("--only", choices=("hover", "track"), help="run one milestone")
    p.add_argument("--json", help="also write the results to this file")
    p.add_argument("--epochs", type=int, help="fast, native: PPO epochs per update (default: FastPPO's)")
    p.add_argument("--minibatches", type=int, help="fast: minibatches per epoch (default: FastPPO's)")
    p.add_argument("--rollout-steps", type=int, help="fast: steps per env between updates (default: FastPPO's)")
    args = p.parse_args()
    if args.backend == "native":
        from quadgym.train.native import DEFAULT_N_ENVS

        n_envs = args.n_envs or DEFAULT_N_ENVS
    else:
        n_envs = args.n_envs or compare.DEFAULT_N_ENVS[args.backend]
    changed = {
        k: v
        for k, v in (("epochs", args.epochs), ("minibatches", args.minibatches), ("rollout_steps", args.rollout_steps))
        if v is not None
    }
    settings = FastPPO(**changed) if changed else None
    results: dict[str, Any] = {"backend": args.backend, "n_envs": n_envs, "settings": changed}
    for name, env_id, budgets, score, needed in (
        ("hover", "quadgym/Hover-v0", args.hover_budgets, hover_passes, 10),
        ("track", "quadgym/Track-v0", args.track_budgets, track_successes, 9),
    ):
        if args.only not in (None, name):
            continue
        kwargs = {"action_mode": "thrust_accel"} if name == "track" else {}
        tried = []
        if args.backend == "native":
            tried = native_milestone(
                env_id, kwargs, max(budgets), n_envs, args.eval_every, args.seed, score, needed, changed
            )
            budgets = []
        for budget in budgets:
            policy, curve, wall, env_secs = train(args.backend, env_id, budget, n_envs, args.seed, kwargs, settings)
            s = score(policy)
            row = {
                "budget_steps": budget,
                "train_secs": wall,
                "steps_per_s": budget / wall,
                "env_share": env_secs / wall,
                "passed": s,
            }
            if args.curves is not None:
                args.curves.mkdir(parents=True, exist_ok=True)
                with (args.curves / f"{args.backend}-{name}-{budget}.csv").open("w", newline="") as fh:
                    w = csv.writer(fh)
                    w.writerow(["timesteps", "episode_return", "episode_length", "wall_secs"])
                    w.writerows(curve)
            tried.append(row)
            share = "n/a" if np.isnan(row["env_share"]) else f"{100 * row['env_share']:4.1f} %"
            print(
                f"{name}: {budget:>9,} steps in {wall:6.1f} s ({row['steps_per_s']:>9,.0f} steps/s, env {share}):"
                f" {s}/10 {'passed' if name == 'hover' else 'succeeded'}"
            )
            if s >= needed:
                break
        met = [r for r in tried if r["passed"] >= needed]
        results[name] = {"tried": tried, "milestone": met[0] if met else None}
        print(
            f"{name} milestone: "
            + (f"{met[0]['train_secs']:.1f} s of training ({met[0]['budget_steps']:,} steps)" if met else "not met")
        )
    if args.json:
        with open(args.json, "w") as fh:
            json.dump(results, fh, indent=2)


if __name__ == "__main__":
    main()
