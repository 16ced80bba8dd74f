"""quadgym: quadrotor gymnasium environments over a Rust core, with the paper's AF-PD-SMC experts.

``import quadgym`` registers ``quadgym/Hover-v0``, ``quadgym/Track-v0`` and ``quadgym/PaperArc-v0``. It never
imports torch; ``quadgym.compare`` (the ``quadgym-compare`` command) imports stable-baselines3 when it trains.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np

from quadgym import experts, logs, vector, wrappers
from quadgym._core import __version__
from quadgym.envs import HoverEnv, PaperArcEnv, QuadgymEnv, TrackEnv
from quadgym.errors import (
    ActionError,
    ConfigError,
    InternalError,
    QuadgymError,
    RecordingError,
    RecordingWarning,
    ResetNeededError,
    SimulationError,
)

__all__ = [
    "ActionError",
    "ConfigError",
    "HoverEnv",
    "InternalError",
    "PaperArcEnv",
    "QuadgymEnv",
    "QuadgymError",
    "RecordingError",
    "RecordingWarning",
    "ResetNeededError",
    "SimulationError",
    "TrackEnv",
    "__version__",
    "collect_demonstrations",
    "experts",
    "logs",
    "vector",
    "wrappers",
]

ENV_IDS = ("quadgym/Hover-v0", "quadgym/Track-v0", "quadgym/PaperArc-v0")

for _id, _cls in zip(ENV_IDS, ("Hover", "Track", "PaperArc"), strict=True):
    if _id not in gym.registry:
        gym.register(
            id=_id, entry_point=f"quadgym.envs:{_cls}Env", vector_entry_point=f"quadgym.vector:{_cls}VectorEnv"
        )


def collect_demonstrations(
    env_id: str,
    n_steps: int,
    expert: str = "af-pd-smc",
    seed: int = 0,
    path: str | Path | None = None,
    **env_kwargs: Any,
) -> dict[str, np.ndarray]:
    """Roll out ``expert`` in ``env_id`` for ``n_steps`` steps, for imitation learning.

    Returns ``observations`` (n, obs), ``actions`` (n, act, the expert's command in the env's action mode),
    ``rewards`` (n,), ``dones`` (n, terminated or truncated) and ``next_observations``; episodes restart
    automatically. With ``path`` the arrays are also saved as an ``.npz`` file.
    """
    if not isinstance(n_steps, int) or n_steps < 1:
        raise ConfigError(f"invalid n_steps={n_steps!r}; expected a positive integer")
    env = gym.make(env_id, **env_kwargs)
    base = env.unwrapped
    if not isinstance(base, QuadgymEnv):
        raise ConfigError(f"{env_id!r} is not a quadgym environment")
    obs, _ = env.reset(seed=seed)
    n_obs, n_act = env.observation_space.shape, env.action_space.shape
    assert n_obs is not None and n_act is not None
    out = {
        "observations": np.empty((n_steps, *n_obs), dtype=np.float32),
        "actions": np.empty((n_steps, *n_act), dtype=np.float32),
        "rewards": np.empty(n_steps, dtype=np.float64),
        "dones": np.empty(n_steps, dtype=bool),
        "next_observations": np.empty((n_steps, *n_obs), dtype=np.float32),
    }
    for k in range(n_steps):
        action = base.expert_action(expert)
        next_obs, reward, terminated, truncated, _ = env.step(action)
        out["observations"][k] = obs
        out["actions"][k] = action
        out["rewards"][k] = reward
        out["dones"][k] = terminated or truncated
        out["next_observations"][k] = next_obs
        obs = env.reset()[0] if terminated or truncated else next_obs
    env.close()
    if path is not None:
        np.savez(Path(path), **out)
    return out
