"""``quadgym-compare``: train RL agents on ``quadgym/Track-v0`` and compare them with the experts.

Trains PPO and/or SAC through :class:`quadgym.sb3.QuadgymVecEnv` (``--backend sb3``, the default), PPO with the
fast backend on a large native batch (``--backend fast``: skrl, :mod:`quadgym.train.fast`), or PPO and/or SAC with Ray
RLlib on native batches in ``--env-runners`` EnvRunners (``--backend rllib``: :mod:`quadgym.train.rllib`, locally or on
the cluster at ``--address``), then evaluates every trained policy and the four experts on the same episodes:

- ``heldout``: seeded references of ``quadgym/Track-v0`` (random smooth paths, Dryden wind, plant mass and drag
  drawn per episode) with seeds ``10_000 + i``, never used in training (training seeds start at ``--seed``);
- ``paper-a`` and ``paper-b``: the paper's scenarios. The expert rows are the benchmark's own
  (``quadgym._core.benchmark_metrics``, the code behind ``quadgym-bench``); the policies fly
  ``quadgym/PaperArc-v0`` and their metrics come from the same Rust implementation
  (``quadgym._core.episode_metrics``).

On the held-out set the experts act through the env (``expert_action``) in ``thrust_accel`` mode, so their
angular commands are clipped at the action scale (±20 rad/s²). In ``--mode residual`` the rows
``af-pd-smc (residual, a=0)`` are AF-PD-SMC exactly as the residual policy's base flies it: the same env,
control rate (100 Hz) and seeds, with a zero correction; on the paper sets they differ from the benchmark's
``af-pd-smc`` rows, which control at 1 kHz.

Outputs under ``--out``: ``results.csv`` / ``results.json`` (one row per method and set, means over episodes),
``episodes.csv`` (one row per episode), ``table.txt`` (printed too), ``curves/<method>.csv`` (timesteps, episode
return, length, wall seconds; rllib: one row per training iteration), ``models/<method>.zip`` (fast backend:
``.pt``; rllib: an RLlib checkpoint folder and the module's weights, ``.pt``), each with its description
``models/<method>.json`` (what ``--load`` reads; with ``--checkpoint-every``/``--eval-every`` also ``-last`` and
``-best`` checkpoints), TensorBoard scalars in ``tb/<name>/`` per trained policy when
``tensorboard`` is installed (every backend; ``--wandb`` also sends them to a W&B run per policy), ``stats.csv``
(the statistics over ``--seeds``, with rliable), PNGs in ``plots/`` (learning curves; tracking error over time per
method, per set; performance profiles), and with ``--video`` one evaluation video per method in ``videos/``: its
first held-out episode (``videos/<method>/heldout-episode-0.mp4``, recorded by gymnasium's ``RecordVideo`` at the
control rate; needs ``quadgym[video]``).

    quadgym-compare --algos ppo sac --steps 100000 --n-envs 8 --seed 0 --out runs/compare
    quadgym-compare --backend fast --steps 2000000 --out runs/compare-fast
    quadgym-compare --backend rllib --algos ppo --env-runners 2 --envs-per-runner 64 --out runs/compare-rllib

``--env robust`` (stable-baselines3 or the fast backend) trains on ``quadgym/Robust-v0`` instead (rotor speeds;
vehicles from the Crazyflie to the paper's, perturbed; delays 0-3 steps; sensor noise; Dryden wind) and evaluates
every policy and the experts, in the same env and action mode (the experts through ``expert_action``: rotor
speeds computed for the vehicle as designed, from the delayed, noisy observation), on four sets of seeds
``10_000 + i``:

- ``heldout``: ``Robust-v0`` as trained, on seeds never used in training; ``heldout-undelayed``: the same
  episodes with the action and observation delays off;
- ``crazyflie`` and ``paper-vehicle``: the fixed Crazyflie 2.0 and the paper's vehicle in Robust-v0's ``×``
  rotor layout (no vehicle draw and no perturbation; motor time constant 0.02 s), with the same delays, sensor
  model and wind.

    quadgym-compare --env robust --algos ppo --steps 300000 --out runs/compare-robust
    quadgym-compare --backend fast --env robust --seeds 5 --eval-refs 40 --out runs/robust-fast-5

``--yaw-weight W`` trains Track-v0's yaw task instead of the position task (:func:`yaw_task`: the yaw error
observed and weighed by ``W`` per radian, a start yaw spread of ±π that the evaluation leaves out).
"""

from __future__ import annotations

import argparse
import csv
import json
import math
import sys
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np
from numpy.typing import NDArray

from quadgym import _core
from quadgym.errors import ConfigError, positive_int
from quadgym.train import saved

__all__ = ["EXPERTS", "METRICS", "Comparison", "main", "run"]

EXPERTS = tuple(_core.EXPERT_NAMES)
ALGOS = ("ppo", "sac")
#: Training backends: stable-baselines3 (the default, ``quadgym[sb3]``), the fast one (skrl, ``quadgym[fast]``),
#: Ray RLlib (``quadgym[rllib]``, on a local or remote Ray cluster) or the native learner (PPO in Rust,
#: :mod:`quadgym.train.native`; torch only to write its model, as a fast-backend checkpoint).
BACKENDS = ("sb3", "fast", "rllib", "native")
#: The algorithms each backend trains.
BACKEND_ALGOS = {"sb3": ALGOS, "fast": ("ppo",), "rllib": ALGOS, "native": ("ppo",)}
FAST_ALGOS = BACKEND_ALGOS["fast"]
#: Default batch sizes per backend (rllib: envs per EnvRunner; native: Rust's ``ppo::DEFAULT_ENVS``).
DEFAULT_N_ENVS = {"sb3": 8, "fast": 256, "rllib": 64, "native": _core.NATIVE_PPO_DEFAULT_ENVS}
#: Default env steps per backend: the smallest budgets at which PPO flies every held-out reference in the docs'
#: comparison tables (about 70 s, 13 s and 2 min of training on the 2-core reference machine; native: the fast
#: backend's budget, some 3 s).
DEFAULT_STEPS = {"sb3": 500_000, "fast": 1_000_000, "rllib": 500_000, "native": 1_000_000}
HELDOUT_SEED = 10_000
#: ``--env robust`` on the fast backend: env steps, envs and hidden widths of the policy documented in
#: docs/sim-to-real.md (the budget and batch at which it finishes at least 95 % of the held-out episodes).
FAST_ROBUST_STEPS = 20_000_000
FAST_ROBUST_N_ENVS = 1024
FAST_ROBUST_HIDDEN = (128, 128)


def default_steps(backend: str, task: str = "track") -> int:
    """The env steps a training of ``backend`` on ``task`` gets without ``--steps``."""
    if task == "robust" and backend == "fast":
        return FAST_ROBUST_STEPS
    return DEFAULT_STEPS.get(backend, DEFAULT_STEPS["sb3"])


def default_n_envs(backend: str, task: str = "track") -> int:
    """The batch of ``backend`` on ``task`` without ``--n-envs`` (rllib: envs per EnvRunner)."""
    if task == "robust" and backend == "fast":
        return FAST_ROBUST_N_ENVS
    return DEFAULT_N_ENVS.get(backend, DEFAULT_N_ENVS["sb3"])


#: ``--yaw-weight``'s start yaw spread, rad: every yaw error from the start, so that the paper's scenarios (which
#: start at ψ = 0 under ψ_d = π/3) are inside the training distribution.
YAW_TASK_START_SPREAD_RAD = math.pi


#: Env options that shape the training only: the evaluation flies the episodes the experts fly, without them.
TRAINING_ONLY_OPTIONS = frozenset({"start_yaw_spread_rad"})


def evaluation_kwargs(env_kwargs: dict[str, Any]) -> dict[str, Any]:
    """``env_kwargs`` without :data:`TRAINING_ONLY_OPTIONS`: the options a policy is evaluated with."""
    return {k: v for k, v in env_kwargs.items() if k not in TRAINING_ONLY_OPTIONS}


def yaw_task(weight: float) -> dict[str, Any]:
    """``--yaw-weight``'s env options (Track-v0's documented yaw task): the yaw error observed, weighed by
    ``weight`` per radian in the reward, and a start yaw spread of :data:`YAW_TASK_START_SPREAD_RAD`."""
    if not (isinstance(weight, (int, float)) and not isinstance(weight, bool) and math.isfinite(weight) and weight > 0):
        raise ConfigError(f"invalid yaw_weight={weight!r}; expected a finite number > 0 (reward per radian)")
    return {
        "observe_yaw_error": True,
        "reward_weights": {"yaw": float(weight)},
        "start_yaw_spread_rad": YAW_TASK_START_SPREAD_RAD,
    }


#: The training tasks of ``--env``: the registered id, and the evaluation sets (name → env keyword arguments).
TASKS = ("track", "robust")
#: ``--action-mode`` of ``--env robust``: Robust-v0's own (rotor speeds) and the deployment modes, the Crazyflie
#: firmware's per-motor thrusts and collective thrust with body rates.
ROBUST_ACTION_MODES = ("rotor_speeds", "motor_forces", "body_rates")
#: ``--env robust``'s fixed vehicles: the preset, with no vehicle draw and no perturbation of it.
ROBUST_FIXED: dict[str, Any] = {
    "vehicle_blend": None,
    "inertia_scale_range": None,
    "thrust_factor_scale_range": None,
    "torque_factor_scale_range": None,
    "drag_scale_range": None,
    "motor_time_constant_range_secs": None,
    "motor_time_constant_secs": 0.02,
}
ROBUST_SETS: dict[str, dict[str, Any]] = {
    "heldout": {},
    # The same episodes with the action and observation delays off (sensor model, motor lag and wind kept).
    "heldout-undelayed": {"action_delay_steps": 0, "observation_delay_steps": 0},
    "crazyflie": {"params": "crazyflie", **ROBUST_FIXED},
    # The paper's vehicle in the layout Robust-v0 trains on: in rotor_speeds mode the layout says which rotor is which.
    "paper-vehicle": {"params": {"rotor_layout": "cross"}, **ROBUST_FIXED},
}
#: The evaluation sets of ``--env track``: the held-out references, and the paper's scenarios A and B.
TRACK_SETS = ("heldout", "paper-a", "paper-b")
#: A successful episode ran to its end without a termination and stayed within this distance of the reference
#: from :data:`METRIC_WINDOW_START_SECS` on (env-core's rule, the envs' ``info["is_success"]``).
SUCCESS_MAX_ERROR_M = _core.SUCCESS_MAX_ERROR_M
#: docs/paper.md §4 metrics are taken from 5 s on; an episode that ended earlier has none (NaN), only its length,
#: return and success.
METRIC_WINDOW_START_SECS = _core.METRIC_WINDOW_START_SECS
#: The table's columns: docs/paper.md §4 metrics (flattened), episode return and success.
METRICS = (
    *_core.TRACKING_METRIC_COLUMNS,
    "rmse_yaw_rad",
    "peak_error_m",
    "residual_error_m",
    "tv_u3",
    "tv_u4",
    "tv_u5",
    "tv_u6",
    "thrust_effort_n2_s",
    "angular_effort",
    "flown_secs",
    "return",
    "success",
)


