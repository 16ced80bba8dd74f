"""Frames per second of ``render()``: ``python tests/bench/bench_render.py`` (after ``make py-develop``).

One env (``quadgym/Hover-v0``, ``render_mode="rgb_array"``), the frame drawn from the state after a reset, at
320×240 and 640×480; each row is the median of 5 runs of 300 frames. A frame is drawn on the calling thread (one
core). The last row is the env's step rate without a render mode, for comparison with ``bench_env.py``'s single row.
"""

from __future__ import annotations

import argparse
import json
import statistics
import time

import gymnasium as gym
import numpy as np
import quadgym  # registers the ids


def fps(width: int, height: int, frames: int) -> float:
    env = gym.make("quadgym/Hover-v0", render_mode="rgb_array", render_width_px=width, render_height_px=height)
    env.reset(seed=0)
    env.render()
    start = time.perf_counter()
    for _ in range(frames):
        env.render()
    rate = frames / (time.perf_counter() - start)
    env.close()
    return rate


def steps_without_rendering(steps: int) -> float:
    env = gym.make("quadgym/Hover-v0")
    env.reset(seed=0)
    a = np.zeros(4, np.float32)
    start = time.perf_counter()
    for _ in range(steps):
        _, _, terminated, truncated, _ = env.step(a)
        if terminated or truncated:
            env.reset()
    return steps / (time.perf_counter() - start)


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--frames", type=int, default=300)
    p.add_argument("--json", help="write the figures to this file")
    args = p.parse_args()
    out = {
        "fps_320x240": statistics.median(fps(320, 240, args.frames) for _ in range(5)),
        "fps_640x480": statistics.median(fps(640, 480, args.frames) for _ in range(5)),
        "steps_per_sec_render_mode_none": statistics.median(steps_without_rendering(20_000) for _ in range(5)),
    }
    print(f"quadgym {quadgym.__version__}")
    print(f"render() 320x240                    {out['fps_320x240']:10,.0f} frames/s")
    print(f"render() 640x480                    {out['fps_640x480']:10,.0f} frames/s")
    print(f"step, render_mode=None              {out['steps_per_sec_render_mode_none']:10,.0f} steps/s")
    if args.json:
        with open(args.json, "w") as f:
            json.dump(out, f, indent=2)


if __name__ == "__main__":
    main()
