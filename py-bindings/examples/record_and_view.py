"""Record AF-PD-SMC flying the paper's scenario A, and read the episode back.

    python py-bindings/examples/record_and_view.py
    rerun runs/example-record/arc.rrd                  # the rerun viewer (pip install 'quadgym[rerun]')
    # Foxglove: File > Open local file > runs/example-record/arc.mcap

The files are complete when the ``with`` block ends, also on an exception or Ctrl-C.
"""

from __future__ import annotations

import argparse
from pathlib import Path

import gymnasium as gym
import quadgym
from quadgym.wrappers import RecordEpisode


def main(argv: list[str] | None = None) -> dict[str, int]:
    """Records one episode and returns the number of samples per MCAP topic."""
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--secs", type=float, default=60.0, help="episode length, s (the paper's run is 60 s)")
    p.add_argument("--out", type=Path, default=Path("runs/example-record"))
    args = p.parse_args(argv)
    args.out.mkdir(parents=True, exist_ok=True)
    mcap, rrd = args.out / "arc.mcap", args.out / "arc.rrd"
    env = gym.make("quadgym/PaperArc-v0", action_mode="residual", episode_secs=args.secs)
    with RecordEpisode(env, mcap=mcap, rrd=rrd, label="af-pd-smc") as recorded:
        recorded.reset(seed=0)
        done = False
        while not done:
            _, _, terminated, truncated, _ = recorded.step(recorded.unwrapped.expert_action("af-pd-smc"))
            done = terminated or truncated
    data = quadgym.logs.read_mcap(mcap)
    counts = {topic: len(next(iter(fields.values()))) for topic, fields in data.items()}
    print(f"wrote {mcap} and {rrd}: " + ", ".join(f"{t} ({n})" for t, n in sorted(counts.items())))
    return counts


if __name__ == "__main__":
    main()
