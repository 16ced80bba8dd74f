"""The yaw task's trade-off: ``python tests/bench/yaw_tradeoff.py OUT.png RUN...``.

Each RUN is a ``quadgym-compare`` output folder of the yaw task (``--yaw-weight W``; or of the position task,
drawn as weight 0) with ``stats.csv`` (rliable installed). Per set (held-out references, paper A, paper B) the
figure draws, for every run, the IQM of the yaw RMSE against the IQM of each axis RMSE, with their 95 %
stratified bootstrap intervals as error bars, labelled with the run's weight; the experts of the first run are
drawn as fixed points. The weights are read from each run's ``results.json`` (``env_kwargs.reward_weights.yaw``).
The rows are also printed as a table (weight, set, IQM x/y/z/yaw with intervals).

    quadgym-compare --backend fast --yaw-weight 0.3 --steps 5000000 --seeds 2 --out runs/yaw-0.3
    python tests/bench/yaw_tradeoff.py docs/images/yaw_tradeoff.png runs/yaw-0 runs/yaw-0.1 runs/yaw-0.3
"""

from __future__ import annotations

import argparse
import csv
import json
from pathlib import Path
from typing import Any

AXES = ("rmse_x_m", "rmse_y_m", "rmse_z_m")
SETS = ("heldout", "paper-a", "paper-b")
EXPERTS = ("smc", "a-pd-smc", "af-pd-smc", "pid")


def read(run: Path) -> tuple[float, dict[tuple[str, str, str], dict[str, float]]]:
    """``(yaw weight, {(method, set, metric): estimate, ci_low, ci_high})`` of one comparison folder."""
    meta = json.loads((run / "results.json").read_text())
    weights = meta["env_kwargs"].get("reward_weights") or {}
    rows: dict[tuple[str, str, str], dict[str, float]] = {}
    with (run / "stats.csv").open() as f:
        for r in csv.DictReader(f):
            rows[(r["method"], r["set"], r["metric"])] = {k: float(r[k]) for k in ("estimate", "ci_low", "ci_high")}
    return float(weights.get("yaw", 0.0)), rows


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("out", type=Path)
    p.add_argument("runs", type=Path, nargs="+")
    a = p.parse_args()
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    runs = sorted((read(r) for r in a.runs), key=lambda x: x[0])
    fig, grid = plt.subplots(len(SETS), len(AXES), figsize=(12, 10), squeeze=False)
    curve: dict[tuple[int, int], list[tuple[float, float]]] = {}
    print(f"{'weight':>6} {'set':8} " + " ".join(f"{m:>26}" for m in (*AXES, "rmse_yaw_rad")))
    for i, set_name in enumerate(SETS):
        for weight, rows in runs:
            methods = sorted({m for (m, s, _) in rows if s == set_name and m not in EXPERTS})
            for method in methods:
                cells = [rows.get((method, set_name, m)) for m in (*AXES, "rmse_yaw_rad")]
                text = " ".join(
                    f"{c['estimate'] * 1e3:8.2f} [{c['ci_low'] * 1e3:6.2f}, {c['ci_high'] * 1e3:6.2f}]"
                    if c
                    else " " * 26
                    for c in cells
                )
                print(f"{weight:6g} {set_name:8} {text}  (mm, mrad)")
                yaw = cells[-1]
                for j, cell in enumerate(cells[:-1]):
                    if cell is None or yaw is None:
                        continue
                    ax = grid[i][j]
                    x, y = cell["estimate"] * 1e3, yaw["estimate"] * 1e3
                    ax.errorbar(
                        x,
                        y,
                        xerr=[[x - cell["ci_low"] * 1e3], [cell["ci_high"] * 1e3 - x]],
                        yerr=[[y - yaw["ci_low"] * 1e3], [yaw["ci_high"] * 1e3 - y]],
                        fmt="o",
                        color="tab:blue",
                        capsize=3,
                    )
                    ax.annotate(f"w={weight:g}", (x, y), fontsize=8)
                    curve.setdefault((i, j), []).append((x, y))
        _, first = runs[0]
        for expert, marker in zip(EXPERTS, "sD^v", strict=True):
            yaw_cell = first.get((expert, set_name, "rmse_yaw_rad"))
            for j, metric in enumerate(AXES):
                cell = first.get((expert, set_name, metric))
                if cell is None or yaw_cell is None:
                    continue
                # The experts hold yaw to 1e-12-1e-5 rad: drawn at the axis' floor so that they stay visible.
                grid[i][j].scatter(
                    cell["estimate"] * 1e3, max(yaw_cell["estimate"] * 1e3, 1e-3), marker=marker, label=expert
                )
        for j, metric in enumerate(AXES):
            ax: Any = grid[i][j]
            ax.set_xscale("log")
            ax.set_yscale("log")
            ax.set_xlabel(f"IQM {metric.removeprefix('rmse_').removesuffix('_m')} RMSE (mm)")
            ax.set_ylabel("IQM yaw RMSE (mrad)")
            ax.set_title(set_name)
            ax.grid(True, which="both", alpha=0.3)
    for (i, j), points in curve.items():  # the trade-off curve, in the order of the weights
        grid[i][j].plot(*zip(*points, strict=True), color="tab:blue", alpha=0.5)
    grid[0][0].legend(fontsize=8)
    fig.suptitle("Track-v0 yaw task: yaw weight w against axis RMSE (IQM, 95 % intervals; experts fixed)")
    fig.tight_layout()
    a.out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(a.out, dpi=110)
    print(f"wrote {a.out}")


if __name__ == "__main__":
    main()
