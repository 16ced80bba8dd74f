"""Ray RLlib for quadgym (optional extra ``quadgym[rllib]``): every EnvRunner on every node steps the native batch.

``import quadgym`` never imports this module or ray.

    import ray
    from quadgym.train.rllib import algorithm_config
    ray.init()                                  # or ray.init(address="auto") on a cluster
    algo = algorithm_config("ppo", "quadgym/Track-v0", env_runners=2, envs_per_runner=64).build_algo()
    algo.train()

How the env reaches RLlib (ray 2.60, new API stack):

- :func:`register_envs` registers every quadgym id with ``tune.register_env`` under its own name. The registry
  lives in the cluster, so EnvRunners on other nodes find it.
- :func:`algorithm_config` sets ``gym_env_vectorize_mode=VECTOR_ENTRY_POINT``: each EnvRunner calls the creator
  once with ``num_envs = num_envs_per_env_runner`` and gets quadgym's native vector env, one Rust call per step
  for all its envs (RLlib's default, SYNC, would wrap that many scalar envs). The Rust thread count is
  ``num_cpus_per_env_runner``. The batch truncates its own episodes (RLlib adds no TimeLimit) and autoresets
  NEXT_STEP, as RLlib expects.
- Seeds. RLlib seeds the first reset of EnvRunner ``w`` with ``seed + w`` and never again; the vector entry point
  does not receive the worker index. So the batch built here maps ``reset(seed=s)`` to env ``i`` getting episode
  seed stream ``s · num_envs + i``: runners never share a stream, and the same config gives the same episodes.
- Successes. :func:`log_success` (the configs' ``on_episode_end`` callback) logs each ended episode's
  ``info["is_success"]``: the results' ``env_runners`` hold :data:`SUCCESS_METRIC`, the mean over the last 100.
"""

from __future__ import annotations

import csv
import functools
import json
import math
import os
import socket
import types
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np
from numpy.typing import NDArray

from quadgym.envs import ENV_CLASSES
from quadgym.errors import ConfigError, positive_int

__all__ = [
    "LEARNER_PARTS",
    "MODEL_CONFIG",
    "SUCCESS_METRIC",
    "RllibPolicy",
    "SeededBatch",
    "algorithm_config",
    "check_address",
    "learner_state",
    "log_success",
    "module_spec",
    "ppo_training",
    "register_envs",
    "restore_learner_state",
    "save_module",
    "sweep",
]

ALGOS = ("ppo", "sac")
#: The key of the episodes' success rate in a training result's ``env_runners`` (see :func:`log_success`).
SUCCESS_METRIC = "episode_success_rate"


def _ray() -> types.SimpleNamespace:
    try:
        import ray
        from ray import tune
        from ray.rllib.algorithms.ppo import PPOConfig
        from ray.rllib.algorithms.sac import SACConfig
    except ImportError as e:
        raise ConfigError("the rllib backend needs ray: pip install 'quadgym[rllib]'") from e
    return types.SimpleNamespace(ray=ray, tune=tune, PPOConfig=PPOConfig, SACConfig=SACConfig)


class SeededBatch(gym.vector.VectorWrapper):
    """The native vector env with ``reset(seed=s)`` giving env ``i`` the seed ``s · num_envs + i``."""

    def reset(
        self, *, seed: int | list[int] | None = None, options: dict[str, Any] | None = None
    ) -> tuple[Any, dict[str, Any]]:
        """Resets the batch: ``seed=s`` seeds env ``i`` with ``s · num_envs + i``, so that runners seeded ``0, 1, ...``
        draw disjoint episode seeds."""
        if isinstance(seed, (int, np.integer)) and seed >= 0:
            seed = int(seed) * self.num_envs
        return self.env.reset(seed=seed, options=options)


def log_success(*, episode: Any, metrics_logger: Any = None, **_: Any) -> None:
    """RLlib's ``on_episode_end`` callback: logs the ended episode's ``info["is_success"]`` as
    :data:`SUCCESS_METRIC` (mean over the last 100 episodes of the EnvRunner)."""
    if metrics_logger is None:
        return
    success = episode.get_infos(-1).get("is_success")
    if success is not None:
        metrics_logger.log_value(SUCCESS_METRIC, float(success), reduce="mean", window=100)


