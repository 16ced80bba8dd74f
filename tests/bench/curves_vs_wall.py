"""Learning curves against wall time, several trainings in one plot.

    python tests/bench/curves_vs_wall.py OUT.svg LABEL=CURVE.csv [LABEL=CURVE.csv ...]

Each CSV is a learning curve as ``quadgym-compare`` (``curves/``) or ``tests/bench/time_to_fly.py --curves``
write it (``timesteps, episode_return, episode_length, wall_secs`` per finished training episode). The plot draws
the moving mean of 20 episode returns against log10 of the wall time since the start of training, with quadgym's
own plotter (``quadgym._core.plot_lines``).
"""

from __future__ import annotations

import argparse
import csv

import numpy as np
from quadgym import _core

WINDOW = 20


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("out")
    p.add_argument("curves", nargs="+", metavar="LABEL=CURVE.csv")
    p.add_argument("--title", default="learning curves against wall time (moving mean of 20 episode returns)")
    args = p.parse_args()
    series = []
    for item in args.curves:
        label, sep, path = item.partition("=")
        if not sep:
            p.error(f"expected LABEL=CURVE.csv, got {item!r}")
        with open(path, newline="") as fh:
            rows = list(csv.DictReader(fh))
        if len(rows) < WINDOW:
            p.error(f"{path}: {len(rows)} episodes, fewer than the {WINDOW} of the moving mean")
        wall = np.array([float(r["wall_secs"]) for r in rows])
        ret = np.array([float(r["episode_return"]) for r in rows])
        order = np.argsort(wall, kind="stable")
        smooth = np.convolve(ret[order], np.ones(WINDOW) / WINDOW, mode="valid")
        series.append((label, np.log10(np.maximum(wall[order][WINDOW - 1 :], 1e-3)), smooth))
    _core.plot_lines(args.out, args.title, "log10(wall time since the start of training / 1 s)", "return", series)
    print(f"wrote {args.out}")


if __name__ == "__main__":
    main()
