"""A stable-baselines3 ``VecEnv`` over the native batch: one Rust call per step, no per-env Python loop.

Importing this module imports stable-baselines3 (and so torch); ``import quadgym`` does not.
Episodes are reset within the step (SB3's convention); ``infos`` holds dicts only for the envs that finished,
with ``terminal_observation`` and ``TimeLimit.truncated = truncated and not terminated`` as ``DummyVecEnv`` sets
them; the other entries are empty dicts.
"""

from __future__ import annotations

from collections.abc import Iterable, Sequence
from typing import Any

import gymnasium as gym
import numpy as np
from stable_baselines3.common.vec_env.base_vec_env import VecEnv, VecEnvIndices, VecEnvObs, VecEnvStepReturn

from quadgym.errors import ConfigError
from quadgym.vector import HoverVectorEnv, PaperArcVectorEnv, QuadgymVectorEnv, TrackVectorEnv

__all__ = ["QuadgymVecEnv"]

_VECTOR_CLASSES: dict[str, type[QuadgymVectorEnv]] = {
    "quadgym/Hover-v0": HoverVectorEnv,
    "quadgym/Track-v0": TrackVectorEnv,
    "quadgym/PaperArc-v0": PaperArcVectorEnv,
}


class QuadgymVecEnv(VecEnv):
    """``QuadgymVecEnv("quadgym/Track-v0", num_envs=8, seed=0, threads=None, **env_kwargs)``."""

    def __init__(self, env_id: str, num_envs: int, seed: int | None = None, threads: int | None = None, **kwargs: Any):
        if env_id not in _VECTOR_CLASSES:
            raise ConfigError(f"unknown env_id {env_id!r}; allowed: {', '.join(map(repr, _VECTOR_CLASSES))}")
        self._vec = _VECTOR_CLASSES[env_id](num_envs, threads=threads, _same_step=True, **kwargs)
        self.env_id = env_id
        super().__init__(num_envs, self._vec.single_observation_space, self._vec.single_action_space)
        self._seed = seed
        self._actions: np.ndarray | None = None

    def reset(self) -> VecEnvObs:
        obs, *_ = self._vec._internal.reset(self._seed, None)
        self._seed = None
        self.reset_infos = [{} for _ in range(self.num_envs)]
        return obs

    def step_async(self, actions: np.ndarray) -> None:
        self._actions = actions

    def step_wait(self) -> VecEnvStepReturn:
        if self._actions is None:
            raise ConfigError("step_wait() called without step_async(actions)")
        actions = np.asarray(self._actions).reshape(self.num_envs, -1)
        self._actions = None
        obs, rewards, terminated, truncated, _, _, finals = self._vec._internal.step(self._vec._validated(actions))
        dones = terminated | truncated
        infos: list[dict[str, Any]] = [{} for _ in range(self.num_envs)]
        for i, final in finals:
            infos[i] = {"terminal_observation": final, "TimeLimit.truncated": bool(truncated[i] and not terminated[i])}
        return obs, rewards.astype(np.float32), dones, infos

    def close(self) -> None:
        self._vec.close()

    def seed(self, seed: int | None = None) -> Sequence[int | None]:
        """The seed of the next reset: env i gets ``seed + i``."""
        self._seed = seed
        return [None if seed is None else seed + i for i in range(self.num_envs)]

    def get_attr(self, attr_name: str, indices: VecEnvIndices = None) -> list[Any]:
        """Attributes are those of the (identical) per-env configuration."""
        value = getattr(self._vec._template, attr_name)
        return [value for _ in self._get_indices(indices)]

    def set_attr(self, attr_name: str, value: Any, indices: VecEnvIndices = None) -> None:
        """Sets the attribute on the shared template (all envs share one configuration)."""
        setattr(self._vec._template, attr_name, value)

    def env_method(
        self, method_name: str, *method_args: Any, indices: VecEnvIndices = None, **method_kwargs: Any
    ) -> list[Any]:
        """``expert_action`` runs per env in Rust; other methods are called on the shared template."""
        idx = list(self._get_indices(indices))
        if method_name == "expert_action":
            actions = self._vec.expert_actions(*method_args, **method_kwargs)
            return [actions[i] for i in idx]
        method = getattr(self._vec._template, method_name)
        return [method(*method_args, **method_kwargs) for _ in idx]

    def env_is_wrapped(self, wrapper_class: type[gym.Wrapper], indices: VecEnvIndices = None) -> list[bool]:
        return [False for _ in self._get_indices(indices)]

    def _get_indices(self, indices: VecEnvIndices) -> Iterable[int]:
        if indices is None:
            return range(self.num_envs)
        if isinstance(indices, int):
            return [indices]
        return indices