def make_env(env_id: str, config: dict[str, Any]) -> gym.Env | gym.vector.VectorEnv:
    """The ``tune.register_env`` creator: a native batch for ``config["num_envs"]``, else one scalar env.

    ``config`` is the algorithm's ``env_config`` (the env's keyword arguments, plus ``threads`` for the batch).
    """
    import quadgym.vector

    kwargs = dict(config)
    num_envs = kwargs.pop("num_envs", None)
    threads = kwargs.pop("threads", None)
    if env_id not in ENV_CLASSES:
        raise ConfigError(f"unknown env id {env_id!r}; allowed: {', '.join(map(repr, ENV_CLASSES))}")
    if num_envs is None:
        return ENV_CLASSES[env_id](**kwargs)
    name = ENV_CLASSES[env_id].__name__.removesuffix("Env") + "VectorEnv"
    return SeededBatch(getattr(quadgym.vector, name)(num_envs, threads=threads, **kwargs))


def register_envs() -> tuple[str, ...]:
    """Registers every quadgym id with ``tune.register_env`` (call it on the driver; returns the ids)."""
    tune = _ray().tune
    for env_id in ENV_CLASSES:
        tune.register_env(env_id, functools.partial(make_env, env_id))
    return tuple(ENV_CLASSES)


def algorithm_config(
    algo: str = "ppo",
    env_id: str = "quadgym/Track-v0",
    *,
    env_runners: int = 1,
    envs_per_runner: int = 64,
    cpus_per_runner: int = 1,
    seed: int = 0,
    env_kwargs: dict[str, Any] | None = None,
    rollout_steps: int = 16,
    columnar_connectors: bool = True,
) -> Any:
    """An RLlib ``AlgorithmConfig`` (new API stack, torch) that trains ``algo`` on quadgym's native batches.

    ``env_runners`` EnvRunner actors each step ``envs_per_runner`` envs on ``cpus_per_runner`` Rust threads.
    PPO collects ``rollout_steps`` steps per env per update (the batch is ``env_runners · envs_per_runner ·
    rollout_steps`` transitions) and takes stable-baselines3's PPO defaults otherwise, which fly ``Track-v0`` in
    the README's comparison where RLlib's own did not: minibatches of 256, 10 epochs, Adam 3e-4, GAE λ 0.95, value
    loss weight 0.5 without value clipping, 64×64 tanh networks. SAC keeps RLlib's defaults. The env's own
    defaults apply unless ``env_kwargs`` says otherwise.

    ``columnar_connectors`` (default) replaces RLlib's default EnvRunner connector pipelines, which split every
    batch into one item per env and join it again, with quadgym's two that keep each column an array
    (:mod:`quadgym.train._rllib_connectors`; they serve stateless modules such as these MLPs). ``False`` keeps
    RLlib's defaults (needed to add connector pieces of your own to those pipelines).
    """
    r = _ray()
    if algo not in ALGOS:
        raise ConfigError(f"unknown algorithm {algo!r} for the rllib backend; allowed: {', '.join(map(repr, ALGOS))}")
    if env_id not in ENV_CLASSES:
        raise ConfigError(f"unknown env id {env_id!r}; allowed: {', '.join(map(repr, ENV_CLASSES))}")
    for name, value in (
        ("env_runners", env_runners),
        ("envs_per_runner", envs_per_runner),
        ("cpus_per_runner", cpus_per_runner),
        ("rollout_steps", rollout_steps),
    ):
        positive_int(name, value)
    if not isinstance(seed, int) or seed < 0:
        raise ConfigError(f"invalid seed={seed!r}; expected a non-negative integer")
    if not isinstance(columnar_connectors, bool):
        raise ConfigError(f"invalid columnar_connectors={columnar_connectors!r}; expected True or False")
    # Fail here, with the env's own error, rather than in a remote actor.
    ENV_CLASSES[env_id](**dict(env_kwargs or {})).close()
    register_envs()
    config = r.PPOConfig() if algo == "ppo" else r.SACConfig()
    config = (
        # Every action mode clips to [-1, 1] in Rust, so RLlib's per-env Python unsquash/clip (about 30 % of its
        # sampling time in the README's profile) is switched off.
        config.environment(
            env_id,
            env_config={**dict(env_kwargs or {}), "threads": cpus_per_runner},
            normalize_actions=False,
            clip_actions=False,
        )
        .framework("torch")
        .env_runners(
            num_env_runners=env_runners,
            num_envs_per_env_runner=envs_per_runner,
            num_cpus_per_env_runner=cpus_per_runner,
            gym_env_vectorize_mode=gym.VectorizeMode.VECTOR_ENTRY_POINT,
            rollout_fragment_length="auto",
            **_connectors(columnar_connectors),
        )
        .fault_tolerance(restart_failed_env_runners=True)
        .debugging(seed=seed)
        .callbacks(on_episode_end=log_success)
    )
    if algo == "ppo":
        batch = env_runners * envs_per_runner * rollout_steps
        config = config.training(**ppo_training(batch)).rl_module(model_config=MODEL_CONFIG)
    return config


