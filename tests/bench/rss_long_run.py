"""Memory over a long run: ``python tests/bench/rss_long_run.py [--env-steps 100000000]``.

Steps ``gymnasium.make_vec("quadgym/Track-v0", num_envs=1024)`` (control at 100 Hz, Dryden wind, random
references, domain randomisation, episodes of 20 s, so every env resets about 50 times per 10^8 steps) with
random actions, and samples the process's resident set size (VmRSS) as it goes. Prints the curve and writes it
as CSV (``--csv``). Every step's observations and rewards are checked: the count of non-finite values (which the
README's guarantee 3 says is zero) is printed at the end. ``--env-steps 1000000000`` is the reliability soak.
"""

from __future__ import annotations

import argparse
import time

import gymnasium as gym
import numpy as np
import quadgym  # noqa: F401  (registers the ids)


def rss_mib() -> float:
    with open("/proc/self/status") as fh:
        for line in fh:
            if line.startswith("VmRSS:"):
                return int(line.split()[1]) / 1024.0
    return float("nan")


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--env-steps", type=int, default=100_000_000)
    p.add_argument("--num-envs", type=int, default=1024)
    p.add_argument("--samples", type=int, default=20)
    p.add_argument("--csv", default=None)
    args = p.parse_args()
    env = gym.make_vec("quadgym/Track-v0", num_envs=args.num_envs)
    env.reset(seed=0)
    actions = np.random.default_rng(0).uniform(-0.3, 0.3, (16, args.num_envs, 4)).astype(np.float32)
    steps = args.env_steps // args.num_envs
    every = max(1, steps // args.samples)
    rows = [(0, rss_mib(), 0.0)]
    start = time.perf_counter()
    non_finite = 0
    episodes = 0
    for k in range(1, steps + 1):
        obs, rewards, terminated, truncated, _ = env.step(actions[k % 16])
        non_finite += int(obs.size - np.isfinite(obs).sum()) + int(rewards.size - np.isfinite(rewards).sum())
        episodes += int(terminated.sum() + truncated.sum())
        if k % every == 0 or k == steps:
            rows.append((k * args.num_envs, rss_mib(), time.perf_counter() - start))
    print("env_steps,rss_mib,elapsed_s")
    for r in rows:
        print(f"{r[0]},{r[1]:.1f},{r[2]:.1f}")
    first, last = rows[1][1], rows[-1][1]
    print(
        f"# RSS after the first sample {first:.1f} MiB, at the end {last:.1f} MiB "
        f"(growth {last - first:+.1f} MiB over {rows[-1][0]:,} env steps, {rows[-1][2]:.0f} s)"
    )
    print(f"# {episodes:,} episodes ended; non-finite observations or rewards: {non_finite}")
    if args.csv:
        with open(args.csv, "w") as fh:
            fh.write("env_steps,rss_mib,elapsed_s\n")
            fh.writelines(f"{r[0]},{r[1]:.1f},{r[2]:.1f}\n" for r in rows)


if __name__ == "__main__":
    main()
