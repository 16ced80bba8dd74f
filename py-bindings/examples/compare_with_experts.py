"""Train an SB3 PPO agent and score it against the paper's experts on the same references.

    python py-bindings/examples/compare_with_experts.py                   # 200 k steps
    python py-bindings/examples/compare_with_experts.py --steps 2048      # a smoke run (the test suite's)

The table, ``results.csv`` and the plots go to ``--out``; ``quadgym-compare`` is the full command (SAC, residual
policies, warm starts, the fast and RLlib backends). Needs the ``sb3`` extra.
"""

from __future__ import annotations

import argparse
from pathlib import Path

from quadgym.train import compare


def main(argv: list[str] | None = None) -> Path:
    """Runs the comparison and returns the folder with its results."""
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--steps", type=int, default=200_000, help="env steps of PPO training")
    p.add_argument("--eval-refs", type=int, default=5, help="held-out references to score on")
    p.add_argument("--out", type=Path, default=Path("runs/example-compare"))
    args = p.parse_args(argv)
    result = compare.run(algos=("ppo",), steps=args.steps, n_envs=8, seed=0, eval_refs=args.eval_refs, out=args.out)
    print(f"results in {args.out}/ ({len(result.rows)} rows; the table above is {args.out / 'table.txt'})")
    return args.out


if __name__ == "__main__":
    main()
