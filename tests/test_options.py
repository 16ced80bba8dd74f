"""The one declaration of the options (``quadgym_env_core::options::OPTIONS``) as Python meets it: every option is
in ``help()`` with its unit or the reason it has none, survives pickling and Minari's ``recover_environment``
at a value other than its default, and the deprecated names of 0.1 still work with one warning that names the
new key."""

from __future__ import annotations

import pickle
import pydoc
import warnings
from typing import Any

import gymnasium as gym
import numpy as np
import pytest
import quadgym
from quadgym import _core
from quadgym.errors import ConfigError

#: A value other than the default for every option, all valid together on the full model (a rotor model, so
#: that the rotor-only options have an effect). The test below fails when an option is declared without one.
CHANGED: dict[str, Any] = {
    "model": "full",
    "motor_time_constant_secs": 0.02,
    "ground_effect": "cheeseman_bennett",
    "params": {"mass_kg": 1.4},
    "physics_dt_secs": 0.002,
    "control_decimation": 5,
    "episode_secs": 0.5,
    "reference": "circle",
    "wind": "dryden",
    "dryden": {"altitude_m": 20.0},
    "drag_scale_range": [0.8, 1.2],
    "start_position_spread_m": 0.1,
    "start_velocity_spread_mps": 0.1,
    "start_attitude_spread_rad": 0.05,
    "start_at_reference": False,
    "lookahead_steps": 2,
    "lookahead_dt_secs": 0.2,
    "action_mode": "rotor_speeds",
    "reward_weights": {"tracking": 2.0, "effort": 0.1, "smoothness": 0.1, "alive": 0.2, "crash": 10.0},
    "max_tilt_rad": 1.0,
    "max_position_error_m": 4.0,
    "gain_spread": 0.05,
    "scenario_seed": 7,
    "action_delay_steps": 1,
    "observation_delay_steps": [0, 2],
    "action_history": 2,
    "sensor": {"position_noise_std_m": 0.01},
    "inertia_scale_range": [0.9, 1.1],
    "arm_length_scale_range": [0.95, 1.05],
    "thrust_factor_scale_range": [0.95, 1.05],
    "torque_factor_scale_range": [0.9, 1.1],
    "max_rotor_speed_scale_range": [0.95, 1.05],
    "motor_time_constant_range_secs": [0.01, 0.03],
    "vehicle_blend": {"toward": "os4", "fraction_range": [0.0, 0.5]},
    "observe_hover_thrust": True,
    "observe_yaw_error": True,
    "start_yaw_spread_rad": 1.5,
    "yaw_aware_tilt": True,
    "render_mode": "rgb_array",
    "render_width_px": 64,
    "render_height_px": 48,
    "render_camera": "fixed",
    "render_camera_distance_m": 3.0,
    "render_overlay": False,
    "render_trail_secs": 1.0,
    "render_observed_position": True,
}

#: The options that cannot join ``CHANGED`` (an absolute mass excludes the vehicle blend; the viewer's settings
#: need ``render_mode="human"``), changed on their own.
CHANGED_ALONE: dict[str, Any] = {"mass_range_kg": [1.3, 1.6]}
HUMAN: dict[str, Any] = {
    "render_mode": "human",
    "render_realtime_factor": 2.0,
    "render_viewer_url": "rerun+http://127.0.0.1:9876/proxy",
}
#: Every option changed, in sets that are valid together (the viewer's set is not reset here: a reset opens the
#: viewer, which tests/test_human.py covers).
#: The options of worlds of several drones (quadgym.multi), which the single-drone envs refuse, changed together.
WORLD_CHANGED: dict[str, Any] = {
    "drones": 3,
    "layout": "ring_swap",
    "layout_spacing_m": 2.5,
    "neighbours": 2,
    "sensing_radius_m": 4.0,
    "collisions": "none",
    "collision_radius_m": 0.5,
    "separation_factor": 3.0,
    "separation_weight": 0.5,
    "transit_secs": 3.0,
}
CHANGED_SETS = [CHANGED, {**{k: v for k, v in CHANGED.items() if k != "vehicle_blend"}, **CHANGED_ALONE}]
HUMAN_SET = {**CHANGED, **HUMAN}

UNIT_SUFFIXES = {
    "s": "_secs",
    "m": "_m",
    "m/s": "_mps",
    "rad": "_rad",
    "kg": "_kg",
    "control steps": "_steps",
    "px": "_px",
}


