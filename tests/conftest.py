"""Shared fixtures of the end-to-end suite."""

from __future__ import annotations

import gymnasium as gym
import pytest
import quadgym

ALL_IDS = quadgym.ENV_IDS
MODES = ("thrust_accel", "residual", "gains")


@pytest.fixture
def hover() -> gym.Env:
    return gym.make("quadgym/Hover-v0")
