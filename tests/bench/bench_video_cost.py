"""The cost of gymnasium's ``RecordVideo`` on a training run: ``python tests/bench/bench_video_cost.py``
(after ``make py-develop``; needs ``quadgym[sb3,video]``).

stable-baselines3 PPO (its defaults, CPU) trains on one ``quadgym/Track-v0`` env for ``--steps`` env steps, twice
per pair: as is, and with the env wrapped in ``RecordVideo`` (``render_mode="rgb_array"``, 320×240) filming one
episode in every ``--every`` (``episode_trigger=lambda e: e % every == 0``). The two kinds alternate, ``--pairs``
times. Prints the median wall time of each, the videos written and the recorded frames, and the share of the
filmed run's wall time that the filming took: (filmed − plain) / filmed.
"""

from __future__ import annotations

import argparse
import json
import statistics
import tempfile
import time
from pathlib import Path

import gymnasium as gym
import quadgym  # noqa: F401  (registers the ids)


def train(steps: int, every: int | None, folder: Path) -> tuple[float, int, int]:
    """Wall seconds of one PPO run; with ``every``, also the videos written and their frames."""
    import imageio_ffmpeg
    from stable_baselines3 import PPO

    env = gym.make("quadgym/Track-v0", **({"render_mode": "rgb_array"} if every else {}))
    if every:
        env = gym.wrappers.RecordVideo(env, str(folder), episode_trigger=lambda e: e % every == 0, disable_logger=True)
    model = PPO("MlpPolicy", env, seed=0, device="cpu", verbose=0)
    start = time.perf_counter()
    model.learn(total_timesteps=steps)
    env.close()
    wall = time.perf_counter() - start
    videos = sorted(folder.glob("*.mp4")) if every else []
    frames = sum(imageio_ffmpeg.count_frames_and_secs(str(v))[0] for v in videos)
    return wall, len(videos), frames


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--steps", type=int, default=20_000)
    p.add_argument("--every", type=int, default=10, help="film one episode in this many")
    p.add_argument("--pairs", type=int, default=3)
    p.add_argument("--json", help="also write the figures here")
    a = p.parse_args()
    plain, filmed, videos, frames = [], [], 0, 0
    with tempfile.TemporaryDirectory() as tmp:
        for k in range(a.pairs):
            order = (None, a.every) if k % 2 == 0 else (a.every, None)
            for every in order:
                wall, n, f = train(a.steps, every, Path(tmp) / f"run-{k}-{every}")
                (filmed if every else plain).append(wall)
                if every:
                    videos, frames = n, f
    r = {
        "steps": a.steps,
        "every": a.every,
        "plain_secs": statistics.median(plain),
        "filmed_secs": statistics.median(filmed),
        "videos": videos,
        "recorded_frames": frames,
    }
    r["video_share"] = (r["filmed_secs"] - r["plain_secs"]) / r["filmed_secs"]
    print(f"PPO on Track-v0, {a.steps} steps, one episode filmed in {a.every}, medians of {a.pairs} pairs")
    print(f"  plain                  {r['plain_secs']:8.2f} s")
    print(f"  with RecordVideo       {r['filmed_secs']:8.2f} s   ({videos} videos, {frames} frames)")
    print(f"  share of the wall time {100 * r['video_share']:8.1f} %")
    if a.json:
        Path(a.json).write_text(json.dumps(r, indent=2))


if __name__ == "__main__":
    main()
