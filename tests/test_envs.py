"""The gymnasium environments: API conformance, seeding, pickling, and bad input."""

from __future__ import annotations

import pickle

import cloudpickle
import gymnasium as gym
import numpy as np
import pytest
import quadgym
from gymnasium.utils.env_checker import check_env
from quadgym import ActionError, ConfigError, QuadgymError, ResetNeededError

from .conftest import ALL_IDS, MODES


@pytest.mark.parametrize("env_id", ALL_IDS)
@pytest.mark.parametrize("mode", MODES)
def test_gymnasium_check_env(env_id: str, mode: str) -> None:
    check_env(gym.make(env_id, action_mode=mode).unwrapped, skip_render_check=True)


@pytest.mark.parametrize("env_id", ALL_IDS)
def test_gymnasium_check_env_rotor_speeds_on_the_full_model(env_id: str) -> None:
    env = gym.make(env_id, model="full", motor_time_constant_secs=0.02, action_mode="rotor_speeds")
    check_env(env.unwrapped, skip_render_check=True)


@pytest.mark.parametrize("env_id", ALL_IDS)
def test_sb3_check_env(env_id: str) -> None:
    env_checker = pytest.importorskip(
        "stable_baselines3.common.env_checker", reason="stable-baselines3 (and torch) is not installed in this venv"
    )
    env_checker.check_env(gym.make(env_id).unwrapped, warn=True)


def rollout(env: gym.Env, seed: int, steps: int = 200) -> list[np.ndarray]:
    obs, _ = env.reset(seed=seed)
    out = [obs]
    rng = np.random.default_rng(0)
    for _ in range(steps):
        obs, reward, terminated, truncated, _ = env.step(
            rng.uniform(-0.2, 0.2, env.action_space.shape).astype(np.float32)
        )
        out.append(np.append(obs, reward))
        if terminated or truncated:
            break
    return out


@pytest.mark.parametrize("env_id", ALL_IDS)
def test_same_seed_same_episode_other_seed_differs(env_id: str) -> None:
    a = rollout(gym.make(env_id), seed=3)
    b = rollout(gym.make(env_id), seed=3)
    c = rollout(gym.make(env_id), seed=4)
    assert len(a) == len(b) and all(np.array_equal(x, y) for x, y in zip(a, b, strict=True))
    if env_id == "quadgym/PaperArc-v0":
        # The paper scenario is deterministic: the seed has nothing to draw.
        return
    assert not all(np.array_equal(x, y) for x, y in zip(a, c, strict=False))


def test_observations_are_fresh_arrays(hover: gym.Env) -> None:
    o1, _ = hover.reset(seed=0)
    o2, *_ = hover.step(np.zeros(4, dtype=np.float32))
    assert not np.shares_memory(o1, o2)
    s1, s2 = hover.unwrapped.state, hover.unwrapped.state
    assert not np.shares_memory(s1, s2) and np.array_equal(s1, s2)


@pytest.mark.parametrize("dumps,loads", [(pickle.dumps, pickle.loads), (cloudpickle.dumps, cloudpickle.loads)])
@pytest.mark.parametrize("env_id", ALL_IDS)
def test_pickle_round_trip_mid_episode(env_id: str, dumps, loads) -> None:  # type: ignore[no-untyped-def]
    env = gym.make(env_id, action_mode="residual").unwrapped
    env.reset(seed=11)
    for _ in range(10):
        env.step(np.full(4, 0.1, dtype=np.float32))
    copy = loads(dumps(env))
    assert np.array_equal(copy.state, env.state)
    for _ in range(25):
        a = env.step(np.full(4, -0.1, dtype=np.float32))
        b = copy.step(np.full(4, -0.1, dtype=np.float32))
        assert np.array_equal(a[0], b[0]) and a[1:4] == b[1:4]
        if a[2] or a[3]:  # Robust-v0's delays can end the episode early: both copies end it alike
            break
    # Later resets without a seed continue the same generator.
    assert np.array_equal(env.reset()[0], copy.reset()[0])
    # A fresh env pickles too.
    assert loads(dumps(gym.make(env_id).unwrapped)).action_space == env.action_space


def test_reward_is_the_exact_sum_of_its_terms_and_info_names_the_crash() -> None:
    env = gym.make("quadgym/Hover-v0")
    env.reset(seed=0)
    for _ in range(500):
        _, reward, terminated, _, info = env.step(np.array([-1.0, 1.0, 0.0, 0.0], dtype=np.float32))
        terms = info["reward_terms"]
        assert set(terms) == {"tracking", "effort", "smoothness", "alive", "crash"}
        assert reward == sum(terms.values())
        if terminated:
            assert info["termination_reason"] in {"below-ground", "tilt-limit", "out-of-bounds", "non-finite-state"}
            assert terms["crash"] < 0
            break
    else:
        pytest.fail("falling with zero thrust and a large roll command must terminate")
    with pytest.raises(ResetNeededError, match="reset"):
        env.step(np.zeros(4, dtype=np.float32))


