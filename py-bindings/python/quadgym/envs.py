"""Gymnasium environments over the Rust core (``quadgym._core.QuadEnv``).

Every option is a keyword argument. The options, their defaults, the presets of the registered ids and their
validation all live in Rust (``quadgym_env_core::options``): this module hands the keyword arguments to
``_core.EnvSpec``, which resolves them once, and builds only the spaces and the arrays. The physics, the task
(observation, reward, termination) and the experts run in Rust too.
"""

from __future__ import annotations

import json
import sys
import warnings
from pathlib import Path
from typing import Any, ClassVar

import gymnasium as gym
import numpy as np
from numpy.typing import NDArray

from quadgym import _core
from quadgym.errors import ActionError, ConfigError, ResetNeededError

__all__ = [
    "ENV_CLASSES",
    "CrazyflieEnv",
    "HoverEnv",
    "PaperArcEnv",
    "QuadgymEnv",
    "RobustEnv",
    "TrackEnv",
    "make_spec",
    "options_markdown",
    "spaces",
]


def _user_stacklevel() -> int:
    """The ``stacklevel`` of ``warnings.warn`` that points at the first caller outside quadgym and gymnasium."""
    inner = (str(Path(__file__).resolve().parent), str(Path(gym.__file__).resolve().parent))
    frame, level = sys._getframe(1), 1
    while frame is not None and str(Path(frame.f_code.co_filename).resolve()).startswith(inner):
        frame, level = frame.f_back, level + 1
    return level


def make_spec(preset: str, kwargs: dict[str, Any], *, warn: bool = True) -> _core.EnvSpec:
    """The resolved, validated options of ``preset`` with ``kwargs`` over it (``_core.EnvSpec``); a ConfigError
    names a bad key. A deprecated option name (one without its unit, such as ``max_tilt_rad``) is taken as its new
    name with one ``DeprecationWarning`` that names the new key."""
    spec = _core.EnvSpec(preset, kwargs)
    if warn:
        for old, new in spec.deprecated:
            warnings.warn(
                f"option {old!r} is deprecated and will be removed in quadgym 0.3; write {new!r} (the same value "
                "in the unit its name says)",
                DeprecationWarning,
                stacklevel=_user_stacklevel(),
            )
    return spec


def spaces(spec: _core.EnvSpec) -> tuple[gym.spaces.Box, gym.spaces.Box]:
    """(observation space, action space) of one env of a spec, with the sizes and bounds Rust reports."""
    low, high = spec.observation_bounds()
    n = spec.action_size
    return gym.spaces.Box(low, high, dtype=np.float32), gym.spaces.Box(-1.0, 1.0, shape=(n,), dtype=np.float32)


def _actions_doc() -> str:
    """The action modes, one bullet each, from Rust."""
    return "\n    ".join(f"- ``{name!r}`` (n = {n}): {text};" for name, n, text in _core.action_mode_docs())


def _observation_doc() -> str:
    """The observation table, from Rust's segment list."""
    rows = ["| index | observation | unit | bound |", "|---|---|---|---|"]
    rows += [f"| {i} | {content} | {unit} | {bound} |" for i, content, unit, bound in _core.observation_layout_doc()]
    return "\n    ".join(rows)


def _arguments_doc() -> str:
    """The "Arguments" section of the env docstrings: every option with its default and unit, from Rust."""
    lines = [
        f"    - ``{key}`` (default ``{default!r}``, {unit}): {doc}." for key, default, doc, unit in _core.option_table()
    ]
    renamed = ", ".join(f"``{old}`` → ``{new}``" for old, new in _core.deprecated_options())
    lines.append(f"\n    Deprecated names, accepted with a ``DeprecationWarning`` until quadgym 0.3: {renamed}.")
    return "\n".join(lines) + "\n"


