"""Write a Minari dataset of AF-PD-SMC flying ``quadgym/Track-v0`` and load it back.

    python py-bindings/examples/minari_dataset.py                    # 100 k transitions
    python py-bindings/examples/minari_dataset.py --steps 2000       # a smoke run (the test suite's)

The dataset goes to Minari's data folder (``MINARI_DATASETS_PATH``, default ``~/.minari/datasets``); the env it was
recorded on comes back with ``dataset.recover_environment()``. Needs the ``minari`` extra.
"""

from __future__ import annotations

import argparse

import quadgym


def main(argv: list[str] | None = None) -> int:
    """Writes the dataset and returns its number of transitions."""
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--steps", type=int, default=100_000, help="transitions (whole episodes)")
    p.add_argument("--dataset-id", default="quadgym/track/af-pd-smc-example-v0")
    p.add_argument("--author", default="quadgym example", help="the dataset's author, in its metadata")
    p.add_argument("--author-email", default="quadgym-example@localhost", help="how to reach the author")
    args = p.parse_args(argv)
    # Minari asks for an author, a contact and the code that wrote the dataset (it warns without them).
    metadata = {
        "author": args.author,
        "author_email": args.author_email,
        "code_permalink": "py-bindings/examples/minari_dataset.py",
    }
    dataset = quadgym.collect_demonstrations(
        "quadgym/Track-v0",
        args.steps,
        expert="af-pd-smc",
        seed=0,
        dataset_id=args.dataset_id,
        dataset_metadata=metadata,
        episode_secs=2.0,
    )
    env = dataset.recover_environment()
    env.close()
    print(f"{args.dataset_id}: {dataset.total_episodes} episodes, {dataset.total_steps} transitions")
    return int(dataset.total_steps)


if __name__ == "__main__":
    main()