def test_truncation_at_the_episode_length() -> None:
    env = gym.make(
        "quadgym/Hover-v0",
        episode_secs=0.5,
        action_mode="residual",
        start_position_spread_m=0.0,
        start_velocity_spread_mps=0.0,
        start_attitude_spread_rad=0.0,
    )
    env.reset(seed=0)
    steps = 0
    while True:
        *_, terminated, truncated, _ = env.step(np.zeros(4, dtype=np.float32))
        steps += 1
        if terminated or truncated:
            break
    assert truncated and not terminated and steps == 50


def test_bad_actions_raise_the_documented_errors(hover: gym.Env) -> None:
    hover.reset(seed=0)
    with pytest.raises(ActionError, match=r"shape \(4,\)"):
        hover.step(np.zeros(5, dtype=np.float32))
    with pytest.raises(ActionError, match=r"shape \(4,\)"):
        hover.step(np.zeros((1, 4), dtype=np.float32))
    with pytest.raises(ActionError, match="dtype"):
        hover.step(np.array(["a", "b", "c", "d"]))
    with pytest.raises(ActionError, match="finite"):
        hover.step(np.array([0.0, np.nan, 0.0, 0.0], dtype=np.float32))
    with pytest.raises(ValueError):
        hover.step(np.array([np.inf, 0.0, 0.0, 0.0]))
    assert issubclass(ActionError, QuadgymError) and issubclass(ActionError, ValueError)


def test_step_before_reset_raises() -> None:
    env = gym.make("quadgym/Hover-v0").unwrapped
    with pytest.raises(ResetNeededError, match="reset"):
        env.step(np.zeros(4, dtype=np.float32))
    with pytest.raises(ResetNeededError):
        _ = env.state


@pytest.mark.parametrize(
    "kwargs,needle",
    [
        ({"bogus": 1}, "allowed: action_delay_steps, action_history, action_mode"),
        ({"action_mode": "torques"}, "action_mode: unknown variant `torques`, expected one of `thrust_accel`"),
        ({"model": "quantum"}, "model: unknown variant `quantum`, expected one of `reduced`, `full`, `rigid_body`"),
        ({"position_noise": 0.1}, "renamed start_position_spread_m"),
        ({"scenario_seed": -1}, "scenario_seed"),
        (
            {"action_mode": "rotor_speeds"},
            "allowed with model='reduced': 'thrust_accel', 'residual', 'gains'; or set model='full' or "
            "model='rigid_body'",
        ),
        ({"wind": "hurricane"}, "'none', 'dryden', 'paper-a', 'paper-b'"),
        ({"physics_dt_secs": -1.0}, "physics_dt_secs"),
        ({"control_decimation": 2.5}, "control_decimation"),
        ({"mass_range_kg": (2.0, 1.0)}, "mass_range_kg"),
        ({"params": {"mass_kg": -1.0}}, "params.mass_kg"),
        ({"params": {"mas_kg": 1.0}}, "mas_kg"),
        ({"reward_weights": {"tracking": float("nan")}}, "tracking"),
    ],
)
def test_invalid_keywords_name_the_key_and_the_allowed_values(kwargs: dict, needle: str) -> None:
    with pytest.raises(ConfigError, match=needle.replace("(", r"\(").replace(")", r"\)")):
        gym.make("quadgym/Hover-v0", **kwargs)


def test_the_action_mode_error_lists_exactly_what_the_user_may_write() -> None:
    # Every spelling the message offers works where it says it does (snake_case, as the keywords are written).
    import re

    with pytest.raises(ConfigError) as caught:
        gym.make("quadgym/Hover-v0", action_mode="rotor_speeds")
    message = str(caught.value)
    assert "-" not in message.split("allowed", 1)[1], message  # no kebab-case value in the offer
    allowed, models = message.split("allowed with model='reduced': ", 1)[1].split("; or set ", 1)
    for mode in re.findall(r"'([a-z_]+)'", allowed):
        gym.make("quadgym/Hover-v0", action_mode=mode).close()
    for model in re.findall(r"model='([a-z_]+)'", models):
        gym.make("quadgym/Hover-v0", action_mode="rotor_speeds", model=model).close()
    assert len(re.findall(r"'([a-z_]+)'", allowed)) == 3


def test_an_unknown_render_mode_is_a_config_error() -> None:
    with pytest.raises(ConfigError, match="render_mode") as e:
        quadgym.HoverEnv(render_mode="video")
    assert "rgb_array" in str(e.value)


def test_bad_seed_is_a_config_error(hover: gym.Env) -> None:
    with pytest.raises(ConfigError, match="seed"):
        hover.reset(seed=-1)


def test_a_rust_panic_becomes_a_quadgym_error() -> None:
    from quadgym import _core

    with pytest.raises(QuadgymError, match="deliberate panic"):
        _core._raise_panic_for_tests()


