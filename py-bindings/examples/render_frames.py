"""Frames of three moments, drawn by ``render_mode="rgb_array"``: hovering, the paper's arc under its wind
steps (AF-PD-SMC flying), and a crash. The docs' screenshots are these files.

    python py-bindings/examples/render_frames.py                  # writes runs/example-frames/*.png
    python py-bindings/examples/render_frames.py --out docs/images --size 640x480

Writing PNG files needs imageio (``pip install 'quadgym[video]'`` brings it).
"""

from __future__ import annotations

import argparse
from pathlib import Path

import gymnasium as gym
import imageio.v3 as iio
import numpy as np
import quadgym  # noqa: F401  (registers the ids)


def _frame(env_id: str, steps: int, action: np.ndarray, size: tuple[int, int], **kwargs: object) -> np.ndarray:
    """The frame after ``steps`` control steps of ``action`` (or at the step that ends the episode)."""
    width, height = size
    env = gym.make(env_id, render_mode="rgb_array", render_width_px=width, render_height_px=height, **kwargs)
    env.reset(seed=0)
    for _ in range(steps):
        _, _, terminated, truncated, _ = env.step(action)
        if terminated or truncated:
            break
    frame = env.render()
    env.close()
    assert isinstance(frame, np.ndarray)
    return frame


def main(argv: list[str] | None = None) -> list[Path]:
    """Writes ``hover.png``, ``paper_arc_wind.png`` and ``crash.png`` into ``--out`` and returns their paths."""
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--out", type=Path, default=Path("runs/example-frames"))
    p.add_argument("--size", default="640x480", help="WIDTHxHEIGHT in px")
    args = p.parse_args(argv)
    width, height = (int(v) for v in args.size.split("x"))
    args.out.mkdir(parents=True, exist_ok=True)
    frames = {
        # The expert inside `residual` flies when the policy's correction is zero.
        "hover": _frame("quadgym/Hover-v0", 300, np.zeros(4, np.float32), (width, height), action_mode="residual"),
        # 16.5 s into the arc: the first wind step (15 s) is on, and the trail shows the way the wind pushed.
        "paper_arc_wind": _frame(
            "quadgym/PaperArc-v0",
            1650,
            np.zeros(4, np.float32),
            (width, height),
            action_mode="residual",
            render_trail_secs=6.0,
        ),
        # Full roll torque until the tilt limit ends the episode.
        "crash": _frame(
            "quadgym/Hover-v0", 500, np.array([0.0, 1.0, 0.0, 0.0], np.float32), (width, height), render_trail_secs=1.0
        ),
    }
    paths = []
    for name, frame in frames.items():
        path = args.out / f"{name}.png"
        iio.imwrite(path, frame)
        paths.append(path)
    return paths


if __name__ == "__main__":
    for path in main():
        print(path)