#: The policy and value networks of the PPO configs: 64×64 tanh MLPs, stable-baselines3's default.
MODEL_CONFIG: dict[str, Any] = {"fcnet_hiddens": [64, 64], "fcnet_activation": "tanh"}


def ppo_training(batch: int) -> dict[str, Any]:
    """PPO's training settings for ``batch`` transitions per update: stable-baselines3's PPO defaults (minibatches of
    256, 10 epochs, Adam 3e-4, GAE λ 0.95, value loss weight 0.5 without value clipping), which fly ``Track-v0``
    in the README's comparison where RLlib's own did not."""
    return {
        "train_batch_size_per_learner": batch,
        "minibatch_size": min(256, batch),
        "num_epochs": 10,
        "lr": 3e-4,
        "lambda_": 0.95,
        "vf_loss_coeff": 0.5,
        "vf_clip_param": 1e9,
    }


def _connectors(columnar: bool) -> dict[str, Any]:
    """The ``env_runners`` settings of the columnar connectors (none when ``columnar`` is off)."""
    if not columnar:
        return {}
    from quadgym.train._rllib_connectors import ActionsFromDistribution, ObservationsToTensor

    return {
        "add_default_connectors_to_env_to_module_pipeline": False,
        "add_default_connectors_to_module_to_env_pipeline": False,
        "env_to_module_connector": lambda env, spaces, device: [ObservationsToTensor(device=device)],
        "module_to_env_connector": lambda env, spaces: [ActionsFromDistribution()],
    }


def check_address(address: str | None) -> str | None:
    """``address`` (None, ``auto``, ``ray://host:port`` or ``host:port``) checked: a ConfigError if unreachable."""
    if address is None or address == "auto":
        return address
    host_port = address.removeprefix("ray://")
    host, sep, port = host_port.rpartition(":")
    if not sep or not host or not port.isdigit():
        raise ConfigError(f"invalid Ray address {address!r}; expected 'auto', 'ray://host:port' or 'host:port'")
    try:
        with socket.create_connection((host, int(port)), timeout=3.0):
            pass
    except OSError as e:
        raise ConfigError(f"cannot reach the Ray cluster at {address!r}: {e}") from e
    return address


def module_spec(config: Any, env_id: str, env_kwargs: dict[str, Any] | None = None, inference_only: bool = True) -> Any:
    """The RLModule spec of ``config`` (from :func:`algorithm_config`) for ``env_id``'s spaces: ``.build()`` gives
    the module with fresh weights, without an Algorithm or Ray. ``inference_only``: the acting part alone, as
    ``Algorithm.get_module()`` returns it (no value network)."""
    with ENV_CLASSES[env_id](**dict(env_kwargs or {})) as env:
        spec = config.get_default_rl_module_spec()
        spec.observation_space, spec.action_space = env.observation_space, env.action_space
    spec.model_config = config.model_config
    spec.inference_only = inference_only
    return spec


def save_module(
    module: Any,
    path: str | Path,
    *,
    algo: str,
    env_id: str,
    env_kwargs: dict[str, Any],
    seed: int,
    learner: dict[str, Any] | None = None,
    steps_done: int | None = None,
) -> None:
    """Writes ``module``'s weights with the algorithm and env to ``path`` (``torch.save`` of tensors and plain data,
    read back by :func:`quadgym.train.saved.load` with ``weights_only=True``).

    ``learner`` (from :func:`learner_state`) adds what a resumed training needs, the learner's full module and
    optimizer state; ``steps_done`` the env steps behind the file."""
    import torch

    from quadgym.train.saved import RLLIB_FORMAT

    state = {
        "format": RLLIB_FORMAT,
        "algo": algo,
        "env_id": env_id,
        "env_kwargs": dict(env_kwargs),
        "seed": seed,
        "state_dict": module.state_dict(),
    }
    if learner is not None:
        state["learner"] = learner
    if steps_done is not None:
        state["steps_done"] = int(steps_done)
    torch.save(state, Path(path))


