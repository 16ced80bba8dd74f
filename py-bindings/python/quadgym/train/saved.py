"""Trained policies on disk: what ``quadgym-compare`` writes beside each model, and :func:`load`, which reads a model
of any backend back (``quadgym-compare --load``, :func:`quadgym.evaluate`) without running code from the file.

Every model the comparison saves gets a sidecar, ``models/<name>.json`` (plain JSON: backend, algorithm, method,
training seed, env id and options, env steps), and the files themselves are read as data only:

- stable-baselines3 (``.zip``): a fresh model of the right algorithm is built for the env, and only the zip's
  network weights are read into it (``set_parameters``, which loads the ``.pth`` members with
  ``torch.load(weights_only=True)``). The zip's ``data`` member, whose spaces and schedules SB3 stores as
  cloudpickle (code), is read as JSON for its plain fields only, never unpickled. A zip without a sidecar (from
  SB3 directly) is recognised by its policy class's module name and checked against the env by its observation
  shape.
- the fast backend (``.pt``): its checkpoint, read with ``torch.load(weights_only=True)``
  (:func:`quadgym.train.fast.load_policy`); it names its env itself. The native learner's models are written in
  the same layout (:meth:`quadgym.train.native.NativeTrained.save`) and read the same way.
- RLlib: its checkpoint folder is restored by unpickling, so the comparison also writes ``models/<name>.pt``: the
  RLModule's weights with the algorithm and env (``weights_only`` again; with the learner's state for
  ``--resume``, which :func:`load` does not need); :func:`load` rebuilds the module from quadgym's RLlib config
  and loads those weights.
"""

from __future__ import annotations

import json
import pickle
import zipfile
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from quadgym.errors import ConfigError

__all__ = ["RLLIB_FORMAT", "SavedPolicy", "load", "write_sidecar"]

#: The ``format`` field of the RLlib weights file.
RLLIB_FORMAT = "quadgym.rllib-module/1"
#: The sidecar's format version.
SIDECAR_FORMAT = 1


@dataclass
class SavedPolicy:
    """A policy read back by :func:`load`: ``policy.predict(obs, deterministic=True)`` as stable-baselines3's, and
    what it was trained on (``env_kwargs``: the options that differ from the env's defaults, or all of them)."""

    path: Path
    backend: str
    algo: str
    method: str
    seed: int
    env_id: str
    env_kwargs: dict[str, Any]
    policy: Any

    def predict(self, observation: Any, deterministic: bool = True) -> tuple[Any, Any]:
        """The policy's action for ``observation``."""
        return self.policy.predict(observation, deterministic=deterministic)


def sidecar_path(model: Path) -> Path:
    """``models/<name>.json`` of ``models/<name>.zip`` or ``.pt``."""
    return model.with_name(model.stem + ".json")


def write_sidecar(
    model: Path,
    *,
    backend: str,
    algo: str,
    method: str,
    seed: int,
    env_id: str,
    env_kwargs: dict[str, Any],
    steps: int,
    steps_done: int | None = None,
) -> Path:
    """Writes the sidecar of ``model`` (``steps``: the training's budget; ``steps_done``: the env steps behind this
    file, default ``steps``); returns its path."""
    doc = {
        "format": SIDECAR_FORMAT,
        "backend": backend,
        "algo": algo,
        "method": method,
        "seed": seed,
        "env_id": env_id,
        "env_kwargs": env_kwargs,
        "steps": steps,
        "steps_done": steps if steps_done is None else steps_done,
        "file": model.name,
    }
    path = sidecar_path(model)
    path.write_text(json.dumps(doc, indent=2) + "\n")
    return path


def steps_done(model: Path) -> int:
    """The env steps behind ``model``, from its description (a ConfigError without one)."""
    meta = _sidecar(model)
    if meta is None:
        raise ConfigError(f"{str(model)!r} has no description ({sidecar_path(model).name}) to say how far it trained")
    return int(meta.get("steps_done", meta.get("steps", 0)))