@dataclass
class Episode:
    """One evaluated episode: ``seed`` is the episode's (the task), ``run`` the training seed of the policy that
    flew it (0 for an expert)."""

    method: str
    set: str
    seed: int
    metrics: dict[str, float]
    time_secs: NDArray[np.float64] = field(default_factory=lambda: np.zeros(0))
    error_m: NDArray[np.float64] = field(default_factory=lambda: np.zeros(0))
    run: int = 0


def _flatten(m: dict[str, Any], ret: float, terminated: bool, flown_secs: float = float("nan")) -> dict[str, float]:
    def num(v: Any) -> float:
        return float("nan") if v is None else float(v)

    out: dict[str, float] = {}
    for i, axis in enumerate("xyz"):
        out[f"rmse_{axis}_m"] = num(m["rmse_m"][i])
        out[f"iae_{axis}_m_s"] = num(m["iae_m_s"][i])
        out[f"itae_{axis}_m_s2"] = num(m["itae_m_s2"][i])
    out["max_error_m"] = num(m["max_error_m"])
    out["rmse_yaw_rad"] = num(m["rmse_yaw_rad"])
    out["yaw_settling_secs"] = num(m["yaw_settling_secs"])
    out["yaw_overshoot_pct"] = num(m["yaw_overshoot_pct"])
    dist = m["disturbances"]
    out["peak_error_m"] = float(np.mean([d["peak_error_m"] for d in dist])) if dist else float("nan")
    out["residual_error_m"] = float(np.mean([d["residual_error_m"] for d in dist])) if dist else float("nan")
    for i in range(4):
        out[f"tv_u{i + 3}"] = num(m["tv_inputs"][i])
    out["thrust_effort_n2_s"] = num(m["thrust_effort_n2_s"])
    out["angular_effort"] = num(m["angular_effort"])
    out["flown_secs"] = flown_secs
    out["return"] = ret
    # The metrics' max_error_m is over the same window as the env's is_success (0 for an episode that ended first).
    out["success"] = float(_core.episode_success(terminated, float(m["max_error_m"])))
    return out


def rollout(env: gym.Env, act: Callable[[NDArray[np.float32]], Any], seed: int) -> tuple[dict[str, Any], float, bool]:
    """Runs one episode of ``env`` (reset with ``seed``) under ``act``; returns (metrics, return, terminated).

    Row k holds the state and reference before action k and the plant input applied during step k; the metrics
    are computed by the benchmark's Rust code.
    """
    base = env.unwrapped
    obs, _ = env.reset(seed=seed)
    times, states, refs, inputs = [], [], [], []
    ret, terminated, truncated = 0.0, False, False
    while not (terminated or truncated):
        times.append(base.time)
        states.append(base.state)
        refs.append(base.reference)
        obs, reward, terminated, truncated, _ = env.step(act(obs))
        inputs.append(base.last_input)
        ret += float(reward)
    config = json.loads(base._internal.config_json())
    scenario = config["scenario"]
    control_dt = scenario["physics_dt_secs"] * scenario["control_decimation"]
    metrics = _core.episode_metrics(
        json.dumps(scenario), np.asarray(times), np.asarray(states), np.asarray(refs), np.asarray(inputs), control_dt
    )
    metrics["_time"] = np.asarray(times)
    metrics["_dt"] = control_dt
    metrics["_error"] = np.linalg.norm(np.asarray(refs)[:, :3] - np.asarray(states)[:, :3], axis=1)
    return metrics, ret, terminated


def _episode(
    method: str, set_name: str, seed: int, result: tuple[dict[str, Any], float, bool], run: int = 0
) -> Episode:
    m, ret, terminated = result
    flown = float(m["_time"][-1] + m["_dt"]) if len(m["_time"]) else 0.0
    row = _flatten(m, ret, terminated, flown)
    if flown <= METRIC_WINDOW_START_SECS:
        row.update(dict.fromkeys(METRICS[: METRICS.index("flown_secs")], float("nan")))
    return Episode(method, set_name, seed, row, m["_time"], m["_error"], run)


def benchmark_row(scenario: str, expert: str, gain_spread: float, seed: int = 0) -> dict[str, float]:
    """The benchmark's metrics for an expert on a paper scenario (``quadgym-bench``'s own code), flattened."""
    # As `quadgym-bench --gain-spread`: the spread applies to the PD-SMC family only.
    config: dict[str, Any] = {"type": expert}
    if expert in ("a-pd-smc", "af-pd-smc"):
        config["gain_spread"] = gain_spread
    letter = scenario.removeprefix("paper-")
    duration = gym.make("quadgym/PaperArc-v0", scenario=letter).unwrapped.core_spec.episode_secs
    m = _core.benchmark_metrics(scenario, json.dumps(config), seed)
    return _flatten(m, float("nan"), False, float(duration))


class _Progress:
    """The training's progress bar (:class:`quadgym._progress.Bar`, with the mean return of the last 20 episodes),
    plus the learning curve (SB3: from VecMonitor's episode infos)."""

    def __init__(self, name: str, total: int) -> None:
        from quadgym._progress import Bar

        self.bar = Bar(name, total)
        self.curve: list[tuple[int, float, int, float]] = []
        self.start = self.bar.start

    def sb3_callback(self) -> Any:
        """The stable-baselines3 callback that feeds this bar."""
        from stable_baselines3.common.callbacks import BaseCallback

        progress = self

        class Callback(BaseCallback):
            def _on_step(self) -> bool:
                for info in self.locals.get("infos", []):
                    ep = info.get("episode")
                    if ep is not None:
                        progress.curve.append(
                            (self.num_timesteps, float(ep["r"]), int(ep["l"]), time.perf_counter() - progress.start)
                        )
                progress.show(self.num_timesteps)
                return True

        return Callback()

    def show(self, done: int, final: bool = False) -> None:
        """Redraws the bar in place on a terminal; elsewhere (logs, CI) prints a line every 10 %."""
        # No mean before the first episode ends (or where the curve comes at the end: the native backend).
        extra = (
            f", mean return (last 20 episodes) {np.mean([c[1] for c in self.curve[-20:]]):8.2f}" if self.curve else ""
        )
        self.bar.update(done, extra, final=final)


def _bc_pretrain(model: Any, demos: dict[str, np.ndarray], epochs: int, seed: int) -> float:
    """Behaviour cloning: fits the policy's deterministic action to the expert's (MSE); returns the last loss."""
    import torch

    torch.manual_seed(seed)
    obs = torch.as_tensor(demos["observations"], dtype=torch.float32)
    act = torch.as_tensor(demos["actions"], dtype=torch.float32)
    policy = model.policy
    params = list(policy.actor.parameters()) if hasattr(policy, "actor") else list(policy.parameters())
    optimizer = torch.optim.Adam(params, lr=1e-3)
    rng = np.random.default_rng(seed)
    loss_value = float("nan")
    for _ in range(epochs):
        order = rng.permutation(len(obs))
        for start in range(0, len(obs), 256):
            idx = torch.as_tensor(order[start : start + 256])
            if hasattr(policy, "actor"):  # SAC: the squashed mean action
                pred = policy.actor(obs[idx], deterministic=True)
            else:  # PPO: the Gaussian's mean
                pred = policy.get_distribution(obs[idx]).get_actions(deterministic=True)
            loss = torch.nn.functional.mse_loss(pred, act[idx])
            optimizer.zero_grad()
            loss.backward()
            optimizer.step()
            loss_value = float(loss.detach())
    return loss_value


@dataclass
class Trained:
    """A trained policy and how it was made: ``name`` names its files (``<method>-seed<k>`` with several seeds),
    ``method`` its rows (empty: ``name``), ``seed`` its training seed."""

    name: str
    algo: str
    env_kwargs: dict[str, Any]
    model: Any
    curve: list[tuple[int, float, int, float]]
    wall_secs: float
    bc_loss: float | None = None
    method: str = ""
    seed: int = 0
    #: The env steps the policy trained for (a backend rounds the budget to whole updates).
    steps_done: int = 0

    @property
    def label(self) -> str:
        """The method's name in the tables."""
        return self.method or self.name


#: The validation episodes of the best-model checkpoint: seeds ``20_000 + i``, neither training's (which start at
#: ``--seed``) nor the held-out set's.
VALIDATION_SEED = 20_000


