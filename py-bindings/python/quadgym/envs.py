"""Gymnasium environments over the Rust core (``quadgym._core.QuadEnv``).

Every option is a keyword argument; the classes below only choose different defaults. The physics, the task
(observation, reward, termination) and the experts all run in Rust; this module builds the config and converts
arrays.
"""

from __future__ import annotations

import json
import math
from typing import Any, ClassVar

import gymnasium as gym
import numpy as np
from numpy.typing import NDArray

from quadgym import _core
from quadgym.errors import ActionError, ConfigError, ResetNeededError

__all__ = ["ACTION_MODES", "HoverEnv", "PaperArcEnv", "QuadgymEnv", "TrackEnv"]

#: Action modes: Python name → Rust name.
ACTION_MODES = {
    "thrust_accel": "thrust-accel",
    "rotor_speeds": "rotor-speeds",
    "residual": "residual",
    "gains": "gains",
}

_REFERENCES = ("hover", "paper-arc", "random", "circle", "helix", "lemniscate")
_WINDS = ("none", "dryden", "paper-a", "paper-b")

_DEFAULTS: dict[str, Any] = {
    "model": "reduced",
    "motor_time_constant": 0.0,
    "params": "paper",
    "physics_dt": 0.001,
    "control_decimation": 10,
    "episode_secs": 10.0,
    "reference": "hover",
    "wind": "none",
    "dryden": None,
    "mass_range": None,
    "drag_scale_range": None,
    "position_noise": 0.0,
    "velocity_noise": 0.0,
    "attitude_noise": 0.0,
    "start_at_reference": True,
    "lookahead_steps": 3,
    "lookahead_dt": 0.1,
    "action_mode": "thrust_accel",
    "reward_weights": None,
    "max_tilt": 1.2,
    "max_position_error": 5.0,
    "gain_spread": 0.02,
    "scenario_seed": 0,
    "render_mode": None,
}


def _choice(key: str, value: Any, allowed: tuple[str, ...] | list[str]) -> str:
    if not isinstance(value, str) or value not in allowed:
        raise ConfigError(f"invalid {key}={value!r}; allowed values: {', '.join(map(repr, allowed))}")
    return value


def _number(key: str, value: Any, *, low: float | None = None, integer: bool = False) -> float:
    ok = isinstance(value, (int, float, np.integer, np.floating)) and not isinstance(value, bool)
    if ok:
        value = float(value)
        ok = math.isfinite(value) and (low is None or value >= low) and (not integer or value.is_integer())
    if not ok:
        kind = "an integer" if integer else "a finite number"
        bound = f" >= {low}" if low is not None else ""
        raise ConfigError(f"invalid {key}={value!r}; expected {kind}{bound}")
    return float(value)


def _range(key: str, value: Any) -> list[float] | None:
    if value is None:
        return None
    try:
        lo, hi = (float(v) for v in value)
    except (TypeError, ValueError) as e:
        raise ConfigError(f"invalid {key}={value!r}; expected None or a (low, high) pair") from e
    return [lo, hi]


def _reference(value: Any, episode_secs: float) -> dict[str, Any]:
    if isinstance(value, dict):
        return value
    name = _choice("reference", value, _REFERENCES)
    if name == "hover":
        return {"type": "hover", "position_in_world_m": [0.0, 0.0, 2.0], "yaw_rad": 0.0}
    if name == "paper-arc":
        return {
            "type": "paper-arc",
            "radius_m": 2.0,
            "angular_rate_radps": math.pi / 30.0,
            "climb_height_m": 2.0,
            "climb_secs": 5.0,
            "yaw_rad": math.pi / 3.0,
        }
    if name == "random":
        return {"type": "random-smooth"}
    if name == "circle":
        return {"type": "circle", "start_in_world_m": [0.0, 0.0, 2.0], "radius_m": 1.0, "angular_rate_radps": 0.5}
    if name == "helix":
        return {
            "type": "helix",
            "start_in_world_m": [0.0, 0.0, 1.0],
            "radius_m": 1.0,
            "angular_rate_radps": 0.5,
            "climb_rate_mps": 1.0 / max(episode_secs, 1.0),
        }
    return {"type": "lemniscate", "start_in_world_m": [0.0, 0.0, 2.0], "amplitude_m": 1.5, "angular_rate_radps": 0.4}


def _paper_forces() -> list[dict[str, Any]]:
    return [
        {"start_secs": 15.0, "force_in_world_n": [0.0, 0.0, 2.0]},
        {"start_secs": 25.0, "force_in_world_n": [1.5, 0.0, 0.0]},
        {"start_secs": 40.0, "force_in_world_n": [0.0, 2.0, 0.0]},
    ]