def test_every_declared_option_is_in_help_with_its_unit_or_a_reason() -> None:
    text = pydoc.render_doc(quadgym.QuadgymEnv, renderer=pydoc.plaintext)
    table = _core.option_table()
    assert len({key for key, *_ in table}) == len(table), "an option declared twice"
    for key, default, doc, unit in table:
        assert f"``{key}`` (default ``{default!r}``, {unit}): {doc}." in text, key
        if unit.startswith("("):
            assert len(unit) > 2, f"{key}: a unitless option says why"
        else:
            assert key.endswith(UNIT_SUFFIXES[unit]), f"{key} is in {unit} but its name does not say so"
    for old, new in _core.deprecated_options():
        assert f"``{old}`` → ``{new}``" in text


def test_every_option_has_a_changed_value_here() -> None:
    declared = {key for key, *_ in _core.option_table()}
    assert set(CHANGED) | set(CHANGED_ALONE) | set(HUMAN) | set(WORLD_CHANGED) == declared, (
        "give each new option a value other than its default"
    )
    defaults = _core.EnvSpec("custom").options()
    for changed in [*CHANGED_SETS, HUMAN_SET, WORLD_CHANGED]:
        spec = _core.EnvSpec("custom", changed).options()
        same = sorted(k for k in changed if spec[k] == defaults[k])
        assert not same, f"these stay at their defaults: {same}"


def _resolved(env: gym.Env[Any, Any]) -> dict[str, Any]:
    return env.unwrapped.core_spec.options()  # type: ignore[attr-defined, no-any-return]


@pytest.mark.parametrize("changed", CHANGED_SETS)
def test_every_option_round_trips_through_pickling(changed: dict[str, Any]) -> None:
    env = gym.make("quadgym/Hover-v0", **changed)
    env.reset(seed=3)
    env.step(np.zeros(env.action_space.shape, dtype=np.float32))
    back = pickle.loads(pickle.dumps(env))
    assert _resolved(back) == _resolved(env) == _core.EnvSpec("hover", changed).options()
    assert back.unwrapped.core_spec == env.unwrapped.core_spec
    # The spec on its own pickles too, and keeps what it resolved.
    spec = env.unwrapped.core_spec
    assert pickle.loads(pickle.dumps(spec)) == spec


def test_the_world_options_round_trip_through_pickling() -> None:
    spec = _core.EnvSpec("custom", WORLD_CHANGED)
    assert pickle.loads(pickle.dumps(spec)) == spec
    assert _core.QuadWorldEnv(spec, 2).rows == 6


def test_the_viewer_options_round_trip_through_pickling() -> None:
    env = gym.make("quadgym/Hover-v0", **HUMAN_SET)
    back = pickle.loads(pickle.dumps(env))
    assert _resolved(back) == _resolved(env) == _core.EnvSpec("hover", HUMAN_SET).options()
    env.close()
    back.close()


@pytest.mark.parametrize("index", range(len(CHANGED_SETS)))
def test_every_option_round_trips_through_minari(tmp_path, monkeypatch, index: int) -> None:  # type: ignore[no-untyped-def]
    minari = pytest.importorskip("minari")
    monkeypatch.setenv("MINARI_DATASETS_PATH", str(tmp_path))
    kwargs = CHANGED_SETS[index]
    quadgym.collect_demonstrations(
        "quadgym/Hover-v0",
        50,
        dataset_id=f"quadgym/options{index}-v0",
        num_envs=2,
        dataset_metadata={"author": "t", "author_email": "t@quadgym.invalid", "code_permalink": "tests"},
        **kwargs,
    )
    env = minari.load_dataset(f"quadgym/options{index}-v0").recover_environment()
    assert _resolved(env) == _core.EnvSpec("hover", kwargs).options()


OLD_VALUES: dict[str, Any] = {
    "motor_time_constant": 0.02,
    "physics_dt": 0.002,
    "lookahead_dt": 0.2,
    "max_tilt": 1.0,
    "max_position_error": 4.0,
    "mass_range": [1.3, 1.6],
    "start_position_spread": 0.1,
    "start_velocity_spread": 0.1,
    "start_attitude_spread": 0.05,
    "motor_time_constant_range": [0.01, 0.03],
    "action_delay": 1,
    "observation_delay": 2,
}


@pytest.mark.parametrize(("old", "new"), _core.deprecated_options())
def test_a_deprecated_name_works_and_warns_once_naming_the_new_key(old: str, new: str) -> None:
    extra = {"model": "full"} if "motor" in old else {}
    with pytest.warns(DeprecationWarning) as caught:
        env = gym.make("quadgym/Hover-v0", max_episode_steps=50, **extra, **{old: OLD_VALUES[old]})
    ours = [w for w in caught if issubclass(w.category, DeprecationWarning)]
    assert len(ours) == 1, [str(w.message) for w in ours]
    assert repr(new) in str(ours[0].message) and repr(old) in str(ours[0].message)
    assert ours[0].filename == __file__, "the warning points at the caller's line"
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        now = gym.make("quadgym/Hover-v0", max_episode_steps=50, **extra, **{new: OLD_VALUES[old]})
    assert env.unwrapped.core_spec == now.unwrapped.core_spec