def validation_return(policy: Any, env_id: str, env_kwargs: dict[str, Any], episodes: int) -> float:
    """The mean return of ``policy`` (deterministic) over the first episode of ``episodes`` envs of ``env_id``
    seeded ``VALIDATION_SEED + i``, flown side by side in the native batch."""
    venv = gym.make_vec(env_id, num_envs=episodes, vectorization_mode="vector_entry_point", **env_kwargs)
    try:
        obs, _ = venv.reset(seed=VALIDATION_SEED)
        total, alive = np.zeros(episodes), np.ones(episodes, dtype=bool)
        while alive.any():
            obs, reward, terminated, truncated, _ = venv.step(policy.predict(obs, deterministic=True)[0])
            total += np.where(alive, reward, 0.0)
            alive &= ~(terminated | truncated)
    finally:
        venv.close()
    return float(total.mean())


@dataclass
class Checkpoints:
    """When and where a training saves its checkpoints (``--checkpoint-every``, ``--eval-every``): the latest,
    ``models/<name>-last.<ext>``, every ``every`` env steps (and on Ctrl-C for SB3), and the best on validation,
    ``models/<name>-best.<ext>``, whenever :func:`validation_return` over ``val_refs`` episodes, measured every
    ``eval_every`` env steps, beats the best so far. Each file gets its description (``.json``) with the env steps
    done; ``--resume`` continues from ``-last``."""

    out: Path
    name: str
    ext: str
    describe: Callable[[Path, int], None]
    env_id: str = "quadgym/Track-v0"
    env_kwargs: dict[str, Any] = field(default_factory=dict)
    every: int = 0
    eval_every: int = 0
    val_refs: int = 3
    best_return: float = -math.inf
    validation: list[tuple[int, float]] = field(default_factory=list)
    _next_save: int = 0
    _next_eval: int = 0

    def path(self, kind: str = "") -> Path:
        """``models/<name><-kind>.<ext>`` (``kind`` empty: the final model)."""
        return self.out / "models" / f"{self.name}{'-' + kind if kind else ''}{self.ext}"

    def start(self, done: int) -> None:
        """Schedules the first checkpoints after ``done`` env steps (a resumed run's)."""
        self._next_save = done + self.every if self.every else 0
        self._next_eval = done + self.eval_every if self.eval_every else 0

    def save(self, kind: str, done: int, write: Callable[[Path], None]) -> None:
        """Writes checkpoint ``kind`` through ``write(path)``, then its description."""
        path = self.path(kind)
        path.parent.mkdir(parents=True, exist_ok=True)
        write(path)
        self.describe(path, done)

    def step(self, done: int, write: Callable[[Path], None], policy: Any) -> None:
        """Called by the training with the env steps done, how to write a checkpoint, and the current policy."""
        if self.every and done >= self._next_save:
            self.save("last", done, write)
            while self._next_save <= done:
                self._next_save += self.every
        if self.eval_every and done >= self._next_eval:
            value = validation_return(policy, self.env_id, self.env_kwargs, self.val_refs)
            self.validation.append((done, value))
            if value > self.best_return:
                self.best_return = value
                self.save("best", done, write)
            while self._next_eval <= done:
                self._next_eval += self.eval_every