def _wind(value: Any, dryden: dict[str, Any] | None) -> list[dict[str, Any]]:
    if isinstance(value, list):
        return value
    name = _choice("wind", "none" if value is None else value, _WINDS)
    if name == "dryden":
        return [{"type": "dryden", **(dryden or {})}]
    if name == "paper-a":
        return [{"type": "steps", "steps": _paper_forces()}]
    if name == "paper-b":
        return [{"type": "pulses", "pulses": _paper_forces(), "duration_secs": 2.0}]
    return []


def _params(value: Any) -> dict[str, Any]:
    if isinstance(value, dict):
        return value
    name = _choice("params", value, ("paper", "os4"))
    if name == "paper":
        return {}
    return {
        "mass_kg": 0.65,
        "inertia_kg_m2": [7.5e-3, 7.5e-3, 1.3e-2],
        "thrust_factor_n_s2": 3.13e-5,
        "drag_torque_factor_n_m_s2": 7.5e-7,
        "rotor_inertia_kg_m2": 6.0e-5,
        "max_rotor_speed_radps": 700.0,
    }


def build_config(options: dict[str, Any]) -> dict[str, Any]:
    """The Rust ``EnvConfig`` document for resolved keyword arguments."""
    o = options
    model = _choice("model", o["model"], ("reduced", "full"))
    mode = _choice("action_mode", o["action_mode"], list(ACTION_MODES))
    episode_secs = _number("episode_secs", o["episode_secs"], low=1e-3)
    physics_dt = _number("physics_dt", o["physics_dt"], low=1e-6)
    decimation = _number("control_decimation", o["control_decimation"], low=1, integer=True)
    params = dict(_params(o["params"]))
    motor_time_constant = _number("motor_time_constant", o["motor_time_constant"], low=0)
    model_cfg: dict[str, Any] = {"type": "reduced"}
    if model == "full":
        model_cfg = {"type": "full", "motor_time_constant_secs": motor_time_constant}
    elif motor_time_constant != 0.0:
        raise ConfigError(
            f"motor_time_constant={o['motor_time_constant']!r} has no effect with model='reduced' (the paper's model "
            "takes u3..u6 directly and has no motors); use model='full' or leave motor_time_constant at 0"
        )
    if o["dryden"] is not None and o["wind"] != "dryden":
        raise ConfigError(
            f"dryden={o['dryden']!r} has no effect with wind={o['wind']!r}; it configures wind='dryden' only"
        )
    weights = o["reward_weights"]
    allowed_terms = ("tracking", "effort", "smoothness", "alive", "crash")
    if weights is not None and not isinstance(weights, dict):
        raise ConfigError(f"invalid reward_weights={weights!r}; expected None or a dict with keys {allowed_terms}")
    for key, value in (weights or {}).items():
        if key not in allowed_terms:
            raise ConfigError(f"unknown reward_weights key {key!r}; allowed: {', '.join(allowed_terms)}")
        _number(f"reward_weights[{key!r}]", value)
    nominal_mass = float(params.get("mass_kg", 1.5))
    expert = {"gain_spread": _number("gain_spread", o["gain_spread"], low=0.0), "nominal": {"mass_kg": nominal_mass}}
    return {
        "scenario": {
            "name": o.get("_name", "custom"),
            "duration_secs": episode_secs,
            "physics_dt_secs": physics_dt,
            "control_decimation": int(decimation),
            "seed": int(_number("scenario_seed", o["scenario_seed"], low=0, integer=True)),
            "params": params,
            "model": model_cfg,
            "reference": _reference(o["reference"], episode_secs),
            "wind": _wind(o["wind"], o["dryden"]),
        },
        "task": {
            "lookahead_steps": int(_number("lookahead_steps", o["lookahead_steps"], low=0, integer=True)),
            "lookahead_dt_secs": _number("lookahead_dt", o["lookahead_dt"], low=0.0),
            "reward": weights or {},
            "max_tilt_rad": _number("max_tilt", o["max_tilt"], low=1e-6),
            "max_position_error_m": _number("max_position_error", o["max_position_error"], low=1e-6),
        },
        "action_mode": ACTION_MODES[mode],
        "randomisation": {
            "mass_range_kg": _range("mass_range", o["mass_range"]),
            "drag_scale_range": _range("drag_scale_range", o["drag_scale_range"]),
            "position_noise_m": _number("position_noise", o["position_noise"], low=0.0),
            "velocity_noise_mps": _number("velocity_noise", o["velocity_noise"], low=0.0),
            "attitude_noise_rad": _number("attitude_noise", o["attitude_noise"], low=0.0),
            "resample_seeds": o["reference"] == "random" or o["wind"] == "dryden",
        },
        "start_at_reference": bool(o["start_at_reference"]),
        "expert": expert,
    }