def options_markdown() -> str:
    """``docs/options.md``: every option with its default, unit and doc line, from the Rust declaration."""
    lines = [
        "# Environment options",
        "",
        "Generated from the one declaration of the options (`env-core/src/options.rs`, `declare_options!`) by",
        "`quadgym.envs.options_markdown()`; `tests/test_options.py` checks that this file is its output. Each is a",
        "keyword argument of `gymnasium.make` and the env classes, and a key of an options TOML table. Defaults are",
        "those of `QuadgymEnv` (preset `custom`); the registered ids change some (see `help(quadgym.HoverEnv)`).",
        "",
        "| option | default | unit | what it does |",
        "|---|---|---|---|",
    ]
    for key, default, doc, unit in _core.option_table():
        shown = json.dumps(default, ensure_ascii=False)
        cell = doc.replace("|", "\\|")
        lines.append(f"| `{key}` | `{shown}` | {unit} | {cell} |")
    lines += [
        "",
        "Also `max_episode_steps` (the episode length in control steps, instead of `episode_secs`) and, for",
        '`quadgym/PaperArc-v0`, `scenario` (`"a"` or `"b"`).',
        "",
        "## Deprecated names",
        "",
        "The names of 0.1 without their unit are taken as the new ones until quadgym 0.3, with one",
        "`DeprecationWarning` that names the new key:",
        "",
        "| old | new |",
        "|---|---|",
    ]
    lines += [f"| `{old}` | `{new}` |" for old, new in _core.deprecated_options()]
    return "\n".join(lines) + "\n"


_FAST_DTYPES = (np.dtype(np.float32), np.dtype(np.float64))


def _make_max_episode_steps() -> int | None:
    """The positive ``max_episode_steps`` of the ``gymnasium.make`` call that is building this env, if any."""
    frame = sys._getframe(2)  # the caller of the spec setter
    for _ in range(4):  # ``make`` sets the spec itself; allow for a wrapper or two in between
        if frame is None:
            return None
        if frame.f_code is gym.make.__code__:
            # Its argument, else the spec's own (``gym.make(env.spec)`` of a TimeLimit-wrapped env); -1 is none.
            steps = frame.f_locals.get("max_episode_steps")
            if steps is None:
                steps = getattr(frame.f_locals.get("env_spec"), "max_episode_steps", None)
            ok = isinstance(steps, int) and not isinstance(steps, bool) and steps > 0
            return steps if ok else None
        frame = frame.f_back
    return None


def _as_action(action: Any, size: int) -> NDArray[np.float64]:
    try:
        arr = np.asarray(action)
    except (ValueError, TypeError, OverflowError) as e:  # ragged lists, objects numpy cannot read
        raise ActionError(f"action must be a real numeric array of shape ({size},); numpy cannot read it: {e}") from e
    if arr.dtype.kind not in "fiu":
        raise ActionError(f"action must be a real numeric array of shape ({size},), got dtype {arr.dtype}")
    if arr.shape != (size,):
        raise ActionError(f"action must have shape ({size},), got {arr.shape}")
    out = arr.astype(np.float64)
    if not np.all(np.isfinite(out)):
        bad = int(np.flatnonzero(~np.isfinite(out))[0])
        raise ActionError(f"action component {bad} is {out[bad]}; actions must be finite (shape ({size},))")
    return out