def test_deprecated_names_warn_once_from_every_constructor() -> None:
    from quadgym.sb3 import QuadgymVecEnv

    for build in (
        lambda: gym.make_vec("quadgym/Hover-v0", num_envs=3, max_tilt=1.0),
        lambda: QuadgymVecEnv("quadgym/Hover-v0", num_envs=3, max_tilt=1.0),
        lambda: quadgym.QuadgymEnv(max_tilt=1.0),
    ):
        with pytest.warns(DeprecationWarning) as caught:
            env = build()
        assert len([w for w in caught if "max_tilt_rad" in str(w.message)]) == 1
        env.close()


def test_old_and_new_name_together_is_an_error_naming_both() -> None:
    with pytest.raises(ConfigError, match="give max_tilt_rad or its deprecated name max_tilt, not both"):
        gym.make("quadgym/Hover-v0", max_tilt=1.0, max_tilt_rad=1.0)


def test_a_0_1_pickle_of_an_env_loads_and_continues() -> None:
    # The state a 0.1 env pickled: its keyword arguments (old names), its config as a dict and the Rust snapshot
    # (kebab-case enum values), no spec.
    import json

    with pytest.warns(DeprecationWarning):
        env = gym.make("quadgym/Hover-v0", max_tilt=0.9, model="full", motor_time_constant=0.01).unwrapped
    env.reset(seed=4)
    env.step(np.zeros(4, dtype=np.float32))
    state = env.__getstate__()
    snapshot = json.loads(state["_internal"])
    config = snapshot["config"]
    config["scenario"]["model"]["type"] = "full"
    config["action_mode"] = "thrust-accel"
    state["_internal"] = json.dumps(snapshot)
    state["_config"] = config
    del state["_core_spec"]
    old = type(env).__new__(type(env))
    with pytest.warns(DeprecationWarning) as caught:
        old.__setstate__(state)
    assert {"max_tilt_rad", "motor_time_constant_secs"} <= {str(w.message).split("'")[3] for w in caught}
    assert old.core_spec == env.core_spec
    a = np.full(4, 0.01, dtype=np.float32)
    np.testing.assert_array_equal(old.step(a)[0], env.step(a)[0])


def test_an_old_pickle_with_old_names_still_loads() -> None:
    # A 0.1 pickle holds the keyword arguments as given; rebuilding from them (as gymnasium's make(env.spec) and
    # Minari do) takes the old names with the warning.
    with pytest.warns(DeprecationWarning):
        env = gym.make("quadgym/Hover-v0", max_tilt=0.9)
    assert env.spec is not None and env.spec.kwargs == {"max_tilt": 0.9}
    with pytest.warns(DeprecationWarning):
        again = gym.make(env.spec)
    assert _resolved(again)["max_tilt_rad"] == 0.9


def test_kwargs_cross_as_python_objects_with_clear_errors() -> None:
    spec = _core.EnvSpec("custom", {"mass_range_kg": np.array([1.2, 1.8]), "scenario_seed": np.uint64(2**63 + 1)})
    options = spec.options()
    assert options["mass_range_kg"] == [1.2, 1.8] and options["scenario_seed"] == 2**63 + 1
    for bad, needle in (
        ({"max_tilt_rad": float("nan")}, "max_tilt_rad=nan; expected a finite number"),
        ({"mass_range_kg": [1.0, float("inf")]}, "mass_range_kg[1]=inf"),
        ({"params": {"mass_kg": object()}}, "params.mass_kg=<object object"),
        ({"scenario_seed": 2**70}, "scenario_seed"),
    ):
        with pytest.raises(ConfigError, match=None) as e:
            _core.EnvSpec("custom", bad)
        assert needle in str(e.value), str(e.value)


def test_the_options_reference_is_generated_from_the_declaration() -> None:
    import os
    from pathlib import Path

    from quadgym.envs import options_markdown

    path = Path(__file__).resolve().parent.parent / "docs" / "options.md"
    if os.environ.get("QUADGYM_WRITE_DOCS") == "1":
        path.write_text(options_markdown(), encoding="utf-8")
    assert path.read_text(encoding="utf-8") == options_markdown(), (
        "docs/options.md is stale: regenerate it with QUADGYM_WRITE_DOCS=1 pytest tests/test_options.py"
    )
