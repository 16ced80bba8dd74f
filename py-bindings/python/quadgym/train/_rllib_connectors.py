"""Columnar connectors for RLlib's EnvRunners on quadgym's native batch (imported with ray, by
:func:`quadgym.train.rllib.algorithm_config` only).

RLlib's default connector pipelines treat a vector env as a list of envs: the env-to-module pipeline reads each
episode's last observation and batches them again, and the module-to-env pipeline splits every output of the
module into one item per episode (with ``dm-tree``) and lists them once more for the vector env. On a 64-env
batch that was about 40 % of an EnvRunner's sampling time (``cProfile`` of ``SingleAgentEnvRunner.sample``,
``docs/performance.md``). The native batch already gives and takes whole arrays, so these two connectors, which
replace the default pipelines (``add_default_connectors_to_*_pipeline=False``, RLlib's documented switch), keep
every column an array:

- :class:`ObservationsToTensor` (env-to-module): the batch's observations, stacked once, as one tensor;
- :class:`ActionsFromDistribution` (module-to-env): the actions sampled from the module's action distribution and
  their log-probabilities, as RLlib's ``GetActions`` computes them, then every column as one numpy array, which
  ``SingleAgentEnvRunner`` indexes per env for its episodes and hands whole to the env.

They serve stateless single-agent modules (quadgym's MLPs); a stateful module gets a clear error.
"""

from __future__ import annotations

from typing import Any

import numpy as np
import torch
from ray.rllib.connectors.connector_v2 import ConnectorV2
from ray.rllib.core.columns import Columns
from ray.rllib.utils.numpy import convert_to_numpy

from quadgym.errors import ConfigError

__all__ = ["ActionsFromDistribution", "ObservationsToTensor"]


def _stateless(rl_module: Any) -> None:
    if rl_module is not None and rl_module.is_stateful():
        raise ConfigError(
            "quadgym's columnar RLlib connectors serve stateless modules; for a stateful (recurrent) module, build "
            "the config with columnar_connectors=False"
        )


class ObservationsToTensor(ConnectorV2):
    """Env-to-module: the observations the native batch just returned, as one float32 tensor of shape
    ``(num_envs, observation_size)`` (each episode's last observation, as RLlib's default pipeline reads it)."""

    def __init__(self, *args: Any, device: Any = None, **kwargs: Any) -> None:
        super().__init__(*args, **kwargs)
        self._device = device

    def __call__(
        self,
        *,
        rl_module: Any,
        batch: dict[str, Any],
        episodes: list[Any],
        explore: bool | None = None,
        shared_data: dict[str, Any] | None = None,
        **kwargs: Any,
    ) -> Any:
        """Sets ``batch["obs"]``."""
        _stateless(rl_module)
        observations = kwargs.get(Columns.OBS)
        if observations is None:  # called without the env's data: the episodes hold the same observations
            observations = [episode.get_observations(-1) for episode in episodes]
        obs = torch.from_numpy(np.stack(observations).astype(np.float32, copy=False))
        batch[Columns.OBS] = obs if self._device is None else obs.to(self._device)
        return batch


class ActionsFromDistribution(ConnectorV2):
    """Module-to-env: samples the actions from the module's action distribution (deterministic when not exploring)
    with their log-probabilities, as RLlib's ``GetActions`` does, and turns every column into a numpy array."""

    def __call__(
        self,
        *,
        rl_module: Any,
        batch: dict[str, Any],
        episodes: list[Any],
        explore: bool | None = None,
        shared_data: dict[str, Any] | None = None,
        **kwargs: Any,
    ) -> Any:
        """Sets ``batch["actions"]`` and ``batch["action_logp"]`` (where the module gave neither) and converts."""
        _stateless(rl_module)
        if Columns.ACTIONS not in batch and Columns.ACTION_DIST_INPUTS in batch:
            cls = rl_module.get_exploration_action_dist_cls() if explore else rl_module.get_inference_action_dist_cls()
            dist = cls.from_logits(batch[Columns.ACTION_DIST_INPUTS])
            if not explore:
                dist = dist.to_deterministic()
            actions = dist.sample()
            batch[Columns.ACTIONS] = actions
            if Columns.ACTION_LOGP not in batch:
                batch[Columns.ACTION_LOGP] = dist.logp(actions)
        return convert_to_numpy(batch)
