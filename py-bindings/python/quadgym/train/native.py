"""The native learner: PPO written in Rust beside the env (``quadgym_baselines::ppo``), no torch.

It exists for the time to fly. A measurement showed that torch spends about two thirds of a PPO update of these
small networks outside its matrix products, and that the sampling loop crosses into Python once per step
(docs/training.md, "The native learner"); here the rollout, the matrix products, the element-wise passes and
Adam run in one Rust loop with the GIL released. The algorithm and its defaults are those of the fast backend
(:class:`quadgym.train.fast.FastPPO`, skrl's PPO): the same rollout, epochs, minibatches, clips, KL-adapted
learning rate, observation standardisation and networks. One difference: a truncated episode is bootstrapped
with the value of its final observation (skrl, as the fast backend configures it, bootstraps it with the next
episode's first value).

Its policy is a :class:`NativePolicy` (``predict`` like stable-baselines3's); there is no checkpoint, resume or
export of it yet (the fast backend has them).

    from quadgym.train.native import train_ppo
    trained = train_ppo("quadgym/Hover-v0", steps=1_000_000, seed=0)
    action = trained.predict(observation)[0]
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from quadgym import _core
from quadgym.envs import ENV_CLASSES, make_spec
from quadgym.errors import ConfigError

__all__ = ["DEFAULTS", "NativePolicy", "NativeTrained", "train_ppo"]

#: The learner's default settings, as Rust declares them (``quadgym_baselines::ppo::PpoSettings``).
DEFAULTS: Mapping[str, Any] = _core.native_ppo_defaults()


@dataclass(frozen=True)
class NativePolicy:
    """A trained policy: ``predict(obs)`` gives the deterministic (mean) action, like stable-baselines3's."""

    core: _core.NativePpoPolicy

    def predict(self, observation: Any, deterministic: bool = True) -> tuple[NDArray[np.float32], None]:
        """The mean action for ``observation`` (one or a batch), clamped to [-1, 1]; ``deterministic`` must be
        True (the native policy gives its mean action only)."""
        if not deterministic:
            raise ConfigError("NativePolicy.predict gives the mean action only: deterministic must be True")
        obs = np.asarray(observation, dtype=np.float32)
        single = obs.ndim == 1
        out = self.core.act(np.ascontiguousarray(obs.reshape(1, -1) if single else obs))
        return (out[0] if single else out), None


@dataclass(frozen=True)
class NativeTrained:
    """What :func:`train_ppo` returns: the policy, its learning curve and the run's timings."""

    policy: NativePolicy
    #: ``(timesteps, episode return, episode length, wall secs, success)`` per finished episode.
    curve: list[tuple[int, float, int, float, bool | None]]
    #: Env steps done (whole updates: the budget rounded down, at least one update).
    steps_done: int
    #: Seconds from the start of training to the end of the last update.
    wall_secs: float
    #: Seconds of it in the env's step.
    env_secs: float
    #: Seconds of it in the PPO updates.
    update_secs: float

    def predict(self, observation: Any, deterministic: bool = True) -> tuple[NDArray[np.float32], None]:
        """The trained policy's action for ``observation``, like stable-baselines3's ``predict``."""
        return self.policy.predict(observation, deterministic)


def train_ppo(
    env_id: str,
    steps: int,
    n_envs: int = 256,
    seed: int = 0,
    env_kwargs: dict[str, Any] | None = None,
    threads: int = 1,
    progress: bool | None = None,
    on_update: Callable[[int, float, NativePolicy], None] | None = None,
    **settings: Any,
) -> NativeTrained:
    """Trains the native PPO on ``n_envs`` envs of ``env_id`` for about ``steps`` env steps (whole updates).

    ``settings`` override :data:`DEFAULTS` by name (``epochs=8``, ``hidden=(32, 32)``, ...); Rust checks them
    and names the first bad one. ``threads`` are the env's; the learner runs on the calling thread. ``progress``
    draws a progress bar on stderr (None: when stderr is a terminal). The same seed and ``threads`` give the
    same policy and curve. Single-drone ids only.

    ``on_update(steps_done, training_secs, policy)`` is called after every update but the last, with the policy
    as it is then; its own time is not counted in the seconds reported, so it can evaluate the policy (the time
    to fly bench does), and what it raises stops the training. Nothing in a run depends on ``steps`` but the
    number of updates: the policy given after ``k`` updates is that of a ``k``-update training.
    """
    if env_id not in ENV_CLASSES:
        raise ConfigError(f"unknown env id {env_id!r}; the native learner trains {', '.join(map(repr, ENV_CLASSES))}")
    spec = make_spec(ENV_CLASSES[env_id]._preset, dict(env_kwargs or {}))
    from quadgym._progress import Bar, wanted

    bar = None
    if wanted(progress):
        bar = Bar(env_id.removeprefix("quadgym/"), steps if isinstance(steps, int) else 0)
    callback = None
    if bar is not None or on_update is not None:

        def callback(done: int, secs: float, core: _core.NativePpoPolicy) -> None:
            if bar is not None:
                bar.update(done)
            if on_update is not None:
                on_update(done, secs, NativePolicy(core))

    policy, curve, stats = _core.train_native_ppo(spec, steps, n_envs, seed, settings, threads, callback)
    if bar is not None:
        bar.close()
    return NativeTrained(
        NativePolicy(policy),
        curve,
        int(stats["steps_done"]),
        float(stats["wall_secs"]),
        float(stats["env_secs"]),
        float(stats["update_secs"]),
    )