#: The parts of an RLlib learner's state that :func:`learner_state` keeps: the module's weights (with the value
#: network), the optimizers' state, and the weights' sequence number.
LEARNER_PARTS = ("rl_module", "optimizer", "weights_seq_no")


def learner_state(algorithm: Any) -> dict[str, Any]:
    """The learner's module and optimizer state of ``algorithm`` as tensors and plain data (numpy arrays become
    tensors), so that ``torch.load(weights_only=True)`` reads it back; RLlib's own checkpoints pickle it with the
    rest of the algorithm. The metrics logger and the EnvRunners' state (the columnar connectors keep none) are
    left out: a resumed run starts fresh episodes and counts its env steps itself."""
    state = algorithm.get_state(components=["learner_group"])["learner_group"]["learner"]
    return {k: _as_data(state[k]) for k in LEARNER_PARTS if k in state}


def restore_learner_state(algorithm: Any, state: dict[str, Any]) -> None:
    """Sets the learner of ``algorithm`` to ``state`` (from :func:`learner_state`) and the EnvRunners' modules to
    its weights before this returns.

    ``Algorithm.set_state`` sends the weights to the EnvRunners without waiting for them, and an EnvRunner actor
    may take its next ``sample`` first (measured: the first iteration after a restore then sampled with the
    EnvRunner's initial weights, so two resumes from one checkpoint differed); the weights are set here again,
    synchronously (an EnvRunner skips weights it already has, by their sequence number)."""
    algorithm.set_state({"learner_group": {"learner": state}})
    weights = algorithm.learner_group.get_state(components=["learner/rl_module"], inference_only=True)["learner"]
    weights = {k: v for k, v in weights.items() if k in ("rl_module", "weights_seq_no")}
    algorithm.env_runner_group.foreach_env_runner(lambda runner: runner.set_state(weights), local_env_runner=True)