_FAST_DTYPES = (np.dtype(np.float32), np.dtype(np.float64))


def _as_action(action: Any, size: int) -> NDArray[np.float64]:
    arr = np.asarray(action)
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

    A quadrotor (the paper's reduced model by default, or the full rigid-body model) follows a reference
    trajectory under optional wind. Physics runs at ``physics_dt`` (RK4); the agent acts every
    ``control_decimation`` physics steps.

    ## Action Space

    ``Box(-1, 1, (n,), float32)``; ``n`` and meaning depend on ``action_mode``:

    - ``"thrust_accel"`` (n = 4): u3 = m g (1 + a0) clamped to [0, 3 m g]; u4..u6 = 20 rad/s² · a1..a3;
    - ``"rotor_speeds"`` (n = 4, full model only): Ω_i = Ω_hover (1 + 0.5 a_i);
    - ``"residual"`` (n = 4): AF-PD-SMC's command + (0.2 m g · a0, 5 rad/s² · a1..a3);
    - ``"gains"`` (n = 12): PD-SMC gains k_p = M (1 + 0.5 a_c), k_d = M (1 + 0.5 a_{6+c}) for x, y, z, θ, φ, ψ.

    ## Observation Space

    ``Box(low, high, (15 + 3 H + n,), float32)`` with H = ``lookahead_steps``; values are clipped to the bounds.

    | index | observation | unit | bound |
    |---|---|---|---|
    | 0-2 | position error r − p (world) | m | ±50 |
    | 3-5 | velocity error (world) | m/s | ±50 |
    | 6-11 | sin θ, cos θ, sin φ, cos φ, sin ψ, cos ψ | – | ±1 |
    | 12-14 | θ̇, φ̇, ψ̇ | rad/s | ±50 |
    | 15 … 15+3H−1 | r(t + kΔ) − p, k = 1..H, Δ = ``lookahead_dt`` | m | ±50 |
    | last n | previous action | – | ±1 |

    ## Rewards

    reward = tracking + effort + smoothness + alive + crash, each in ``info["reward_terms"]`` (their sum is the
    reward exactly): tracking = −w_t (|e_p| + 0.1 |e_v|), effort = −w_e |a|²/n, smoothness = −w_s |a − a_prev|²/n,
    alive = +w_a, crash = −w_c on termination. Defaults w = (1, 0.05, 0.05, 0.5, 50) via ``reward_weights``.

    ## Starting State

    On the reference at t = 0 (position, velocity, yaw) when ``start_at_reference``, else at rest at the origin;
    plus uniform noise of ``position_noise`` m, ``velocity_noise`` m/s, ``attitude_noise`` rad.

    ## Episode End

    ``terminated``: z < −0.05 m, |θ| or |φ| > ``max_tilt``, |e_p| > ``max_position_error``, or a non-finite
    state (``info["termination_reason"]`` says which). ``truncated``: after ``episode_secs``.

    ## Arguments

    ``model`` ("reduced" | "full"), ``motor_time_constant`` (s, full model), ``params`` ("paper" | "os4" | dict of
    Rust ``QuadrotorParams`` fields), ``physics_dt`` (s, 0.001), ``control_decimation`` (10), ``episode_secs``,
    ``reference`` ("hover" | "paper-arc" | "random" | "circle" | "helix" | "lemniscate" | dict),
    ``wind`` ("none" | "dryden" | "paper-a" | "paper-b" | list of dicts), ``dryden`` (dict of ``DrydenConfig``
    fields), ``mass_range`` / ``drag_scale_range`` ((low, high) or None: domain randomisation per episode),
    ``position_noise`` / ``velocity_noise`` / ``attitude_noise``, ``start_at_reference`` (True),
    ``lookahead_steps`` (3), ``lookahead_dt`` (0.1 s), ``action_mode`` ("thrust_accel"), ``reward_weights``
    (dict), ``max_tilt`` (1.2 rad), ``max_position_error`` (5 m), ``gain_spread`` (0.02, the PD-SMC experts),
    ``scenario_seed`` (0: the seed of wind and reference when they are not resampled per episode).
    Unknown keys raise :class:`quadgym.errors.ConfigError` naming the allowed ones.
    """

    metadata: ClassVar[dict[str, Any]] = {"render_modes": [], "render_fps": 100}
    _preset: ClassVar[dict[str, Any]] = {}

    def __init__(self, **kwargs: Any) -> None:
        unknown = sorted(set(kwargs) - set(_DEFAULTS))
        if unknown:
            raise ConfigError(f"unknown keyword argument(s) {unknown}; allowed: {', '.join(sorted(_DEFAULTS))}")
        options = {**_DEFAULTS, **self._preset, **kwargs}
        if options["render_mode"] is not None:
            raise ConfigError(
                f"invalid render_mode={options['render_mode']!r}; allowed values: None "
                "(use quadgym's logs for visualisation)"
            )
        self._config = build_config(options)
        self._internal = _core.QuadEnv(json.dumps(self._config))
        n = self._internal.action_size
        low, high = self._internal.observation_bounds()
        self.action_space = gym.spaces.Box(-1.0, 1.0, shape=(n,), dtype=np.float32)
        self.observation_space = gym.spaces.Box(low, high, dtype=np.float32)
        self.render_mode = None
        self._n = n

    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[NDArray[np.float32], dict[str, Any]]:
        if seed is not None and (not isinstance(seed, (int, np.integer)) or seed < 0 or seed >= 2**64):
            raise ConfigError(f"invalid seed={seed!r}; expected an integer in [0, 2**64)")
        super().reset(seed=seed)
        obs = self._internal.reset(None if seed is None else int(seed))
        # A numpy uint64, not a Python int: the seed spans [0, 2**64), and gymnasium's vectorisers store an int
        # info in an int64 array, which overflows above 2**63. A numpy scalar keeps its own dtype there.
        seed_now = np.uint64(self._internal.episode_seed)
        return obs, {"episode_seed": seed_now, "plant_mass_kg": self._internal.plant_mass_kg}

    def step(self, action: Any) -> tuple[NDArray[np.float32], float, bool, bool, dict[str, Any]]:
        # Fast path: 1-D float32/float64 arrays go straight to Rust, which checks length and finiteness.
        if type(action) is not np.ndarray or action.dtype not in _FAST_DTYPES or action.ndim != 1:
            action = _as_action(action, self._n)
        obs, reward, terminated, truncated, terms, reason = self._internal.step(action)
        info: dict[str, Any] = {"reward_terms": terms, "time": self._internal.time_secs}
        if reason is not None:
            info["termination_reason"] = reason
        return obs, reward, terminated, truncated, info

    @property
    def state(self) -> NDArray[np.float64]:
        """A fresh copy of the state: x, y, z, θ, φ, ψ, ẋ, ẏ, ż, θ̇, φ̇, ψ̇ (SI, radians)."""
        s = self._internal.state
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
        self.__dict__.update(state)
        self._internal = _core.QuadEnv.from_snapshot_json(snapshot)


class HoverEnv(QuadgymEnv):
    """``quadgym/Hover-v0``: hold (0, 0, 2) m for 10 s from a start perturbed by 0.2 m, 0.2 m/s, 0.1 rad."""

    _preset: ClassVar[dict[str, Any]] = {
        "_name": "hover",
        "reference": "hover",
        "episode_secs": 10.0,
        "position_noise": 0.2,
        "velocity_noise": 0.2,
        "attitude_noise": 0.1,
    }

    def __init__(self, **kwargs: Any) -> None:
        super().__init__(**kwargs)


class TrackEnv(QuadgymEnv):
    """``quadgym/Track-v0``: seeded random smooth references for 20 s under Dryden wind, with the plant mass drawn
    from [1.2, 1.8] kg and the drag scaled by [0.5, 2] per episode (the experts keep assuming 1.5 kg)."""

    _preset: ClassVar[dict[str, Any]] = {
        "_name": "track",
        "reference": "random",
        "episode_secs": 20.0,
        "wind": "dryden",
        "mass_range": (1.2, 1.8),
        "drag_scale_range": (0.5, 2.0),
        "position_noise": 0.05,
    }

    def __init__(self, **kwargs: Any) -> None:
        super().__init__(**kwargs)


class PaperArcEnv(QuadgymEnv):
    """``quadgym/PaperArc-v0``: the paper's scenario A (arc, persistent wind steps, 60 s, start at rest at the
    origin); ``scenario="b"`` selects the 2 s pulses."""

    _preset: ClassVar[dict[str, Any]] = {
        "_name": "paper-a",
        "reference": "paper-arc",
        "episode_secs": 60.0,
        "wind": "paper-a",
        "start_at_reference": False,
    }

    def __init__(self, scenario: str = "a", **kwargs: Any) -> None:
        name = _choice("scenario", scenario, ("a", "b"))
        self._preset = {**type(self)._preset, "_name": f"paper-{name}", "wind": f"paper-{name}"}
        super().__init__(**kwargs)
