"""Shared fixtures of the end-to-end suite."""

from __future__ import annotations

import os
import pathlib
import subprocess

import gymnasium as gym
import pytest
import quadgym

ROOT = pathlib.Path(__file__).parents[1]
ALL_IDS = quadgym.ENV_IDS
MODES = ("thrust_accel", "residual", "gains")


@pytest.fixture
def hover() -> gym.Env:
    return gym.make("quadgym/Hover-v0")


@pytest.fixture(scope="session")
def binaries() -> dict[str, pathlib.Path]:
    """The release `quadgym-bench` and the `record_until_killed` example, built once."""
    subprocess.run(
        [
            "cargo",
            "build",
            "--release",
            "--locked",
            "-q",
            "-p",
            "quadgym-logs",
            "--bin",
            "quadgym-bench",
            "--example",
            "record_until_killed",
        ],
        cwd=ROOT,
        check=True,
    )
    target = pathlib.Path(os.environ.get("CARGO_TARGET_DIR", ROOT / "target"))
    return {
        "bench": target / "release" / "quadgym-bench",
        "record": target / "release" / "examples" / "record_until_killed",
    }


@pytest.fixture(scope="session")
def paper_run(binaries, tmp_path_factory) -> tuple[pathlib.Path, str]:  # type: ignore[no-untyped-def]
    """A folder holding `runs/paper/` as the README's main command (`make paper`) leaves it, minus the plots."""
    root = tmp_path_factory.mktemp("paper")
    out = root / "runs" / "paper"
    args = [
        "--scenario",
        "paper-a",
        "--scenario",
        "paper-b",
        "--gain-spread",
        "0.02",
        "--gain-spread",
        "0.2",
        "--mass",
        "1.5",
        "--mass",
        "1.0",
        "--mass",
        "2.0",
        "--out",
        str(out),
        "--mcap",
        str(out / "paper.mcap"),
        "--rrd",
        str(out / "paper.rrd"),
        "--no-plots",
    ]
    done = subprocess.run([binaries["bench"], *args], capture_output=True, text=True, check=True)
    return root, done.stderr
