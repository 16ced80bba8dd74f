"""The experts from Python, and agreement with the Rust benchmark and simulator: one implementation, not two."""

from __future__ import annotations

import json

import gymnasium as gym
import numpy as np
import pytest
import quadgym
from quadgym import _core
from quadgym.errors import ConfigError


def test_every_expert_is_callable_on_an_env_state_and_reference() -> None:
    env = gym.make("quadgym/Hover-v0").unwrapped
    env.reset(seed=0)
    for cls in (quadgym.experts.Smc, quadgym.experts.APdSmc, quadgym.experts.AfPdSmc, quadgym.experts.Pid):
        expert = cls()
        expert.reset()
        u = expert(env.state, env.reference, t=env.time)
        assert u.shape == (4,) and np.all(np.isfinite(u))
        internals = expert.internals()
        assert {"x", "y", "z", "theta", "phi", "psi", "theta_d", "phi_d"} <= set(internals)


def test_expert_config_keywords_are_the_rust_fields() -> None:
    assert "0.2" in repr(quadgym.experts.AfPdSmc(gain_spread=0.2))
    with pytest.raises(ConfigError, match="gain_sprad"):
        quadgym.experts.AfPdSmc(gain_sprad=0.2)
    with pytest.raises(ConfigError, match="gain_spread"):
        quadgym.experts.APdSmc(gain_spread=1.5)
    with pytest.raises(ConfigError, match="'smc', 'a-pd-smc', 'af-pd-smc', 'pid'"):
        quadgym.experts.make_expert("lqr")


def test_non_finite_state_gives_an_error_not_nan() -> None:
    expert = quadgym.experts.AfPdSmc()
    state = np.zeros(12)
    state[4] = np.nan
    with pytest.raises(quadgym.QuadgymError, match="non-finite state"):
        expert(state, np.zeros(12))


@pytest.mark.parametrize("scenario", ["a", "b"])
def test_expert_episode_through_the_env_matches_the_rust_benchmark(scenario: str) -> None:
    """AF-PD-SMC driving PaperArc-v0 (residual mode, zero residual, control at 1 kHz as in the benchmark)."""
    env = gym.make("quadgym/PaperArc-v0", scenario=scenario, action_mode="residual", control_decimation=1).unwrapped
    env.reset(seed=0)
    times, states, refs, inputs = [], [], [], []
    zero = np.zeros(4, dtype=np.float32)
    while True:
        times.append(env.time)
        states.append(env.state)
        refs.append(env.reference)
        *_, terminated, truncated, _ = env.step(zero)
        inputs.append(env.last_input)
        if terminated or truncated:
            break
    assert truncated and not terminated and len(times) == 60_000
    name = f"paper-{scenario}"
    ours = _core.episode_metrics(name, np.array(times), np.array(states), np.array(refs), np.array(inputs), 0.001)
    bench = _core.benchmark_metrics(name, json.dumps({"type": "af-pd-smc"}))
    for key in ("rmse_m", "iae_m_s", "itae_m_s2"):
        np.testing.assert_allclose(ours[key], bench[key], rtol=0, atol=1e-9)
    assert ours["max_error_m"] == pytest.approx(bench["max_error_m"], abs=1e-9)
    for d_ours, d_bench in zip(ours["disturbances"], bench["disturbances"], strict=True):
        assert d_ours["peak_error_m"] == pytest.approx(d_bench["peak_error_m"], abs=1e-9)
        assert d_ours["residual_error_m"] == pytest.approx(d_bench["residual_error_m"], abs=1e-9)
        assert d_ours["recovery_secs"] == d_bench["recovery_secs"]


@pytest.mark.parametrize("model", ["reduced", "full"])
def test_env_trajectory_equals_the_rust_simulator(model: str) -> None:
    env = gym.make("quadgym/PaperArc-v0", model=model, action_mode="thrust_accel", episode_secs=3.0).unwrapped
    env.reset(seed=0)
    rng = np.random.default_rng(1)
    states, inputs = [env.state], []
    for _ in range(300):
        env.step(rng.uniform(-0.05, 0.05, 4).astype(np.float32) + np.array([0.05, 0, 0, 0], dtype=np.float32))
        states.append(env.state)
        inputs.append(env.last_input)
    config = json.loads(env.core_spec.config_json())
    scenario = json.dumps(config["scenario"])
    if model == "full":
        # The full model's applied input is what the rotors realise; the simulator is driven by the same commands
        # only for the reduced model, so here compare the env against itself under a replay instead.
        replay = gym.make("quadgym/PaperArc-v0", model=model, action_mode="thrust_accel", episode_secs=3.0).unwrapped
        replay.reset(seed=0)
        rng = np.random.default_rng(1)
        for k in range(300):
            replay.step(rng.uniform(-0.05, 0.05, 4).astype(np.float32) + np.array([0.05, 0, 0, 0], dtype=np.float32))
            if k == 299:
                assert np.array_equal(replay.state, states[-1])
        return
    reference = _core.simulate(scenario, np.array(inputs), config["scenario"]["seed"])
    assert np.array_equal(reference, np.array(states)), "the env must be the Rust simulator, bit for bit"


def test_expert_action_drives_each_mode_like_the_expert() -> None:
    # thrust_accel clips the expert's angular accelerations at ±20 rad/s² (documented), so it is not expected to
    # reproduce the expert; residual and gains carry its command whole.
    for mode in ("residual", "gains"):
        env = gym.make("quadgym/PaperArc-v0", action_mode=mode, episode_secs=10.0)
        env.reset(seed=0)
        base = env.unwrapped
        while True:
            *_, terminated, truncated, info = env.step(base.expert_action("af-pd-smc"))
            if terminated or truncated:
                break
        assert truncated, f"{mode}: the expert crashed ({info})"
        err = np.linalg.norm(base.reference[:3] - base.state[:3])
        assert err < 0.1, f"{mode}: |e| = {err}"


def test_collect_demonstrations(tmp_path) -> None:  # type: ignore[no-untyped-def]
    path = tmp_path / "demo.npz"
    data = quadgym.collect_demonstrations(
        "quadgym/Hover-v0", 300, expert="af-pd-smc", seed=2, path=path, episode_secs=1.0
    )
    assert data["observations"].shape == (300, 28) and data["actions"].shape == (300, 4)
    # 1 s episodes at 100 Hz are truncated at steps 100, 200 and 300.
    assert data["dones"].sum() == 3 and data["dones"][99] and data["dones"][299]
    assert np.all(np.abs(data["actions"]) <= 1.0)
    saved = np.load(path)
    assert set(saved.files) == {"observations", "actions", "rewards", "dones", "next_observations"}
    np.testing.assert_array_equal(saved["rewards"], data["rewards"])
    again = quadgym.collect_demonstrations("quadgym/Hover-v0", 300, expert="af-pd-smc", seed=2, episode_secs=1.0)
    np.testing.assert_array_equal(again["observations"], data["observations"])