class QuadgymEnv(gym.Env[NDArray[np.float32], NDArray[np.float32]]):
    """A quadrotor tracking task with the plant, wind and experts of the JAMRIS 2-2020/15 reproduction.

    ## Description

    A quadrotor follows a reference trajectory under optional wind. The plant is the paper's reduced model
    (``model="reduced"``, the default: thrust and angular accelerations act directly), the paper's full model
    with rotors (``model="full"``, Eq. 1) or a quaternion rigid body on the same rotors (``model="rigid_body"``).
    Physics runs at ``physics_dt_secs`` (RK4); the agent acts every ``control_decimation`` physics steps.

    ## Action Space

    ``Box(-1, 1, (n,), float32)``; ``n`` and the meaning depend on ``action_mode`` (scales as the defaults set
    them; the list is generated from the Rust action modes):

    {actions}

    ## Observation Space

    ``Box(low, high, (N,), float32)``; ``N`` is the sum of the segments below (H = ``lookahead_steps``,
    k = ``action_history``, A = the action size ``n``); values are clipped to the bounds. The table is generated
    from the Rust observation definition. With a ``sensor`` model the state terms come from the sensed
    (noisy, biased) state, and with an ``observation_delay_steps`` the whole observation is that many steps old.

    {observation}

    ## Rewards

    reward = tracking + effort + smoothness + alive + crash, each in ``info["reward_terms"]`` (their sum is the
    reward exactly): tracking = −w_t (|e_p| + 0.1 |e_v|) − w_ψ |wrap(ψ_d − ψ)|, effort = −w_e |a|²/n,
    smoothness = −w_s |a − a_prev|²/n, alive = +w_a, crash = −w_c on termination. Defaults w = (1, 0, 0.05, 0.05,
    0.5, 50) for (tracking, yaw, effort, smoothness, alive, crash) via ``reward_weights``; a yaw weight goes with
    ``observe_yaw_error=True``, which adds the yaw error to the observation.

    ## Starting State

    On the reference at t = 0 (position, velocity, yaw) when ``start_at_reference``, else at rest at the origin;
    plus a uniform spread of ``start_position_spread_m`` m, ``start_velocity_spread_mps`` m/s and
    ``start_attitude_spread_rad`` rad (a perturbed start; measurement noise is the separate ``sensor`` option).

    ## Episode End

    ``terminated``: z < −0.05 m, |θ| or |φ| > ``max_tilt_rad``, |e_p| > ``max_position_error_m``, or a non-finite
    state (``info["termination_reason"]`` says which). ``truncated``: after ``episode_secs``, or after
    ``max_episode_steps`` control steps when that is given instead (``gymnasium.make(id, max_episode_steps=N)``
    sets it too).

    ## Arguments

    Every option is a keyword argument with a default; the list below is generated from the Rust options type.
    The registered ids are presets over these defaults (see :class:`HoverEnv`, :class:`TrackEnv`,
    :class:`PaperArcEnv`, :class:`RobustEnv`). An unknown, renamed, out-of-range or ineffective option raises
    :class:`quadgym.errors.ConfigError` naming it.
    """

    #: ``render_fps`` is the class default's control rate; each env's own ``metadata`` holds its control rate.
    metadata: ClassVar[dict[str, Any]] = {"render_modes": ["rgb_array", "human"], "render_fps": 100}
    #: The Rust preset (``quadgym_env_core::options::PRESETS``) under the keyword arguments.
    _preset: ClassVar[str] = "custom"

    _spec: gym.envs.registration.EnvSpec | None = None

    def __init__(self, render_mode: str | None = None, **kwargs: Any) -> None:
        self._kwargs = dict(kwargs)
        if render_mode is not None:
            # An option like any other: Rust checks it (a ConfigError names ``render_mode``) and keeps it.
            self._kwargs["render_mode"] = render_mode
        self._build(self._kwargs)

    def _build(self, kwargs: dict[str, Any], *, warn: bool = True) -> None:
        self._core_spec = make_spec(self._preset, kwargs, warn=warn)
        self._options = self._core_spec.options()
        self._internal = _core.QuadEnv(self._core_spec)
        self.observation_space, self.action_space = spaces(self._core_spec)
        self._n = self._internal.action_size
        self.render_mode = self._options["render_mode"]
        self.metadata = {**type(self).metadata, "render_fps": 1.0 / self._core_spec.control_dt_secs}

    @property
    def core_spec(self) -> _core.EnvSpec:
        """The resolved options (``_core.EnvSpec``): spaces, control step, episode length, the config as JSON."""
        return self._core_spec

    @property
    def spec(self) -> gym.envs.registration.EnvSpec | None:  # type: ignore[override]
        """The spec ``gymnasium.make`` built this env from (None for an env built by its class)."""
        return self._spec

    @spec.setter
    def spec(self, value: gym.envs.registration.EnvSpec | None) -> None:
        # ``gymnasium.make(id, max_episode_steps=N)`` keeps N for its own TimeLimit wrapper and never passes it to
        # the env, which would then still end its episodes at its own length: N above it would never be reached.
        # ``make`` sets the spec right after building the env, so the env reads N from that call here and takes
        # it as its length; the TimeLimit and the env then cut at the same step, as with ``make_vec``.
        self._spec = value
        steps = _make_max_episode_steps()
        if steps is not None and self._kwargs.get("max_episode_steps") != steps:
            if "episode_secs" in self._kwargs:
                raise ConfigError(
                    f"give episode_secs or max_episode_steps, not both (gymnasium.make got max_episode_steps={steps} "
                    f"and episode_secs={self._kwargs['episode_secs']!r})"
                )
            self._kwargs["max_episode_steps"] = steps
            self._build(self._kwargs, warn=False)  # the first build told of any deprecated name

    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[NDArray[np.float32], dict[str, Any]]:
        """Starts an episode (gymnasium's ``reset``); ``info`` holds ``episode_seed``, ``plant_mass_kg`` and the
        delays drawn."""
        obs = self._internal.reset(seed)  # Rust checks the seed: an integer in [0, 2**64)
        super().reset(seed=None if seed is None else int(seed))  # gymnasium's own seeding takes a Python int only
        # A numpy uint64, not a Python int: the seed spans [0, 2**64), and gymnasium's vectorisers store an int
        # info in an int64 array, which overflows above 2**63. A numpy scalar keeps its own dtype there.
        seed_now = np.uint64(self._internal.episode_seed)
        info: dict[str, Any] = {"episode_seed": seed_now, "plant_mass_kg": self._internal.plant_mass_kg}
        delays = self._internal.delays
        if delays is not None:
            info["action_delay_steps"], info["observation_delay_steps"] = delays
        return obs, info

    def step(self, action: Any) -> tuple[NDArray[np.float32], float, bool, bool, dict[str, Any]]:
        """One control step (gymnasium's ``step``); ``info`` holds ``reward_terms``, ``time`` and, at the end,
        ``is_success`` (not terminated, and within ``quadgym._core.SUCCESS_MAX_ERROR_M`` = 0.5 m of the reference
        from ``METRIC_WINDOW_START_SECS`` = 5 s on: ``quadgym-compare``'s success) and, if terminated,
        ``termination_reason``."""
        # Fast path: 1-D float32/float64 arrays go straight to Rust, which checks length and finiteness.
        if type(action) is not np.ndarray or action.dtype not in _FAST_DTYPES or action.ndim != 1:
            action = _as_action(action, self._n)
        obs, reward, terminated, truncated, terms, reason, success = self._internal.step(action)
        info: dict[str, Any] = {"reward_terms": terms, "time": self._internal.time_secs}
        if reason is not None:
            info["termination_reason"] = reason
        if success is not None:
            info["is_success"] = success
        return obs, reward, terminated, truncated, info

    @property
    def state(self) -> NDArray[np.float64]:
        """A fresh copy of the state: x, y, z, θ, φ, ψ, ẋ, ẏ, ż, θ̇, φ̇, ψ̇ (SI, radians)."""
        s = self._internal.state
        if s is None:
            raise ResetNeededError("no state before the first reset(); call reset() first")
        return s

    def observed_state(self) -> tuple[float, NDArray[np.float64]]:
        """``(time, state)`` of what the observation shows now (the state in :attr:`state`'s order): with a
        ``sensor`` model as measured, with ``observation_delay_steps`` that of so many control steps before, else
        the true state; what the hosted experts see, and what a flight controller's estimator would hold."""
        s = self._internal.observed_state
        if s is None:
            raise ResetNeededError("no state before the first reset(); call reset() first")
        return s

    @property
    def reference(self) -> NDArray[np.float64]:
        """The reference now: position (3), velocity (3), acceleration (3), yaw, yaw rate, yaw acceleration."""
        r = self._internal.reference
        if r is None:
            raise ResetNeededError("no reference before the first reset(); call reset() first")
        return r

    @property
    def last_input(self) -> NDArray[np.float64]:
        """The plant input (u3 in N, u4..u6 in rad/s²) that the last step applied."""
        return self._internal.last_input

    @property
    def time(self) -> float:
        """Simulated time of the episode, s."""
        return self._internal.time_secs

    @property
    def wind_force(self) -> NDArray[np.float64]:
        """The wind force of the last physics step, world frame, N."""
        return self._internal.wind_force

    def render(self) -> NDArray[np.uint8] | None:  # type: ignore[override]
        """The frame of the true state now, an ``(render_height_px, render_width_px, 3)`` ``uint8`` array, with
        ``render_mode="rgb_array"``; ``None`` without a render mode and with ``"human"`` (whose steps reach the
        rerun viewer as they are taken). Drawn in Rust (``quadgym_logs::render``): the vehicle, its reference,
        look-ahead points and trail, the ground grid, the wind force and an overlay of the time and the
        position error. A ``ResetNeededError`` before the first ``reset()``."""
        return self._internal.render_rgb()

    def close(self) -> None:
        """With ``render_mode="human"``, sends the open episode and closes the viewer connection (a
        ``RecordingError`` if the last data cannot be sent); otherwise nothing to release."""
        self._internal.close_view()
        super().close()

    def expert_action(self, name: str = "af-pd-smc") -> NDArray[np.float32]:
        """The command of expert ``name`` ("smc", "a-pd-smc", "af-pd-smc", "pid") in this env's action mode.

        The expert is created on first use and then follows the episode, so call it from the first step on.
        In ``"thrust_accel"`` mode the expert's command is clipped like any action (|u4..u6| ≤ 20 rad/s²), which
        the paper's attitude loops exceed in transients; ``"residual"`` and ``"gains"`` carry it unclipped.
        """
        return self._internal.expert_action(name)

    def __getstate__(self) -> dict[str, Any]:
        state = dict(self.__dict__)
        state["_internal"] = self._internal.snapshot_json()
        return state

    def __setstate__(self, state: dict[str, Any]) -> None:
        snapshot = state.pop("_internal")
        if "_core_spec" not in state:
            # A 0.1 pickle (config JSON, no spec): the spec from its keyword arguments, old names included.
            state.pop("_config", None)
            state["_core_spec"] = make_spec(self._preset, state["_kwargs"])
            state["_options"] = state["_core_spec"].options()
        self.__dict__.update(state)
        self._internal = _core.QuadEnv.from_snapshot_json(snapshot)


