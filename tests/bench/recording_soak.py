"""The recording soak: ``python tests/bench/recording_soak.py [--episodes 10000]`` (after ``make py-develop``).

Records ``--episodes`` short episodes of ``quadgym/Track-v0`` (``--steps`` control steps each, zero actions) into
one MCAP file and one rrd file through ``RecordEpisode``, sampling the process's resident set size and both files'
sizes as it goes; at the end it reads both files back and checks that every episode is there, whole. Prints the
curve (episodes, RSS MiB, MCAP MiB, rrd MiB, seconds) and the summary.
"""

from __future__ import annotations

import argparse
import tempfile
import time
from pathlib import Path

import gymnasium as gym
import numpy as np
import quadgym  # noqa: F401  (registers the ids)
from quadgym.logs import read_mcap, read_rrd
from quadgym.wrappers import RecordEpisode
from rss_long_run import rss_mib  # this folder's memory probe (the script's folder is on sys.path)


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--episodes", type=int, default=10_000)
    p.add_argument("--steps", type=int, default=20)
    p.add_argument("--samples", type=int, default=10)
    p.add_argument("--out", default=None, help="folder for the files (default: a temporary one)")
    p.add_argument("--only", choices=("mcap", "rrd"), default=None, help="record to one of the two files only")
    a = p.parse_args()
    out = Path(a.out or tempfile.mkdtemp(prefix="quadgym-soak-"))
    out.mkdir(parents=True, exist_ok=True)
    mcap, rrd = out / "soak.mcap", out / "soak.rrd"
    targets = {"mcap": str(mcap), "rrd": str(rrd)}
    if a.only:
        targets = {a.only: targets[a.only]}
    env = RecordEpisode(gym.make("quadgym/Track-v0", max_episode_steps=a.steps), **targets)
    zero = np.zeros(4, dtype=np.float32)
    every = max(1, a.episodes // a.samples)
    start = time.perf_counter()
    rows = []
    env.reset(seed=0)
    for k in range(1, a.episodes + 1):
        while True:
            _, _, terminated, truncated, _ = env.step(zero)
            if terminated or truncated:
                break
        if k < a.episodes:
            env.reset()
        if k % every == 0 or k == a.episodes:
            size = lambda f: f.stat().st_size / 2**20 if f.exists() else 0.0  # noqa: E731
            rows.append((k, rss_mib(), size(mcap), size(rrd), time.perf_counter() - start))
    env.close()
    print("episodes,rss_mib,mcap_mib,rrd_mib,elapsed_s")
    for r in rows:
        print(f"{r[0]},{r[1]:.1f},{r[2]:.2f},{r[3]:.2f},{r[4]:.1f}")
    whole = episodes = recordings = 0
    read_secs = {"mcap": 0.0, "rrd": 0.0}
    if "mcap" in targets:
        t = time.perf_counter()
        state = read_mcap(mcap)["/quadgym/state"]
        read_secs["mcap"] = time.perf_counter() - t
        ids, counts = np.unique(state["episode"].astype(int), return_counts=True)
        whole, episodes = int((counts == a.steps + 1).sum()), len(ids)
    if "rrd" in targets:
        t = time.perf_counter()
        contents = read_rrd(rrd)
        read_secs["rrd"] = time.perf_counter() - t
        recordings = sum(len(e["/errors"]["step"]) == a.steps + 1 for e in contents.values())
    first, last = rows[0], rows[-1]
    print(
        f"# {a.episodes} episodes: RSS {first[1]:.1f} -> {last[1]:.1f} MiB (growth {last[1] - first[1]:+.1f} MiB "
        f"after the first sample); MCAP {last[2]:.1f} MiB ({1024 * last[2] / a.episodes:.1f} KiB/episode), rrd "
        f"{last[3]:.1f} MiB ({1024 * last[3] / a.episodes:.1f} KiB/episode); read back: {whole} whole episodes "
        f"of {episodes} in the MCAP ({read_secs['mcap']:.0f} s), {recordings} whole recordings in the rrd "
        f"({read_secs['rrd']:.0f} s); recording took {last[4]:.0f} s"
    )


if __name__ == "__main__":
    main()