def _as_data(value: Any) -> Any:
    """``value`` with every numpy array or scalar as a torch tensor or a Python number (plain data for
    ``torch.save``); a ConfigError for anything that is not data."""
    import torch

    if isinstance(value, dict):
        return {k: _as_data(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return type(value)(_as_data(v) for v in value)
    if isinstance(value, np.ndarray):
        return torch.from_numpy(np.array(value))
    if isinstance(value, np.generic):
        return value.item()
    if value is None or isinstance(value, (bool, int, float, str, torch.Tensor)):
        return value
    raise ConfigError(f"RLlib's learner state holds a {type(value).__name__}, which quadgym cannot save as data")


class RllibPolicy:
    """A trained RLlib module's deterministic action: ``predict(obs)`` as stable-baselines3's."""

    def __init__(self, module: Any) -> None:
        import torch

        self.module, self.torch = module, torch
        self.dist_cls = module.get_inference_action_dist_cls()

    def predict(self, observation: Any, deterministic: bool = True) -> tuple[NDArray[np.float32], None]:
        """The module's action for ``observation`` (one or a batch), like stable-baselines3's ``predict``."""
        torch = self.torch
        obs = torch.as_tensor(np.asarray(observation, dtype=np.float32))
        single = obs.dim() == 1
        with torch.no_grad():
            out = self.module.forward_inference({"obs": obs.view(1, -1) if single else obs})
            dist = self.dist_cls.from_logits(out["action_dist_inputs"])
            action = (dist.to_deterministic() if deterministic else dist).sample()
        act = action.clamp(-1.0, 1.0).numpy().astype(np.float32)
        return (act[0] if single else act), None


#: The Tune search space of :func:`sweep` (PPO): Adam's learning rate and the number of epochs per batch.
SEARCH_SPACE = {"lr": ("loguniform", 1e-4, 3e-3), "num_epochs": ("choice", [5, 10])}
#: The metric :func:`sweep` ranks and stops trials by (higher is better).
SWEEP_METRIC = "env_runners/episode_return_mean"


def sweep(
    trials: int,
    steps: int,
    out: str | Path,
    *,
    env_id: str = "quadgym/Track-v0",
    env_runners: int = 1,
    envs_per_runner: int = 64,
    seed: int = 0,
    env_kwargs: dict[str, Any] | None = None,
    rollout_steps: int | None = None,
) -> list[dict[str, Any]]:
    """Runs ``trials`` PPO trials of about ``steps`` env steps each with Tune on the connected Ray cluster.

    The trials sample :data:`SEARCH_SPACE` (seeded by ``seed``), and ASHA stops the weak ones early on
    :data:`SWEEP_METRIC` (a grace period of a quarter of the iterations, reduction factor 2). RLlib 2.60 reports
    that metric per training iteration, over the episodes that ended in it (none: no value, which ASHA skips), so
    ``rollout_steps`` defaults to one episode length: every iteration then ends an episode in every env (on
    ``Track-v0``, 2,000 steps × ``env_runners · envs_per_runner`` transitions per iteration). Writes
    ``out/tune.csv`` (one row per trial: its settings, iterations, env steps and last metric) and returns the rows,
    best first. Call ``ray.init(...)`` first; the trials run wherever Ray is connected.
    """
    r = _ray()
    from ray.tune.schedulers import ASHAScheduler
    from ray.tune.search import BasicVariantGenerator

    positive_int("trials", trials)
    positive_int("steps", steps)
    # RLlib reports no episode return before the first episode ends; ASHA skips such results, Tune's strict
    # check would fail the trial on them.
    os.environ.setdefault("TUNE_DISABLE_STRICT_METRIC_CHECKING", "1")
    if rollout_steps is None:
        with ENV_CLASSES[env_id](**dict(env_kwargs or {})) as env:
            scenario = json.loads(env._internal.config_json())["scenario"]
        rollout_steps = max(
            1, round(scenario["duration_secs"] / (scenario["physics_dt_secs"] * scenario["control_decimation"]))
        )
    config = algorithm_config(
        "ppo",
        env_id,
        env_runners=env_runners,
        envs_per_runner=envs_per_runner,
        seed=seed,
        env_kwargs=env_kwargs,
        rollout_steps=rollout_steps,
    )
    space = {
        "lr": r.tune.loguniform(*SEARCH_SPACE["lr"][1:]),
        "num_epochs": r.tune.choice(SEARCH_SPACE["num_epochs"][1]),
    }
    config = config.training(**space)
    iterations = max(1, math.ceil(steps / config.train_batch_size_per_learner))
    out = Path(out).resolve()
    out.mkdir(parents=True, exist_ok=True)
    tuner = r.tune.Tuner(
        # The class, not the name "PPO": looking a name up imports every RLlib algorithm (DreamerV3's import
        # makes a gymnasium env and warns).
        config.algo_class,
        param_space=config,
        tune_config=r.tune.TuneConfig(
            num_samples=trials,
            metric=SWEEP_METRIC,
            mode="max",
            scheduler=ASHAScheduler(max_t=iterations, grace_period=max(1, iterations // 4), reduction_factor=2),
            search_alg=BasicVariantGenerator(random_state=seed),
        ),
        run_config=r.tune.RunConfig(
            name="quadgym-sweep",
            storage_path=str(out / "tune"),
            stop={"training_iteration": iterations},
            verbose=0,
        ),
    )
    grid = tuner.fit()
    rows = []
    for result in grid:
        if result.error is not None:
            raise ConfigError(f"a Tune trial failed: {result.error}")
        metrics = result.metrics or {}
        runners = metrics.get("env_runners", {})
        rows.append(
            {
                "trial": Path(result.path).name,
                "lr": result.config["lr"],
                "num_epochs": result.config["num_epochs"],
                "iterations": metrics.get("training_iteration", 0),
                "env_steps": runners.get("num_env_steps_sampled_lifetime", 0),
                "episode_return_mean": runners.get("episode_return_mean", float("nan")),
            }
        )
    rows.sort(key=lambda row: -row["episode_return_mean"] if math.isfinite(row["episode_return_mean"]) else math.inf)
    with (out / "tune.csv").open("w", newline="") as fh:
        writer = csv.DictWriter(fh, fieldnames=list(rows[0]) if rows else ["trial"])
        writer.writeheader()
        writer.writerows(rows)
    return rows