class HoverEnv(QuadgymEnv):
    """``quadgym/Hover-v0``: hold (0, 0, 2) m for 10 s from a start spread by 0.2 m, 0.2 m/s and 0.1 rad."""

    _preset = "hover"


class TrackEnv(QuadgymEnv):
    """``quadgym/Track-v0``: seeded random smooth references for 20 s under Dryden wind, with the plant mass drawn
    from [1.2, 1.8] kg and the drag scaled by [0.5, 2] per episode (the experts keep assuming 1.5 kg)."""

    _preset = "track"


class PaperArcEnv(QuadgymEnv):
    """``quadgym/PaperArc-v0``: the paper's scenario A (arc, persistent wind steps, 60 s, start at rest at the
    origin); ``scenario="b"`` selects the 2 s pulses."""

    _preset = "paper-arc"


class RobustEnv(QuadgymEnv):
    """``quadgym/Robust-v0``: for policies meant to fly real vehicles. The rigid-body model in ``rotor_speeds``
    mode; per episode a vehicle between the Crazyflie 2.0 and the paper's 1.5 kg quadrotor (geometrically), its
    inertia, thrust and torque factors, drag and motor lag perturbed; action and observation delays of 0-3
    control steps; sensor noise, biases and a gyro bias walk; light Dryden wind; random smooth references for
    10 s. The observation ends with the last 4 actions and the plant's hover thrust fraction. The preset is
    Rust's ``EnvOptions::robust``; every option can be overridden."""

    _preset = "robust"


