"""The native learner: PPO written in Rust beside the env (``quadgym_baselines::ppo``), no torch.

It exists for the time to fly. A measurement showed that torch spends about two thirds of a PPO update of these
small networks outside its matrix products, and that the sampling loop crosses into Python once per step
(docs/training.md, "The native learner"); here the rollout, the matrix products, the element-wise passes and
Adam run in one Rust loop with the GIL released. The algorithm and its defaults are those of the fast backend
(:class:`quadgym.train.fast.FastPPO`, skrl's PPO): the same rollout, epochs, minibatches, clips, KL-adapted
learning rate, observation standardisation and networks. One difference: a truncated episode is bootstrapped
with the value of its final observation (skrl, as the fast backend configures it, bootstraps it with the next
episode's first value).

Its policy is a :class:`NativePolicy` (``predict`` like stable-baselines3's). :meth:`NativeTrained.save` writes
the run as a fast-backend checkpoint (with torch), which the fast backend's readers take: loading, evaluation,
``quadgym-compare --load`` and ``quadgym-export``. There is no resume of a native run.

    from quadgym.train.native import train_ppo
    trained = train_ppo("quadgym/Hover-v0", steps=1_000_000, seed=0)
    action = trained.predict(observation)[0]
"""

from __future__ import annotations

import os
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field, fields
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from quadgym import _core
from quadgym.envs import ENV_CLASSES, make_spec
from quadgym.errors import ConfigError, RecordingError

__all__ = ["DEFAULTS", "DEFAULT_N_ENVS", "NativePolicy", "NativeTrained", "train_ppo"]

#: The learner's default settings, as Rust declares them (``quadgym_baselines::ppo::PpoSettings``).
DEFAULTS: Mapping[str, Any] = _core.native_ppo_defaults()
#: The envs of a training by default (Rust's ``quadgym_baselines::ppo::DEFAULT_ENVS``): 64, where the fast
#: backend takes 256, because with updates this cheap more gradient steps per env step fly sooner.
DEFAULT_N_ENVS: int = _core.NATIVE_PPO_DEFAULT_ENVS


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
    #: The env it trained on, its options as Rust resolved them, the seed and the settings (defaults filled in).
    env_id: str = ""
    env_options: Mapping[str, Any] = field(default_factory=dict)
    seed: int = 0
    settings: Mapping[str, Any] = field(default_factory=dict)
    #: The value network's layers, ``(weights (inputs, outputs), biases)`` as ``policy.core.layers()`` gives the
    #: policy's.
    value_layers: list[tuple[NDArray[np.float32], NDArray[np.float32]]] = field(default_factory=list)

    def predict(self, observation: Any, deterministic: bool = True) -> tuple[NDArray[np.float32], None]:
        """The trained policy's action for ``observation``, like stable-baselines3's ``predict``."""
        return self.policy.predict(observation, deterministic)

    def save(self, path: str | Path) -> Path:
        """Writes the run as a checkpoint of the fast backend (needs torch: ``pip install 'quadgym[fast]'``), so
        that everything that reads those reads it: :func:`quadgym.train.fast.load_policy`, ``quadgym.evaluate``
        and ``quadgym-compare --load``, ``quadgym-export`` (ONNX, C for the Crazyflie). The networks, log σ and
        the observation standardisation are the same numbers in torch's layout; a fast-backend ``resume`` from
        it starts a fresh optimizer. Written to a temporary file first, so a failed write leaves no half file."""
        try:
            import torch
        except ImportError as e:
            raise ConfigError("saving a native policy needs torch: pip install 'quadgym[fast]'") from e
        from quadgym.train.fast import FastPPO

        fast_names = {f.name for f in fields(FastPPO)}
        core = self.policy.core

        def linear(prefix: str, layers: list[tuple[NDArray[np.float32], NDArray[np.float32]]]) -> dict[str, Any]:
            out = {}
            for i, (w, b) in enumerate(layers):  # nn.Sequential(Linear, Tanh, ...): Linear l at index 2 l
                out[f"{prefix}.{2 * i}.weight"] = torch.from_numpy(np.ascontiguousarray(w.T))
                out[f"{prefix}.{2 * i}.bias"] = torch.from_numpy(np.array(b))
            return out

        mean, var, count = core.observation_statistics()
        modules = {
            "policy": {"log_std": torch.tensor(core.log_std, dtype=torch.float32), **linear("mean", core.layers())},
            "value": linear("net", self.value_layers),
            "observation_preprocessor": {
                "running_mean": torch.from_numpy(mean),
                "running_variance": torch.from_numpy(var),
                "current_count": torch.tensor(count, dtype=torch.float64),
            },
        }
        settings = {k: v for k, v in self.settings.items() if k in fast_names}
        settings["hidden"] = tuple(settings["hidden"])
        state = {
            "modules": modules,
            "settings": settings,
            "env_id": self.env_id,
            "env_kwargs": dict(self.env_options),
            "seed": self.seed,
            "steps_done": self.steps_done,
            "torch_rng": torch.get_rng_state(),
            "trained_by": "quadgym.train.native",
            "native_settings": {k: (list(v) if k == "hidden" else v) for k, v in self.settings.items()},
        }
        path = Path(path)
        partial = path.with_name(path.name + ".partial")
        try:
            path.parent.mkdir(parents=True, exist_ok=True)
            torch.save(state, partial)
            os.replace(partial, path)
        except (OSError, RuntimeError) as e:  # torch reports some write failures as RuntimeError
            if partial.is_file():
                partial.unlink()
            raise RecordingError(f"cannot write the checkpoint {str(path)!r}: {e}") from e
        return path


def train_ppo(
    env_id: str,
    steps: int,
    n_envs: int | None = None,
    seed: int = 0,
    env_kwargs: dict[str, Any] | None = None,
    threads: int = 1,
    progress: bool | None = None,
    on_update: Callable[[int, float, NativePolicy], None] | None = None,
    **settings: Any,
) -> NativeTrained:
    """Trains the native PPO on ``n_envs`` envs of ``env_id`` (None: :data:`DEFAULT_N_ENVS`) for about ``steps``
    env steps (whole updates).

    ``settings`` override :data:`DEFAULTS` by name (``epochs=8``, ``hidden=(32, 32)``, ...); Rust checks them
    and names the first bad one. ``threads`` are the env's; the learner runs on two threads of its own. ``progress``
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

    envs = DEFAULT_N_ENVS if n_envs is None else n_envs
    policy, curve, stats = _core.train_native_ppo(spec, steps, envs, seed, settings, threads, callback)
    if bar is not None:
        bar.close()
    return NativeTrained(
        NativePolicy(policy),
        curve,
        int(stats["steps_done"]),
        float(stats["wall_secs"]),
        float(stats["env_secs"]),
        float(stats["update_secs"]),
        env_id,
        spec.options(),
        seed,
        stats["settings"],
        stats["value_layers"],
    )