def _sidecar(model: Path) -> dict[str, Any] | None:
    path = sidecar_path(model)
    if not path.is_file():
        return None
    try:
        doc = json.loads(path.read_text())
    except (OSError, ValueError) as e:
        raise ConfigError(f"cannot read {str(path)!r}, the description of {str(model)!r}: {e}") from e
    keys = {"backend", "algo", "method", "seed", "env_id", "env_kwargs"}
    if not isinstance(doc, dict) or not keys <= set(doc):
        raise ConfigError(f"{str(path)!r} is not a quadgym-compare model description (it lacks {sorted(keys)})")
    return doc


def load(path: str | Path, env_id: str | None = None) -> SavedPolicy:
    """Reads a trained policy of any backend (see the module docs); a ConfigError says what is wrong with the file.

    ``env_id`` is the env a zip without a sidecar is assumed to be for (default ``quadgym/Track-v0``)."""
    path = Path(path)
    if not path.exists():
        raise ConfigError(f"no such file: {str(path)!r}")
    if path.is_dir():
        weights = path.with_name(path.name + ".pt")
        raise ConfigError(
            f"{str(path)!r} is an RLlib checkpoint folder, which RLlib restores by unpickling (that can run code); "
            f"load {str(weights)!r}, the module's weights that quadgym-compare writes beside it"
        )
    meta = _sidecar(path)
    if path.suffix == ".zip":
        return _load_sb3(path, meta, env_id or "quadgym/Track-v0")
    if path.suffix == ".pt":
        return _load_torch(path, meta)
    raise ConfigError(
        f"cannot tell which backend wrote {str(path)!r}: expected a stable-baselines3 .zip or a quadgym .pt"
    )


def _sb3_data(path: Path) -> dict[str, Any]:
    """The plain fields of an SB3 zip's ``data`` (JSON; the cloudpickled entries stay unread strings)."""
    try:
        with zipfile.ZipFile(path) as z:
            data = json.loads(z.read("data"))
    except (OSError, KeyError, ValueError, zipfile.BadZipFile) as e:
        raise ConfigError(f"{str(path)!r} is not a stable-baselines3 model: {e}") from e
    if not isinstance(data, dict):
        raise ConfigError(f"{str(path)!r} is not a stable-baselines3 model: its data is not a mapping")
    return data


def _load_sb3(path: Path, meta: dict[str, Any] | None, default_env: str) -> SavedPolicy:
    try:
        from stable_baselines3 import PPO, SAC
    except ImportError as e:  # pragma: no cover - depends on the environment
        raise ConfigError(f"loading {str(path)!r} needs stable-baselines3: pip install 'quadgym[sb3]'") from e
    from quadgym.sb3 import QuadgymVecEnv

    data = _sb3_data(path)
    module = str(data.get("policy_class", {}).get("__module__", ""))
    by_class = {"stable_baselines3.common.policies": "ppo", "stable_baselines3.sac.policies": "sac"}.get(module)
    if by_class is None:
        raise ConfigError(f"{str(path)!r} holds a {module or 'unknown'} policy; quadgym loads SB3's PPO and SAC")
    if meta is not None:
        if meta["backend"] != "sb3" or meta["algo"] != by_class:
            raise ConfigError(
                f"{str(path)!r} holds an SB3 {by_class.upper()} policy, but its description says "
                f"{meta['backend']} {meta['algo']}"
            )
        env_id, env_kwargs = str(meta["env_id"]), dict(meta["env_kwargs"])
        method, seed = str(meta["method"]), int(meta["seed"])
    else:
        env_id, env_kwargs, method, seed = default_env, {}, path.stem, int(data.get("seed") or 0)
    venv = _checked_env(QuadgymVecEnv, path, env_id, env_kwargs)
    shape = data.get("observation_space", {}).get("_shape")
    if shape is not None and tuple(shape) != venv.observation_space.shape:
        venv.close()
        raise ConfigError(
            f"{str(path)!r} was trained on observations of shape {tuple(shape)}; {env_id} with {env_kwargs} gives "
            f"{venv.observation_space.shape}: it is a policy of another env"
        )
    try:
        if by_class == "ppo":
            model = PPO("MlpPolicy", venv, device="cpu", n_steps=16, batch_size=16)
        else:  # no replay buffer worth the name: the model only acts
            model = SAC("MlpPolicy", venv, device="cpu", buffer_size=1, learning_starts=0)
        model.set_parameters(str(path), exact_match=True, device="cpu")
    except (RuntimeError, ValueError, KeyError, pickle.UnpicklingError) as e:
        raise ConfigError(f"{str(path)!r} does not hold an SB3 {by_class.upper()} policy for {env_id}: {e}") from e
    finally:
        venv.close()
    return SavedPolicy(path, "sb3", by_class, method, seed, env_id, env_kwargs, model)