def train(
    algo: str,
    steps: int,
    n_envs: int,
    seed: int,
    env_kwargs: dict[str, Any],
    out: Path,
    warm_start: bool = False,
    bc_steps: int = 20_000,
    name: str | None = None,
    env_id: str = "quadgym/Track-v0",
    checkpoints: Checkpoints | None = None,
    resume: tuple[Path, int] | None = None,
) -> Trained:
    """Trains ``algo`` ("ppo" or "sac") on ``env_id`` for ``steps`` env steps; saves the model.

    ``checkpoints`` saves the periodic and best checkpoints on the way; ``resume`` is ``(checkpoint, steps done)``:
    its weights and optimizer state (read as data, ``set_parameters``) into a fresh model that trains the
    remaining ``steps - done`` env steps, its step counter going on from ``done``. The envs start fresh episodes
    seeded ``seed + done`` and SB3's rollout buffer starts empty, so a resumed run is reproducible but not
    bit-identical to an uninterrupted one."""
    try:
        from stable_baselines3 import PPO, SAC
        from stable_baselines3.common.vec_env import VecMonitor
    except ImportError as e:  # pragma: no cover - depends on the environment
        raise ConfigError("quadgym-compare needs stable-baselines3: pip install 'quadgym[sb3]'") from e
    from quadgym.sb3 import QuadgymVecEnv

    name = name or (algo + ("+bc" if warm_start else ""))
    from stable_baselines3.common.logger import Logger, configure

    from quadgym.train._tracking import tensorboard_available

    done_before = resume[1] if resume is not None else 0
    venv = VecMonitor(QuadgymVecEnv(env_id, num_envs=n_envs, seed=seed + done_before, **env_kwargs))
    common: dict[str, Any] = {"seed": seed + done_before, "device": "cpu", "verbose": 0}
    if algo == "ppo":
        model = PPO("MlpPolicy", venv, n_steps=max(16, 1024 // n_envs), batch_size=256, **common)
    elif algo == "sac":
        model = SAC("MlpPolicy", venv, learning_starts=min(1000, steps // 4), **common)
    else:
        raise ConfigError(f"unknown algorithm {algo!r}; allowed: {', '.join(map(repr, ALGOS))}")
    if tensorboard_available():
        # Into OUT/tb/<name>/ itself, as the other backends (SB3's own tensorboard_log would add a run number).
        model.set_logger(configure(str(out / "tb" / name), ["tensorboard"]))
    else:
        # Without tensorboard SB3 would open a logger that writes nothing into a fresh /tmp/SB3-<date> folder.
        model.set_logger(Logger(folder=None, output_formats=[]))
    start = time.perf_counter()
    bc_loss = None
    if warm_start:
        from quadgym import collect_demonstrations

        demos = collect_demonstrations(env_id, bc_steps, expert="af-pd-smc", seed=seed, **env_kwargs)
        bc_loss = _bc_pretrain(model, demos, epochs=5, seed=seed)
    if resume is not None:
        model.set_parameters(str(resume[0]), exact_match=True, device="cpu")
        model.num_timesteps = done_before
    progress = _Progress(name, steps)
    (out / "models").mkdir(parents=True, exist_ok=True)
    callbacks = [progress.sb3_callback()]
    if checkpoints is not None:
        from stable_baselines3.common.callbacks import BaseCallback

        ckpt = checkpoints
        ckpt.start(done_before)

        class Saver(BaseCallback):
            # At a rollout's start the previous rollout's update has run: the run's state is whole there, and a
            # resumed run that goes on from it collects as many rollouts as an uninterrupted one.
            def _on_rollout_start(self) -> None:
                if self.num_timesteps > done_before:
                    ckpt.step(self.num_timesteps, lambda p: self.model.save(p), self.model)

            def _on_step(self) -> bool:
                return True

        callbacks.append(Saver())
    try:
        model.learn(total_timesteps=steps - done_before, callback=callbacks, reset_num_timesteps=resume is None)
    except KeyboardInterrupt:
        # What was learnt so far is kept as the latest checkpoint, which --resume continues from.
        if checkpoints is not None:
            checkpoints.save("last", model.num_timesteps, lambda p: model.save(p))
        else:
            model.save(out / "models" / f"{name}-interrupted.zip")
        venv.close()
        raise
    progress.show(steps, final=True)
    wall = time.perf_counter() - start
    model.save(out / "models" / f"{name}.zip")
    venv.close()
    return Trained(name, algo, env_kwargs, model, progress.curve, wall, bc_loss, steps_done=model.num_timesteps)


def train_fast(
    steps: int,
    n_envs: int,
    seed: int,
    env_kwargs: dict[str, Any],
    out: Path,
    name: str,
    checkpoints: Checkpoints | None = None,
    resume: tuple[Path, int] | None = None,
    env_id: str = "quadgym/Track-v0",
) -> Trained:
    """Trains PPO with the fast backend (:mod:`quadgym.train.fast`, skrl) on ``env_id``; saves a checkpoint.
    ``checkpoints`` and ``resume`` (``(checkpoint, steps done)``: the remaining steps from there) as
    :func:`train`'s. On ``quadgym/Robust-v0`` the networks are :data:`FAST_ROBUST_HIDDEN` wide."""
    from quadgym.train.fast import FastPPO, train_ppo

    done_before = resume[1] if resume is not None else 0
    if checkpoints is not None:
        checkpoints.start(done_before)

    progress = _Progress(name, steps)

    def show(done: int, curve: list[tuple[int, float, int, float]]) -> None:
        progress.curve = curve
        progress.show(done)

    from quadgym.train._tracking import tensorboard_available

    fast = train_ppo(
        env_id,
        steps - done_before,
        n_envs,
        seed,
        env_kwargs,
        settings=FastPPO(hidden=FAST_ROBUST_HIDDEN) if env_id == "quadgym/Robust-v0" else None,
        checkpoint=out / "models" / f"{name}.pt",
        on_progress=show,
        resume=None if resume is None else resume[0],
        tensorboard=out / "tb" / name if tensorboard_available() else None,
        progress=False,  # the comparison's own bar, with the mean return
        on_update=None if checkpoints is None else lambda done, save, policy: checkpoints.step(done, save, policy),
    )
    progress.show(steps, final=True)
    return Trained(name, "ppo", env_kwargs, fast, fast.curve, fast.wall_secs, steps_done=fast.steps_done)


def train_native(
    steps: int,
    n_envs: int,
    seed: int,
    env_kwargs: dict[str, Any],
    out: Path,
    name: str,
    env_id: str = "quadgym/Track-v0",
) -> Trained:
    """Trains PPO with the native learner (:mod:`quadgym.train.native`) on ``env_id`` and saves it as a
    fast-backend checkpoint; the policy evaluated is that checkpoint read back (so that ``--load`` of it gives
    the same rows). TensorBoard's ``rollout/*`` scalars and ``time/fps`` (env steps per second of training so
    far) are written after the training, once per update, from its curve (the other backends write theirs during
    the training)."""
    from quadgym.train import fast, native

    progress = _Progress(name, steps)
    clock: list[tuple[int, float]] = []  # (env steps, training secs) after each update

    def on_update(done: int, secs: float, _policy: Any) -> None:
        clock.append((done, secs))
        progress.show(done)

    run = native.train_ppo(env_id, steps, n_envs, seed, env_kwargs, progress=False, on_update=on_update)
    clock.append((run.steps_done, run.wall_secs))
    progress.show(steps, final=True)
    path = run.save(out / "models" / f"{name}.pt")
    from quadgym.train._tracking import RolloutMeans, Scalars, tensorboard_available

    if tensorboard_available():
        scalars, means, episodes = Scalars(out / "tb" / name), RolloutMeans(), iter(run.curve)
        pending = next(episodes, None)
        for done, secs in clock:
            while pending is not None and pending[0] <= done:
                means.episode(pending[1], pending[2], pending[4])
                pending = next(episodes, None)
            scalars.add(done, {**means.values(), "time/fps": done / secs})
        scalars.close()
    curve = [c[:4] for c in run.curve]
    return Trained(name, "ppo", env_kwargs, fast.load_policy(path), curve, run.wall_secs, steps_done=run.steps_done)


def train_rllib(
    algo: str,
    steps: int,
    env_runners: int,
    envs_per_runner: int,
    seed: int,
    env_kwargs: dict[str, Any],
    out: Path,
    name: str,
    address: str | None = None,
    checkpoints: Checkpoints | None = None,
    resume: tuple[Path, int] | None = None,
) -> Trained:
    """Trains ``algo`` with Ray RLlib (:mod:`quadgym.train.rllib`) on ``quadgym/Track-v0``; saves a checkpoint folder.

    Joins the Ray cluster at ``address`` (``auto``, ``ray://host:port`` or ``host:port``) or, without one, starts
    a local Ray instance for the run (and shuts it down afterwards). The learning curve holds one row per
    training iteration: the runners' mean episode return and length over their recent episodes.

    ``checkpoints`` are taken after training iterations; each is the module's weights file (what ``--load``
    reads) with the learner's module and optimizer state in it (:func:`quadgym.train.rllib.learner_state`, data
    only). ``resume`` is ``(checkpoint, steps done)``: a fresh algorithm, seeded ``seed + done`` (fresh episodes),
    takes that learner state and trains the remaining env steps, so a resumed run is reproducible but not
    bit-identical to an uninterrupted one.
    """
    from quadgym.train import rllib

    r = rllib._ray()
    rllib.check_address(address)
    done_before = resume[1] if resume is not None else 0
    restored = None
    if resume is not None:
        restored = _rllib_checkpoint(resume[0], algo, env_kwargs)
    config = rllib.algorithm_config(
        algo,
        "quadgym/Track-v0",
        env_runners=env_runners,
        envs_per_runner=envs_per_runner,
        seed=seed + done_before,
        env_kwargs=env_kwargs,
    )
    own_ray = not r.ray.is_initialized()
    if own_ray:
        r.ray.init(address=address, include_dashboard=False, log_to_driver=False)
    try:
        cpus = r.ray.cluster_resources().get("CPU", 0.0)
        if env_runners > cpus:
            raise ConfigError(f"--env-runners {env_runners} needs {env_runners} CPUs; the Ray cluster has {cpus:g}")
        from quadgym.train._tracking import ROLLOUT_TAGS, Scalars, flatten, tensorboard_available

        algorithm = config.build_algo()
        if restored is not None:
            rllib.restore_learner_state(algorithm, restored)
        progress = _Progress(name, steps)
        scalars = Scalars(out / "tb" / name) if tensorboard_available() else None
        done = done_before

        def save(path: Path) -> None:
            state = rllib.learner_state(algorithm)
            rllib.save_module(
                algorithm.get_module(), path, algo=algo, env_id="quadgym/Track-v0", env_kwargs=env_kwargs,
                seed=seed, learner=state, steps_done=done,
            )  # fmt: skip

        if checkpoints is not None:
            checkpoints.start(done)
        try:
            while done < steps:
                result = algorithm.train()
                runners = result.get("env_runners", {})
                done = done_before + int(runners.get("num_env_steps_sampled_lifetime", done - done_before))
                if checkpoints is not None and done < steps:
                    checkpoints.step(done, save, rllib.RllibPolicy(algorithm.get_module()))
                mean = runners.get("episode_return_mean")
                if mean is not None and np.isfinite(mean):
                    length = int(runners.get("episode_len_mean", 0))
                    progress.curve.append((done, float(mean), length, time.perf_counter() - progress.start))
                if scalars is not None:
                    # RLlib's own results per iteration, and the rollout means under the names all backends write.
                    values = flatten("env_runners", runners, flatten("learners", result.get("learners", {})))
                    own = ("episode_return_mean", "episode_len_mean", rllib.SUCCESS_METRIC)
                    values |= {tag: runners[key] for tag, key in zip(ROLLOUT_TAGS, own, strict=True) if key in runners}
                    scalars.add(done, values)
                progress.show(min(done, steps))
        finally:
            if scalars is not None:
                scalars.close()
        progress.show(steps, final=True)
        wall = time.perf_counter() - progress.start
        (out / "models").mkdir(parents=True, exist_ok=True)
        algorithm.save_to_path(str((out / "models" / name).resolve()))
        module = algorithm.get_module()
        # Beside RLlib's own checkpoint (restored by unpickling): the weights and the learner's state as data, which
        # --load and --resume read.
        weights = out / "models" / f"{name}.pt"
        save(weights)
        policy = rllib.RllibPolicy(module)
        algorithm.stop()
    finally:
        if own_ray:
            r.ray.shutdown()
    return Trained(name, algo, env_kwargs, policy, progress.curve, wall, steps_done=done)


def _rllib_checkpoint(path: Path, algo: str, env_kwargs: dict[str, Any]) -> dict[str, Any]:
    """The learner state of an RLlib checkpoint that ``train_rllib`` wrote, read as data and checked against the
    training that resumes from it."""
    import torch

    from quadgym.train import fast

    state = fast.read_torch_data(torch, path)
    if not isinstance(state, dict) or state.get("format") != saved.RLLIB_FORMAT or "learner" not in state:
        raise ConfigError(f"cannot resume from {str(path)!r}: it is not an RLlib checkpoint of quadgym-compare")
    if state["algo"] != algo or state["env_id"] != "quadgym/Track-v0":
        raise ConfigError(f"cannot resume from {str(path)!r}: it trained {state['algo']} on {state['env_id']}")
    if dict(state["env_kwargs"]) != env_kwargs:
        raise ConfigError(
            f"cannot resume from {str(path)!r}: it trained with the options {dict(state['env_kwargs'])}, "
            f"not {env_kwargs}"
        )
    return dict(state["learner"])


def tune_sweep(
    trials: int,
    steps: int,
    env_runners: int,
    envs_per_runner: int,
    seed: int,
    mode: str,
    out: str | Path,
    address: str | None = None,
) -> list[dict[str, Any]]:
    """``quadgym-compare --backend rllib --tune K``: :func:`quadgym.train.rllib.sweep` on ``Track-v0`` on the cluster at
    ``address`` (None: a local Ray instance for the run); prints the trials, best first, and writes ``tune.csv``."""
    from quadgym.train import rllib

    r = rllib._ray()
    if mode not in ("direct", "residual"):
        raise ConfigError(f"invalid mode={mode!r}; allowed values: 'direct', 'residual'")
    rllib.check_address(address)
    own_ray = not r.ray.is_initialized()
    if own_ray:
        r.ray.init(address=address, include_dashboard=False, log_to_driver=False)
    try:
        env_kwargs = {"action_mode": "residual" if mode == "residual" else "thrust_accel"}
        rows = rllib.sweep(
            trials,
            steps,
            out,
            env_runners=env_runners,
            envs_per_runner=envs_per_runner,
            seed=seed,
            env_kwargs=env_kwargs,
        )
    finally:
        if own_ray:
            r.ray.shutdown()
    print(f"{'lr':>10} {'epochs':>6} {'iterations':>10} {'env steps':>10} {'return':>10}")
    for row in rows:
        print(
            f"{row['lr']:10.2e} {row['num_epochs']:6d} {row['iterations']:10d} {row['env_steps']:10.0f}"
            f" {row['episode_return_mean']:10.2f}"
        )
    print(f"wrote {Path(out) / 'tune.csv'}", file=sys.stderr)
    return rows


def evaluate_robust(
    trained: Sequence[Trained],
    eval_refs: int,
    gain_spread: float = 0.02,
    into: list[Episode] | None = None,
    sets: Sequence[str] | None = None,
    experts: bool = True,
    progress: bool | None = None,
) -> list[Episode]:
    """``--env robust``: the policies and (``experts``) the experts on :data:`ROBUST_SETS` (or those named in
    ``sets``), each in ``quadgym/Robust-v0``; ``progress``: a bar over the episodes (None: on a terminal).

    The episodes are appended to ``into`` (a new list by default) as they are flown, and returned."""
    from quadgym._progress import Bar, wanted

    seeds = [HELDOUT_SEED + i for i in range(eval_refs)]
    episodes: list[Episode] = [] if into is None else into
    chosen = [x for x in ROBUST_SETS if sets is None or x in sets]
    total = len(chosen) * (len(trained) + (len(EXPERTS) if experts else 0)) * len(seeds)
    bar = Bar("evaluation", total, "episodes") if wanted(progress) else None
    start = len(episodes)

    def tick() -> None:
        if bar is not None:
            bar.update(len(episodes) - start)

    for set_name, kwargs in ROBUST_SETS.items():
        if set_name not in chosen:
            continue
        for t in trained:
            policy = t.model
            with gym.make("quadgym/Robust-v0", **{**t.env_kwargs, **kwargs}) as env:
                for s in seeds:
                    act = lambda o, p=policy: p.predict(o, deterministic=True)[0]  # noqa: E731
                    episodes.append(_episode(t.label, set_name, s, rollout(env, act, s), t.seed))
                    tick()
        for expert in EXPERTS if experts else ():
            with gym.make("quadgym/Robust-v0", gain_spread=gain_spread, **kwargs) as env:
                base = env.unwrapped
                for s in seeds:
                    result = rollout(env, lambda _o, e=expert, b=base: b.expert_action(e), s)
                    episodes.append(_episode(expert, set_name, s, result))
                    tick()
    if bar is not None:
        bar.close()
    return episodes


def _slug(name: str) -> str:
    """``name`` as a file or folder name: letters, digits, ``-`` and ``+`` kept, anything else ``_``."""
    return "".join(c if c.isalnum() or c in "-+" else "_" for c in name)


def evaluate(
    trained: Sequence[Trained],
    eval_refs: int,
    mode: str,
    gain_spread: float = 0.02,
    paper: bool = True,
    record: dict[str, str] | None = None,
    into: list[Episode] | None = None,
    video: Path | None = None,
    sets: Sequence[str] | None = None,
    experts: bool = True,
    progress: bool | None = None,
) -> list[Episode]:
    """Evaluates the policies and (``experts``) the experts on the held-out references and the paper scenarios
    (:data:`TRACK_SETS`, or those of them named in ``sets``; ``paper=False`` leaves the paper's out);
    ``progress``: a bar over the episodes flown in envs (None: on a terminal).

    With ``record`` (``{"rrd": path, "mcap": path}``) every env-evaluated episode is recorded, one file per method
    and set (``eval.mcap`` → ``eval-<method>-<set>.mcap``). With ``video`` (a folder), each method's first
    held-out episode is also filmed (``render_mode="rgb_array"`` and gymnasium's ``RecordVideo``) into
    ``<video>/<method>/heldout-episode-0.mp4`` (a folder per method: ``RecordVideo`` warns when it writes into one
    that exists). The episodes are appended to ``into`` (a new list by default) as
    they are flown, and returned.
    """
    from quadgym.wrappers import RecordEpisode

    seeds = [HELDOUT_SEED + i for i in range(eval_refs)]
    episodes: list[Episode] = [] if into is None else into
    chosen = [x for x in TRACK_SETS if (sets is None or x in sets) and (paper or x == "heldout")]
    heldout, letters = "heldout" in chosen, [x.removeprefix("paper-") for x in chosen if x != "heldout"]
    from quadgym._progress import Bar, wanted

    base_rows = int(mode == "residual" and experts)  # the residual policies' a=0 baseline
    total = (len(trained) + (len(EXPERTS) if experts else 0) + base_rows) * (len(seeds) if heldout else 0)
    total += (len(trained) + base_rows) * len(letters)
    bar = Bar("evaluation", total, "episodes") if wanted(progress) else None
    flown = [0]

    def make(env_id: str, method: str, set_name: str, **kwargs: Any) -> gym.Env:
        filmed = video is not None and set_name == "heldout"
        env = gym.make(env_id, **kwargs, **({"render_mode": "rgb_array"} if filmed else {}))
        if video is not None and filmed:
            folder = video / _slug(method)
            env = gym.wrappers.RecordVideo(
                env, str(folder), episode_trigger=lambda e: e == 0, name_prefix=set_name, disable_logger=True
            )
        if record:
            slug = _slug(f"{method}-{set_name}")
            paths = {k: str(Path(v).with_name(f"{Path(v).stem}-{slug}{Path(v).suffix}")) for k, v in record.items()}
            env = RecordEpisode(env, label=method, **paths)
        return env

    def fly(method: str, set_name: str, env: gym.Env, act: Callable[[Any], Any], seed: int, run: int = 0) -> None:
        episodes.append(_episode(method, set_name, seed, rollout(env, act, seed), run))
        flown[0] += 1
        if bar is not None:
            bar.update(flown[0])

    for t in trained:
        policy = t.model

        def act(o: Any, p: Any = policy) -> Any:
            return p.predict(o, deterministic=True)[0]

        # Files (recordings, videos) are named per trained policy, rows per method.
        task = evaluation_kwargs(t.env_kwargs)
        if heldout:
            with make("quadgym/Track-v0", t.name, "heldout", **task) as env:
                for s in seeds:
                    fly(t.label, "heldout", env, act, s, t.seed)
        for letter in letters:
            with make("quadgym/PaperArc-v0", t.name, f"paper-{letter}", scenario=letter, **task) as env:
                fly(t.label, f"paper-{letter}", env, act, 0, t.seed)
    for expert in EXPERTS if experts else ():
        if heldout:
            with make(
                "quadgym/Track-v0", expert, "heldout", action_mode="thrust_accel", gain_spread=gain_spread
            ) as env:
                base = env.unwrapped
                for s in seeds:
                    fly(expert, "heldout", env, lambda _o, e=expert, b=base: b.expert_action(e), s)
        if letters:
            for letter in letters:
                episodes.append(
                    Episode(expert, f"paper-{letter}", 0, benchmark_row(f"paper-{letter}", expert, gain_spread))
                )
    if mode == "residual" and experts:
        # The residual policies' own baseline: AF-PD-SMC inside the same env (100 Hz control), zero correction.
        name = "af-pd-smc (residual, a=0)"
        if heldout:
            with make("quadgym/Track-v0", name, "heldout", action_mode="residual", gain_spread=gain_spread) as env:
                zero = np.zeros(env.action_space.shape, dtype=np.float32)
                for s in seeds:
                    fly(name, "heldout", env, lambda _o, z=zero: z, s)
        for letter in letters:
            kwargs = {"scenario": letter, "action_mode": "residual", "gain_spread": gain_spread}
            with make("quadgym/PaperArc-v0", name, f"paper-{letter}", **kwargs) as env:
                zero = np.zeros(env.action_space.shape, dtype=np.float32)
                fly(name, f"paper-{letter}", env, lambda _o, z=zero: z, 0)
    if bar is not None:
        bar.close()
    return episodes


def summarise(episodes: Sequence[Episode]) -> list[dict[str, Any]]:
    """One row per (method, set): the mean of each metric over the set's episodes (NaN-aware), and the count."""
    keys: dict[tuple[str, str], list[Episode]] = {}
    for e in episodes:
        keys.setdefault((e.method, e.set), []).append(e)
    rows = []
    for (method, set_name), eps in keys.items():
        row: dict[str, Any] = {"method": method, "set": set_name, "episodes": len(eps)}
        for k in METRICS:
            values = [e.metrics[k] for e in eps if not math.isnan(e.metrics[k])]
            row[k] = float(np.mean(values)) if values else float("nan")
        rows.append(row)
    return rows


def _table(rows: Sequence[dict[str, Any]]) -> str:
    cols = (
        "rmse_x_m",
        "rmse_y_m",
        "rmse_z_m",
        "max_error_m",
        "tv_u4",
        "angular_effort",
        "flown_secs",
        "return",
        "success",
    )
    w = max([8, *(len(r["set"]) for r in rows)])
    head = f"{'method':<28} {'set':<{w}} {'n':>3} " + " ".join(f"{c:>14}" for c in cols)
    lines = [head, "-" * len(head)]
    for r in rows:
        vals = " ".join(f"{r[c]:>14.4g}" for c in cols)
        lines.append(f"{r['method']:<28} {r['set']:<{w}} {r['episodes']:>3} {vals}")
    return "\n".join(lines)


def _plots(out: Path, trained: Sequence[Trained], episodes: Sequence[Episode]) -> list[Path]:
    plots = out / "plots"
    plots.mkdir(parents=True, exist_ok=True)
    written = []
    if trained:
        series = []
        for t in trained:
            if t.curve:
                x = np.array([c[0] for c in t.curve], dtype=float)
                y = np.array([c[1] for c in t.curve], dtype=float)
                k = max(1, min(20, len(y) // 5))
                smooth = np.convolve(y, np.ones(k) / k, mode="valid")
                series.append((t.name, x[k - 1 :], smooth))
        if series:
            path = plots / "learning_curves.svg"
            _core.plot_lines(str(path), "learning curves (episode return, moving mean)", "env steps", "return", series)
            written.append(path)
    for set_name in sorted({e.set for e in episodes}):
        series = [(e.method, e.time_secs, e.error_m) for e in episodes if e.set == set_name and len(e.time_secs)]
        seen: set[str] = set()
        first = []
        for s in series:
            if s[0] not in seen:
                seen.add(s[0])
                first.append(s)
        if first:
            path = plots / f"tracking_error_{set_name}.svg"
            _core.plot_lines(str(path), f"tracking error |r - p|, {set_name} (first episode)", "t [s]", "m", first)
            written.append(path)
    return written


def _has_rliable() -> bool:
    import importlib.util

    return importlib.util.find_spec("rliable") is not None


#: The columns of the seed-statistics table (all of :data:`quadgym.train.stats.STATS_METRICS` are in stats.csv).
STATS_TABLE_METRICS = ("rmse_x_m", "rmse_y_m", "rmse_z_m", "rmse_yaw_rad", "tv_u4", "success")


def _seed_stats(episodes: Sequence[Episode]) -> list[dict[str, Any]]:
    from quadgym.train import stats

    return stats.seed_statistics(episodes)


def _stats_table(stats_rows: Sequence[dict[str, Any]]) -> str:
    """IQM [95 % CI] (success: the mean) per method and set for :data:`STATS_TABLE_METRICS`, runs × episodes in the
    ``n`` column."""
    by_key: dict[tuple[str, str], dict[str, dict[str, Any]]] = {}
    for r in stats_rows:
        by_key.setdefault((r["method"], r["set"]), {})[r["metric"]] = r
    w = max([8, *(len(s) for _, s in by_key)])
    head = f"{'IQM [95 % CI], success: mean':<28} {'set':<{w}} {'n':>6} " + " ".join(
        f"{c:>26}" for c in STATS_TABLE_METRICS
    )
    lines = [head, "-" * len(head)]
    for (method, set_name), metrics in by_key.items():
        first = next(iter(metrics.values()))
        cells = []
        for c in STATS_TABLE_METRICS:
            r = metrics.get(c)
            text = "-" if r is None else "{:.4g} [{:.4g}, {:.4g}]".format(r["estimate"], r["ci_low"], r["ci_high"])
            cells.append(f"{text:>26}")
        n = f"{first['runs']}x{first['tasks']}"
        lines.append(f"{method:<28} {set_name:<{w}} {n:>6} " + " ".join(cells))
    return "\n".join(lines)


def _profile_plots(out: Path, episodes: Sequence[Episode]) -> list[Path]:
    """The performance profiles of the axis and yaw RMSEs, one PNG per set of several episodes."""
    from quadgym.train import stats

    written = []
    for set_name in dict.fromkeys(e.set for e in episodes):
        if len({e.seed for e in episodes if e.set == set_name}) > 1:
            path = out / "plots" / f"profiles_{set_name}.png"
            metrics = ("rmse_x_m", "rmse_y_m", "rmse_z_m", "rmse_yaw_rad")
            written.append(stats.plot_profiles(episodes, set_name, metrics, path))
    return written


def _write(
    out: Path,
    rows: Sequence[dict[str, Any]],
    episodes: Sequence[Episode],
    trained: Sequence[Trained],
    meta: dict[str, Any],
    stats_rows: Sequence[dict[str, Any]] = (),
) -> None:
    out.mkdir(parents=True, exist_ok=True)
    with (out / "results.csv").open("w", newline="") as fh:
        w = csv.DictWriter(fh, fieldnames=["method", "set", "episodes", *METRICS])
        w.writeheader()
        w.writerows(rows)
    with (out / "episodes.csv").open("w", newline="") as fh:
        w = csv.DictWriter(fh, fieldnames=["method", "run", "set", "seed", *METRICS])
        w.writeheader()
        for e in episodes:
            w.writerow({"method": e.method, "run": e.run, "set": e.set, "seed": e.seed, **e.metrics})
    if stats_rows:
        with (out / "stats.csv").open("w", newline="") as fh:
            w = csv.DictWriter(fh, fieldnames=list(stats_rows[0]))
            w.writeheader()
            w.writerows(stats_rows)
    (out / "curves").mkdir(exist_ok=True)
    for t in trained:
        with (out / "curves" / f"{t.name}.csv").open("w", newline="") as fh:
            w = csv.writer(fh)
            w.writerow(["timesteps", "episode_return", "episode_length", "wall_secs"])
            w.writerows(t.curve)

    def clean(v: Any) -> Any:
        return None if isinstance(v, float) and math.isnan(v) else v

    doc = {
        **meta,
        "training": [
            {
                "name": t.name,
                "method": t.label,
                "seed": t.seed,
                "algo": t.algo,
                "env": t.env_kwargs,
                "wall_secs": clean(t.wall_secs),
                "bc_loss": t.bc_loss,
            }
            for t in trained
        ],
        "results": [{k: clean(v) for k, v in r.items()} for r in rows],
        "stats": [{k: clean(v) for k, v in r.items()} for r in stats_rows],
    }
    (out / "results.json").write_text(json.dumps(doc, indent=2))


@dataclass
class Comparison:
    """What :func:`run` produced: the summary rows, the trained policies and every evaluated episode."""

    rows: list[dict[str, Any]]
    trained: list[Trained]
    episodes: list[Episode]
    table: str


class Interrupted(KeyboardInterrupt):
    """Ctrl-C during :func:`run`, after it wrote what it had: ``summary`` says what and where."""

    def __init__(self, summary: str) -> None:
        super().__init__(summary)
        self.summary = summary


def _writable(out: Path) -> None:
    """A ConfigError naming ``out`` unless a file can be created in it (checked before any training)."""
    try:
        out.mkdir(parents=True, exist_ok=True)
        probe = out / ".quadgym-compare-write-check"
        probe.write_text("")
        probe.unlink()
    except OSError as e:
        raise ConfigError(f"--out {str(out)!r} is not a writable folder: {e.strerror or e}") from e


def run(
    algos: Sequence[str] = ("ppo",),
    steps: int | None = None,
    n_envs: int = 8,
    seed: int = 0,
    mode: str = "direct",
    warm_start: str = "none",
    bc_steps: int = 20_000,
    eval_refs: int = 5,
    out: str | Path = "runs/compare",
    rrd: str | None = None,
    mcap: str | None = None,
    plots: bool = True,
    paper: bool = True,
    backend: str = "sb3",
    env_runners: int = 1,
    address: str | None = None,
    task: str = "track",
    video: bool = False,
    seeds: int = 1,
    wandb: bool = False,
    load: Sequence[str | Path] = (),
    checkpoint_every: int = 0,
    eval_every: int = 0,
    val_refs: int = 3,
    resume: bool = False,
    yaw_weight: float | None = None,
    action_mode: str | None = None,
) -> Comparison:
    """Trains, evaluates and writes everything (see the module docstring).

    ``steps`` defaults to :func:`default_steps`. ``yaw_weight`` trains Track-v0's yaw task (:func:`yaw_task`;
    the methods are named ``<method>+yaw<weight>``). ``action_mode`` is ``--env robust``'s (None: Robust-v0's
    rotor speeds; another mode names the methods ``<method>-<mode>``). For ``backend="rllib"``, ``n_envs`` is the
    number of envs per EnvRunner, ``env_runners`` the number of EnvRunners and ``address`` the Ray cluster to join
    (None: a local one for the run).

    On Ctrl-C it stops, writes the rows of the episodes evaluated so far (``results.json`` says
    ``"interrupted": true``; models already trained stay in ``models/``, an SB3 model cut short is saved as
    ``<name>-interrupted.zip``) and raises :class:`Interrupted`.

    ``load`` (model files of any backend, :func:`quadgym.train.saved.load`) skips the training: those policies are
    evaluated beside the experts, each under the method and seed it was trained as. They must have been trained
    on this comparison's env and action mode.

    ``checkpoint_every`` and ``eval_every`` (env steps; 0: none) save :class:`Checkpoints` on the way (every
    backend); ``resume`` continues each training from its ``models/<name>-last`` checkpoint in ``out`` (a
    model already trained to ``steps`` is evaluated as saved, one without a checkpoint trains from the start).
    """
    if steps is None:
        steps = default_steps(backend, task)
    if task not in TASKS:
        raise ConfigError(f"invalid env={task!r}; allowed values: {', '.join(map(repr, TASKS))}")
    if task == "robust" and (backend in ("rllib", "native") or warm_start != "none" or mode != "direct"):
        raise ConfigError(
            "--env robust trains with stable-baselines3 or the fast backend in direct mode (rotor speeds), without "
            "--warm-start"
        )
    if yaw_weight is not None and task != "track":
        raise ConfigError("--yaw-weight is Track-v0's yaw task (--env track)")
    if action_mode is not None and task != "robust":
        raise ConfigError("--action-mode is --env robust's (Track-v0 takes --mode)")
    if backend not in BACKENDS:
        raise ConfigError(f"invalid backend={backend!r}; allowed values: {', '.join(map(repr, BACKENDS))}")
    for a in algos:
        allowed = BACKEND_ALGOS[backend]
        if a not in allowed:
            raise ConfigError(
                f"unknown algorithm {a!r} for backend {backend!r}; allowed: {', '.join(map(repr, allowed))}"
            )
    if backend != "sb3" and warm_start != "none":
        raise ConfigError(f"--warm-start bc is a stable-baselines3 option; the {backend} backend starts cold")
    positive_int("env_runners", env_runners)
    if video:
        if task == "robust":
            raise ConfigError("--video films the track evaluation only (not --env robust)")
        try:
            import moviepy  # noqa: F401  (RecordVideo's encoder, checked before any training)
        except ImportError as e:
            raise ConfigError("--video needs moviepy: pip install 'quadgym[video]'") from e
    if mode not in ("direct", "residual"):
        raise ConfigError(f"invalid mode={mode!r}; allowed values: 'direct', 'residual'")
    if warm_start not in ("none", "bc"):
        raise ConfigError(f"invalid warm_start={warm_start!r}; allowed values: 'none', 'bc'")
    for key, value in (
        ("steps", steps),
        ("n_envs", n_envs),
        ("eval_refs", eval_refs),
        ("bc_steps", bc_steps),
        ("seeds", seeds),
    ):
        positive_int(key, value)
    for key, value in (("checkpoint_every", checkpoint_every), ("eval_every", eval_every)):
        if not isinstance(value, int) or isinstance(value, bool) or value < 0:
            raise ConfigError(f"invalid {key}={value!r}; expected a number of env steps >= 0 (0: none)")
    positive_int("val_refs", val_refs)
    if resume and load:
        raise ConfigError("--resume continues trainings; --load evaluates saved models without training: not both")
    if backend == "native" and not load:
        if checkpoint_every or eval_every:
            raise ConfigError(
                "--checkpoint-every and --eval-every are not for the native backend: it keeps no checkpoints during "
                "a run (a run of 10^6 steps takes seconds); its model is written at the end"
            )
        try:
            import torch  # noqa: F401  (the model is written as a fast-backend checkpoint)
        except ImportError as e:
            raise ConfigError(
                "--backend native writes its model as a fast-backend checkpoint, which needs torch: "
                "pip install 'quadgym[fast]'"
            ) from e
    if wandb:
        from quadgym.train._tracking import check_wandb

        check_wandb()
    with_stats = _has_rliable()
    if seeds > 1 and not with_stats:
        raise ConfigError(
            "--seeds above 1 reports statistics over the seeds with rliable: pip install 'quadgym[stats]'"
        )
    out = Path(out)
    _writable(out)
    env_kwargs: dict[str, Any] = (
        {} if task == "robust" else {"action_mode": "residual" if mode == "residual" else "thrust_accel"}
    )
    if action_mode not in (None, "rotor_speeds"):
        env_kwargs["action_mode"] = action_mode
    if yaw_weight is not None:
        env_kwargs |= yaw_task(yaw_weight)
    env_id = "quadgym/Robust-v0" if task == "robust" else "quadgym/Track-v0"
    _action_mode(env_id, env_kwargs)  # Rust checks the options before any training starts
    started = time.perf_counter()
    trained: list[Trained] = [_loaded(p, env_id, env_kwargs) for p in load]
    episodes: list[Episode] = []
    meta = {
        "command": " ".join(sys.argv) if sys.argv else "",
        "backend": backend,
        "env": env_id,
        "algos": list(algos),
        "steps": steps,
        "n_envs": n_envs,
        **({"env_runners": env_runners, "address": address} if backend == "rllib" else {}),
        "seed": seed,
        "seeds": list(range(seed, seed + seeds)) if not load else sorted({t.seed for t in trained}),
        **({"loaded": [str(p) for p in load]} if load else {}),
        "mode": mode,
        "env_kwargs": env_kwargs,
        "warm_start": warm_start,
        "bc_steps": bc_steps if warm_start == "bc" else 0,
        "eval_refs": eval_refs,
        "heldout_seeds": [HELDOUT_SEED + i for i in range(eval_refs)],
    }
    stage = {"now": "training"}
    try:
        _train_and_evaluate(
            trained, episodes, stage, algos, steps, n_envs, seed, mode, warm_start, bc_steps, eval_refs, out,
            rrd, mcap, paper, backend, env_runners, address, task, env_kwargs, env_id,
            out / "videos" if video else None, seeds, wandb,
            _Schedule(checkpoint_every, eval_every, val_refs, resume),
        )  # fmt: skip
    except KeyboardInterrupt as e:
        rows = summarise(episodes)
        _write(out, rows, episodes, trained, {**meta, "interrupted": True, "wall_secs": time.perf_counter() - started})
        done = ", ".join(t.name for t in trained) or "none"
        raise Interrupted(
            f"interrupted during {stage['now']}; trained: {done}; wrote the {len(rows)} result rows of the "
            f"{len(episodes)} episodes evaluated so far to {out / 'results.csv'}"
        ) from e
    rows = summarise(episodes)
    stats_rows = _seed_stats(episodes) if with_stats else []
    meta["wall_secs"] = time.perf_counter() - started
    _write(out, rows, episodes, trained, meta, stats_rows)
    table = _table(rows)
    if stats_rows:
        table += "\n\n" + _stats_table(stats_rows)
    (out / "table.txt").write_text(table + "\n")
    print(table)
    if plots:
        _plots(out, trained, episodes)
        if with_stats:
            _profile_plots(out, episodes)
    videos = ", videos/" if video else ""
    print(
        f"wrote {out} (results.csv, results.json, episodes.csv, table.txt, curves/, models/, plots/{videos})",
        file=sys.stderr,
    )
    return Comparison(rows, trained, episodes, table)


@dataclass
class _Schedule:
    """The checkpoint options of :func:`run`: ``--checkpoint-every``, ``--eval-every``, ``--val-refs``,
    ``--resume``."""

    every: int = 0
    eval_every: int = 0
    val_refs: int = 3
    resume: bool = False


def _action_mode(env_id: str, env_kwargs: dict[str, Any]) -> str:
    """The action mode Rust resolves for ``env_id`` with ``env_kwargs``."""
    from quadgym.envs import ENV_CLASSES, make_spec

    return str(make_spec(ENV_CLASSES[env_id]._preset, dict(env_kwargs), warn=False).options()["action_mode"])


def _loaded(path: str | Path, env_id: str, env_kwargs: dict[str, Any]) -> Trained:
    """``--load``: the policy in ``path``, checked against the comparison's env (id, action mode, observations)."""
    where = f"--load {str(path)!r}"
    try:
        p = saved.load(path, env_id)
    except ConfigError as e:
        raise ConfigError(f"{where}: {e}") from e
    if p.env_id != env_id:
        raise ConfigError(f"{where}: it was trained on {p.env_id}; this comparison evaluates {env_id} (see --env)")
    theirs, ours = _action_mode(p.env_id, p.env_kwargs), _action_mode(env_id, env_kwargs)
    if theirs != ours:
        raise ConfigError(f"{where}: it acts in action mode {theirs!r}; this comparison evaluates {ours!r} (--mode)")
    with gym.make(env_id, **env_kwargs) as env:
        obs, _ = env.reset(seed=0)
        try:
            action = np.asarray(p.predict(obs, deterministic=True)[0])
        except (RuntimeError, ValueError) as e:
            raise ConfigError(f"{where}: the policy does not take {env_id}'s observations: {e}") from e
        if action.shape != env.action_space.shape:
            raise ConfigError(f"{where}: the policy's actions have shape {action.shape}, not {env.action_space.shape}")
    return Trained(p.path.stem, p.algo, env_kwargs, p.policy, [], math.nan, method=p.method, seed=p.seed)


def _train_and_evaluate(
    trained: list[Trained],
    episodes: list[Episode],
    stage: dict[str, str],
    algos: Sequence[str],
    steps: int,
    n_envs: int,
    seed: int,
    mode: str,
    warm_start: str,
    bc_steps: int,
    eval_refs: int,
    out: Path,
    rrd: str | None,
    mcap: str | None,
    paper: bool,
    backend: str,
    env_runners: int,
    address: str | None,
    task: str,
    env_kwargs: dict[str, Any],
    env_id: str,
    video: Path | None = None,
    seeds: int = 1,
    use_wandb: bool = False,
    schedule: _Schedule | None = None,
) -> None:
    """:func:`run`'s work, filling ``trained`` and ``episodes`` as it goes (so that an interruption keeps them)."""
    from quadgym.train._tracking import wandb_run

    schedule = schedule or _Schedule()
    ext = ".zip" if backend == "sb3" else ".pt"

    def add(algo: str, method: str, run_seed: int, name: str, fit: Callable[..., Trained]) -> None:
        def describe(path: Path, done: int) -> None:
            saved.write_sidecar(
                path, backend=backend, algo=algo, method=method, seed=run_seed, env_id=env_id,
                env_kwargs=env_kwargs, steps=steps, steps_done=done,
            )  # fmt: skip

        ckpt = None
        if schedule.every or schedule.eval_every:
            ckpt = Checkpoints(
                out, name, ext, describe, env_id, env_kwargs, schedule.every, schedule.eval_every, schedule.val_refs
            )
        final, last = out / "models" / f"{name}{ext}", out / "models" / f"{name}-last{ext}"
        if schedule.resume and final.exists():
            # Finished before (the final model is written at the end only): evaluated as saved, not trained again.
            p = saved.load(final, env_id)
            t = Trained(name, algo, env_kwargs, p.policy, [], math.nan, steps_done=saved.steps_done(final))
        else:
            resume = (last, saved.steps_done(last)) if schedule.resume and last.exists() else None
            config = {"backend": backend, "algo": algo, "method": method, "seed": run_seed, "steps": steps}
            config |= {"env": env_id, "n_envs": n_envs, "env_kwargs": env_kwargs}
            with wandb_run(use_wandb, name, out, config):
                t = fit(ckpt, resume)
            describe(final, t.steps_done)
        t.method, t.seed = method, run_seed
        trained.append(t)

    weights = env_kwargs.get("reward_weights") or {}
    yaw = f"+yaw{weights['yaw']:g}" if env_kwargs.get("observe_yaw_error") and weights.get("yaw") else ""
    # --env robust's method stem: its action mode named unless it is Robust-v0's own.
    robust = f"robust-{env_kwargs['action_mode']}" if task == "robust" and "action_mode" in env_kwargs else "robust"
    for algo in algos if not trained else ():  # policies loaded with --load are not trained again
        for s in range(seed, seed + seeds):
            stage["now"] = f"the training of {algo} ({backend}, seed {s})"
            suffix = "" if seeds == 1 else f"-seed{s}"
            if backend == "fast":
                method = f"{algo}-fast-{robust}" if task == "robust" else f"{algo}-fast-{mode}{yaw}"
                n = method + suffix

                def fit_fast(ckpt: Checkpoints | None, resume: Any, n: str = n, s: int = s) -> Trained:
                    return train_fast(steps, n_envs, s, env_kwargs, out, n, ckpt, resume, env_id)

                add(algo, method, s, n, fit_fast)
                continue
            if backend == "native":
                method = f"{algo}-native-{mode}{yaw}"
                n = method + suffix

                def fit_native(ckpt: Checkpoints | None, resume: Any, n: str = n, s: int = s) -> Trained:
                    return train_native(steps, n_envs, s, env_kwargs, out, n, env_id)

                add(algo, method, s, n, fit_native)
                continue
            if backend == "rllib":
                method = f"{algo}-rllib-{mode}{yaw}"
                n = method + suffix

                def fit_rllib(ckpt: Checkpoints | None, resume: Any, a: str = algo, n: str = n, s: int = s) -> Trained:
                    return train_rllib(a, steps, env_runners, n_envs, s, env_kwargs, out, n, address, ckpt, resume)

                add(algo, method, s, n, fit_rllib)
                continue
            method = f"{algo}-{robust}" if task == "robust" else f"{algo}-{mode}{yaw}"
            n = method + suffix

            def fit(
                ckpt: Checkpoints | None, resume: Any, a: str = algo, n: str = n, s: int = s, bc: bool = False
            ) -> Trained:
                return train(
                    a, steps, n_envs, s, env_kwargs, out, bc, bc_steps, name=n, env_id=env_id, checkpoints=ckpt,
                    resume=resume,
                )  # fmt: skip

            add(algo, method, s, n, fit)
            if warm_start == "bc":
                method = f"{algo}-{mode}{yaw}+bc"
                n = method + suffix
                add(algo, method, s, n, lambda ckpt, resume, a=algo, n=n, s=s: fit(ckpt, resume, a, n, s, bc=True))
    record = {k: v for k, v in (("rrd", rrd), ("mcap", mcap)) if v is not None}
    stage["now"] = "the evaluation"
    if task == "robust":
        if record:
            raise ConfigError("--rrd and --mcap record the track evaluation only")
        evaluate_robust(trained, eval_refs, into=episodes, progress=True)
    else:
        evaluate(
            trained, eval_refs, mode, paper=paper, record=record or None, into=episodes, video=video, progress=True
        )


_DESCRIPTION = """\
Train RL agents on quadgym/Track-v0 (or Robust-v0 with --env robust) and compare them with the four experts
(SMC, A-PD-SMC, AF-PD-SMC, PID) on held-out references and the paper's scenarios A and B. Writes results.csv,
results.json, episodes.csv, table.txt, curves/, models/ and plots/ under --out."""

_EPILOG = """\
examples:
  quadgym-compare --backend fast --out runs/compare-fast        # PPO, 10^6 steps, about 15 s of training
  quadgym-compare --backend native --out runs/compare-native    # PPO in Rust, 10^6 steps, about 4 s of training
  quadgym-compare --algos ppo sac --steps 100000 --out runs/compare
  quadgym-compare --backend rllib --env-runners 2 --out runs/compare-rllib
  quadgym-compare --backend fast --seeds 5 --out runs/fast-5   # IQM and 95% intervals over 5 seeds
  quadgym-compare --load runs/compare-fast/models/ppo-fast-direct.pt --out runs/loaded
  quadgym-compare --backend fast --yaw-weight 0.5 --out runs/fast-yaw     # Track-v0's yaw task
  quadgym-compare --backend fast --env robust --eval-refs 40 --out runs/robust   # 2x10^7 steps on 1024 envs

Defaults train PPO for 500,000 env steps (sb3, rllib) or 1,000,000 (fast): the smallest budgets at which PPO
flies every held-out reference in the docs' comparison tables; about 70 s (sb3), 15 s (fast) and 2 min (rllib)
of training on a 2-core machine, plus about a minute of evaluation. The fast backend on --env robust trains
20,000,000 steps on 1024 envs with 128-wide layers (8-9 min). Exit status: 0 done, 2 bad input or a
failed run (one line on stderr; --traceback shows the Python traceback), 130 interrupted (Ctrl-C writes the
rows evaluated so far)."""


def main(argv: Sequence[str] | None = None) -> int:
    """The ``quadgym-compare`` console script."""
    from quadgym import __version__

    p = argparse.ArgumentParser(
        prog="quadgym-compare",
        description=_DESCRIPTION,
        epilog=_EPILOG,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    p.add_argument("--version", action="version", version=f"quadgym-compare (quadgym) {__version__}")
    p.add_argument(
        "--backend",
        choices=BACKENDS,
        default="sb3",
        help="sb3: stable-baselines3 (PPO, SAC); fast: skrl's PPO on a large native batch (quadgym[fast]); "
        "rllib: Ray RLlib's PPO and SAC on native batches in Ray EnvRunners (quadgym[rllib])",
    )
    p.add_argument(
        "--algos", nargs="+", default=["ppo"], choices=ALGOS, help="algorithms to train (default: ppo; fast: ppo only)"
    )
    p.add_argument(
        "--env",
        choices=TASKS,
        default="track",
        help="track: quadgym/Track-v0 (default); robust: quadgym/Robust-v0, evaluated on held-out (delays on and "
        "off), Crazyflie and paper vehicles (sb3 or fast, direct)",
    )
    p.add_argument(
        "--action-mode",
        choices=ROBUST_ACTION_MODES,
        help="--env robust: the policy's action mode (default rotor_speeds, Robust-v0's; motor_forces and body_rates "
        "are the Crazyflie firmware's)",
    )
    p.add_argument("--env-runners", type=int, default=1, help="rllib: EnvRunner actors (one CPU each)")
    p.add_argument(
        "--tune",
        type=int,
        default=0,
        metavar="K",
        help="rllib: instead of training once, a Tune sweep of K PPO trials (learning rate, epochs; ASHA)",
    )
    p.add_argument(
        "--address", default=None, help="rllib: the Ray cluster to join (auto, ray://host:port or host:port)"
    )
    p.add_argument(
        "--steps",
        type=int,
        default=None,
        help="env steps per algorithm (default: 500000 for sb3 and rllib, 1000000 for fast)",
    )
    p.add_argument(
        "--n-envs",
        "--envs-per-runner",
        dest="n_envs",
        type=int,
        default=None,
        help="environments stepped together (default 8 for sb3, 256 for fast; rllib: per EnvRunner, default 64)",
    )
    p.add_argument("--seed", type=int, default=0, help="training seed (env i gets seed + i)")
    p.add_argument(
        "--seeds",
        type=int,
        default=1,
        metavar="N",
        help="train N seeds per method (--seed, --seed + 1, ...) and report the interquartile mean with a 95%% "
        "stratified bootstrap interval per metric (stats.csv, plots/profiles_<set>.png; needs quadgym[stats])",
    )
    p.add_argument(
        "--mode",
        choices=("direct", "residual"),
        default="direct",
        help="direct: thrust_accel actions; residual: corrections on top of AF-PD-SMC",
    )
    p.add_argument(
        "--warm-start",
        choices=("none", "bc"),
        default="none",
        help="bc: also train a copy pre-trained by behaviour cloning of AF-PD-SMC",
    )
    p.add_argument("--bc-steps", type=int, default=20_000, help="demonstration steps for --warm-start bc")
    p.add_argument("--eval-refs", type=int, default=5, help="held-out references (seeds 10000, 10001, ...)")
    p.add_argument("--no-paper", action="store_true", help="skip the paper scenarios A and B")
    p.add_argument("--out", default="runs/compare", help="output folder")
    p.add_argument("--rrd", help="record the evaluation episodes (eval.rrd -> eval-<method>-<set>.rrd)")
    p.add_argument("--mcap", help="record the evaluation episodes (eval.mcap -> eval-<method>-<set>.mcap)")
    p.add_argument("--no-plots", action="store_true", help="skip the PNG plots")
    p.add_argument(
        "--video",
        action="store_true",
        help="film each method's first held-out episode into OUT/videos/<method>/heldout-episode-0.mp4 "
        "(gymnasium's RecordVideo; needs quadgym[video])",
    )
    p.add_argument(
        "--load",
        nargs="+",
        default=(),
        metavar="MODEL",
        help="skip training and evaluate these saved models (OUT/models/<name>.zip or .pt of any backend) beside "
        "the experts; they must be of this --env and --mode",
    )
    p.add_argument(
        "--checkpoint-every",
        type=int,
        default=0,
        metavar="STEPS",
        help="save the latest checkpoint every STEPS env steps (OUT/models/<name>-last.zip or .pt)",
    )
    p.add_argument(
        "--eval-every",
        type=int,
        default=0,
        metavar="STEPS",
        help="every STEPS env steps, fly --val-refs validation episodes (seeds 20000, ...) and save the best policy "
        "so far (OUT/models/<name>-best.zip or .pt)",
    )
    p.add_argument("--val-refs", type=int, default=3, help="validation episodes of --eval-every (default 3)")
    p.add_argument(
        "--resume",
        action="store_true",
        help="continue the trainings of --out from their -last checkpoints to --steps (finished ones are evaluated "
        "as saved)",
    )
    p.add_argument(
        "--wandb",
        action="store_true",
        help="also log each training to Weights & Biases (one run per trained policy, the TensorBoard scalars synced; "
        "project $WANDB_PROJECT, default quadgym; WANDB_MODE=offline keeps it local; needs wandb)",
    )
    p.add_argument(
        "--yaw-weight",
        type=float,
        default=None,
        metavar="W",
        help="train Track-v0's yaw task: the yaw error observed (observe_yaw_error) and weighed by W per radian in "
        "the reward (reward_weights.yaw); the methods are named <method>+yaw<W>",
    )
    p.add_argument("--traceback", action="store_true", help="on an unexpected error, show the Python traceback")
    a = p.parse_args(argv)
    steps = a.steps if a.steps is not None else default_steps(a.backend, a.env)
    try:
        if a.tune:
            if a.backend != "rllib" or a.tune < 0:
                raise ConfigError(f"--tune {a.tune} needs --backend rllib and a positive number of trials")
            envs = a.n_envs if a.n_envs is not None else DEFAULT_N_ENVS["rllib"]
            _writable(Path(a.out))
            tune_sweep(a.tune, steps, a.env_runners, envs, a.seed, a.mode, a.out, a.address)
            return 0
        run(
            a.algos,
            steps,
            a.n_envs if a.n_envs is not None else default_n_envs(a.backend, a.env),
            a.seed,
            a.mode,
            a.warm_start,
            a.bc_steps,
            a.eval_refs,
            a.out,
            a.rrd,
            a.mcap,
            plots=not a.no_plots,
            paper=not a.no_paper,
            backend=a.backend,
            env_runners=a.env_runners,
            address=a.address,
            task=a.env,
            video=a.video,
            seeds=a.seeds,
            wandb=a.wandb,
            load=a.load,
            checkpoint_every=a.checkpoint_every,
            eval_every=a.eval_every,
            val_refs=a.val_refs,
            resume=a.resume,
            yaw_weight=a.yaw_weight,
            action_mode=a.action_mode,
        )
    except ConfigError as e:
        print(f"quadgym-compare: error: {e}", file=sys.stderr)
        return 2
    except Interrupted as e:
        print(f"quadgym-compare: {e.summary}", file=sys.stderr)
        return 130
    except KeyboardInterrupt:
        print("quadgym-compare: interrupted before anything was written", file=sys.stderr)
        return 130
    except OSError as e:
        if a.traceback:
            raise
        where = f": {e.filename}" if e.filename else ""
        print(f"quadgym-compare: error: {e.strerror or e}{where}", file=sys.stderr)
        return 2
    except Exception as e:  # a Ray, torch or SB3 error: one line, the traceback on request
        if a.traceback:
            raise
        print(f"quadgym-compare: error: {type(e).__name__}: {e} (--traceback shows where)", file=sys.stderr)
        return 2
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