def test_state_and_last_input_are_documented_copies() -> None:
    env = gym.make("quadgym/PaperArc-v0", action_mode="thrust_accel").unwrapped
    env.reset(seed=0)
    env.step(np.array([0.5, 0.0, 0.0, 0.0], dtype=np.float32))
    assert env.state.shape == (12,) and env.state.dtype == np.float64
    u = env.last_input
    assert u.shape == (4,)
    assert u[0] == pytest.approx(1.5 * 9.81 * 1.5)


def test_version_comes_from_the_crate() -> None:
    import pathlib
    import re

    cargo = (pathlib.Path(__file__).parents[1] / "Cargo.toml").read_text()
    match = re.search(r'^version = "([^"]+)"', cargo, re.MULTILINE)
    assert match is not None and quadgym.__version__ == match.group(1)


@pytest.mark.parametrize("joined_at", [0, 7])
def test_a_restored_env_keeps_the_experts_that_expert_action_registered(joined_at: int) -> None:
    # Found by the state machine of tests/test_properties.py: a pickled env forgot the experts that expert_action
    # had registered (they follow every step), so after the restore expert_action gave another answer.
    def run(round_trip: bool) -> np.ndarray:
        env = gym.make("quadgym/Hover-v0").unwrapped
        env.reset(seed=0)
        for k in range(12):
            if k == joined_at:
                env.expert_action("af-pd-smc")
            env.step(np.full(4, 0.05, dtype=np.float32))
        if round_trip:
            env = pickle.loads(pickle.dumps(env))
        env.step(np.zeros(4, dtype=np.float32))
        return env.expert_action("af-pd-smc")

    np.testing.assert_array_equal(run(True), run(False))


LAYOUT_OPTIONS = [
    {},
    {"lookahead_steps": 5},
    {"action_history": 3},
    {"observe_hover_thrust": True, "model": "full"},
    {"action_mode": "gains", "lookahead_steps": 0},
    {"observe_yaw_error": True, "observe_hover_thrust": True, "model": "full", "action_history": 2},
]


@pytest.mark.parametrize("env_id", ALL_IDS)
@pytest.mark.parametrize("kwargs", LAYOUT_OPTIONS)
def test_the_documented_observation_layout_is_the_env_s(env_id: str, kwargs: dict) -> None:
    import re

    from quadgym import _core

    env = gym.make(env_id, **kwargs).unwrapped
    layout = env.core_spec.observation_layout()
    n = env.observation_space.shape[0]
    assert sum(length for _, length, *_ in layout) == n
    low = np.concatenate([np.full(length, lo, np.float32) for _, length, _, _, lo, _ in layout])
    high = np.concatenate([np.full(length, hi, np.float32) for _, length, _, _, _, hi in layout])
    np.testing.assert_array_equal(low, env.observation_space.low)
    np.testing.assert_array_equal(high, env.observation_space.high)
    # help()'s table, its symbolic ranges evaluated for this config, gives the same segments.
    doc = quadgym.QuadgymEnv.__doc__ or ""
    symbols = {"H": env._options["lookahead_steps"], "k": env._options["action_history"], "A": env._n}

    def value(expr: str) -> int:
        expr = re.sub(r"(\d)([HkA])", r"\1*\2", expr).replace("kA", "k*A")
        return int(eval(expr, {}, dict(symbols)))

    documented = {}
    for index, content, _unit, _bound in _core.observation_layout_doc():
        assert f"| {index} | {content} |" in doc, content
        if index == "last":
            documented[content] = (n - 1, 1)
        elif " … " in index:
            a, b = index.split(" … ")
            documented[content] = (value(a), value(b.removesuffix("−1")) - value(a))
        elif "-" in index:
            a, b = map(int, index.split("-"))
            documented[content] = (a, b - a + 1)
        else:  # one value at a symbolic index
            documented[content] = (value(index), 1)
    for start, length, content, *_ in layout:
        assert documented[content] == (start, length), content


def test_the_documented_action_scales_are_the_env_s() -> None:
    import re

    from quadgym import _core

    doc = quadgym.QuadgymEnv.__doc__ or ""
    modes = {name: (n, text) for name, n, text in _core.action_mode_docs()}
    assert set(modes) == {"thrust_accel", "rotor_speeds", "motor_forces", "body_rates", "residual", "gains"}
    for name, (n, text) in modes.items():
        assert f"- ``{name!r}`` (n = {n}): {text};" in doc
        assert gym.make("quadgym/Hover-v0", action_mode=name, model="full").action_space.shape == (n,)
    scale = float(re.search(r"u4\.\.u6 = ([\d.]+) rad/s²", modes["thrust_accel"][1]).group(1))
    env = gym.make("quadgym/Hover-v0").unwrapped
    env.reset(seed=0)
    env.step(np.array([0.0, 0.5, -0.25, 1.0], dtype=np.float32))
    np.testing.assert_allclose(env.last_input[1:], [0.5 * scale, -0.25 * scale, scale])
    assert "RobustEnv" in doc and "rigid_body" in doc and "``sensor``" in doc