def _checked_env(make: Any, path: Path, env_id: str, env_kwargs: dict[str, Any]) -> Any:
    try:
        return make(env_id, num_envs=1, **env_kwargs)
    except ConfigError as e:
        raise ConfigError(f"{str(path)!r} names an env that cannot be built ({env_id}, {env_kwargs}): {e}") from e


def _load_torch(path: Path, meta: dict[str, Any] | None) -> SavedPolicy:
    try:
        import torch
    except ImportError as e:  # pragma: no cover - depends on the environment
        raise ConfigError(f"loading {str(path)!r} needs torch: pip install 'quadgym[fast]'") from e
    from quadgym.train import fast

    state = fast.read_torch_data(torch, path)  # one read, as data
    if isinstance(state, dict) and state.get("format") == RLLIB_FORMAT:
        return _load_rllib(path, state, meta)
    if isinstance(state, dict) and set(state) >= fast.CHECKPOINT_KEYS:
        # The native learner writes its models in this layout too (quadgym.train.native.NativeTrained.save).
        native = state.get("trained_by") == "quadgym.train.native"
        backend = "native" if native else "fast"
        if meta is not None and (meta["backend"], meta["algo"]) != (backend, "ppo"):
            raise ConfigError(
                f"{str(path)!r} is a {backend}-backend PPO checkpoint, but its description says "
                f"{meta['backend']} {meta['algo']}"
            )
        policy = fast.policy_from_state(state, path)
        env_kwargs = dict(meta["env_kwargs"]) if meta is not None else dict(state["env_kwargs"])
        method = str(meta["method"]) if meta is not None else path.stem
        seed = int(meta["seed"]) if meta is not None else int(state.get("seed", 0))
        return SavedPolicy(path, backend, "ppo", method, seed, str(state["env_id"]), env_kwargs, policy)
    raise ConfigError(f"{str(path)!r} is neither a fast-backend checkpoint nor quadgym's RLlib module weights")


def _load_rllib(path: Path, state: dict[str, Any], meta: dict[str, Any] | None) -> SavedPolicy:
    from quadgym.train.rllib import RllibPolicy, algorithm_config, module_spec

    algo, env_id, env_kwargs = str(state["algo"]), str(state["env_id"]), dict(state["env_kwargs"])
    try:
        spec = module_spec(algorithm_config(algo, env_id, envs_per_runner=1, env_kwargs=env_kwargs), env_id, env_kwargs)
        module = spec.build()
        module.load_state_dict(state["state_dict"], strict=True)
    except (RuntimeError, KeyError) as e:
        raise ConfigError(f"{str(path)!r} does not hold an RLlib {algo.upper()} module for {env_id}: {e}") from e
    method = str(meta["method"]) if meta is not None else path.stem
    seed = int(meta["seed"]) if meta is not None else int(state.get("seed", 0))
    return SavedPolicy(path, "rllib", algo, method, seed, env_id, env_kwargs, RllibPolicy(module))