class CrazyflieEnv(QuadgymEnv):
    """``quadgym/Crazyflie-v0``: the env of a policy for the Crazyflie firmware's out-of-tree controller
    (``quadgym-export --target crazyflie``). The Crazyflie 2.0 on the rigid body in ``body_rates`` mode
    (collective thrust and body rates, tracked by the firmware's rate loop every physics step) with a 20 ms
    motor lag, no action delay, a 10 ms observation delay, Robust-v0's sensor model, light Dryden wind and
    random smooth references for 10 s; the last 4 actions in the observation. The preset is Rust's
    ``EnvOptions::crazyflie``; every option can be overridden."""

    _preset = "crazyflie"


QuadgymEnv.__doc__ = (QuadgymEnv.__doc__ or "").format(actions=_actions_doc(), observation=_observation_doc()) + (
    "\n" + _arguments_doc()
)

_CLASS_OF_PRESET: dict[str, type[QuadgymEnv]] = {
    cls._preset: cls for cls in (HoverEnv, TrackEnv, PaperArcEnv, RobustEnv, CrazyflieEnv)
}
#: The registered ids and their env classes (the ids and their presets are Rust's ``REGISTERED_IDS``).
ENV_CLASSES: dict[str, type[QuadgymEnv]] = {
    env_id: _CLASS_OF_PRESET[preset] for env_id, preset in _core.registered_ids()
}
