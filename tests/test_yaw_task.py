"""Track-v0's yaw task (``observe_yaw_error``, ``reward_weights.yaw``; ``quadgym-compare --yaw-weight``) and the fast
backend on ``--env robust``: the observed yaw error is the reference's yaw minus the vehicle's, wrapped; the
reward's tracking term loses the weighted yaw error; the comparison trains and names the yaw task's policies and
refuses bad weights; the fast backend trains Robust-v0 policies evaluated on every vehicle set, delays on and off."""

from __future__ import annotations

import json
import math
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest
import quadgym
from quadgym.errors import ConfigError
from quadgym.train import compare


def wrapped(angle: float) -> float:
    return angle - 2 * math.pi * math.floor((angle + math.pi) / (2 * math.pi))


def test_the_observed_yaw_error_is_the_wrapped_difference_and_the_reward_weighs_it() -> None:
    yaw = gym.make("quadgym/Track-v0", observe_yaw_error=True, reward_weights={"yaw": 0.4})
    plain = gym.make("quadgym/Track-v0")
    assert yaw.observation_space.shape[0] == plain.observation_space.shape[0] + 1
    obs, _ = yaw.reset(seed=5)
    plain.reset(seed=5)
    base = yaw.unwrapped
    turned = 0.0
    for _ in range(400):
        expected = wrapped(float(base.reference[9] - base.state[5]))
        assert obs[-1] == pytest.approx(expected, abs=1e-6)
        assert yaw.observation_space.contains(obs)
        action = np.array([0.0, 0.0, 0.0, 0.3], np.float32)  # a yaw torque: the yaw leaves the reference's
        obs, _, terminated, truncated, info = yaw.step(action)
        _, _, _, _, plain_info = plain.step(action)
        error = abs(wrapped(float(base.reference[9] - base.state[5])))
        turned = max(turned, error)
        tracking, plain_tracking = info["reward_terms"]["tracking"], plain_info["reward_terms"]["tracking"]
        assert tracking == pytest.approx(plain_tracking - 0.4 * error, abs=1e-9)
        if terminated or truncated:
            break
    assert turned > 0.2, f"the yaw error was exercised: {turned}"


def test_bad_yaw_weights_are_refused_with_the_name(tmp_path: Path) -> None:
    for bad in (0.0, -1.0, math.nan, math.inf):
        with pytest.raises(ConfigError, match="yaw_weight"):
            compare.yaw_task(bad)
    with pytest.raises(ConfigError, match="--yaw-weight"):
        compare.run(out=tmp_path, task="robust", yaw_weight=0.5)
    assert compare.main(["--yaw-weight", "0", "--out", str(tmp_path)]) == 2
    with pytest.raises(ConfigError, match="reward_weights"):
        gym.make("quadgym/Track-v0", reward_weights={"yaw_rad": 1.0})
    for bad in (math.nan, math.inf):  # Rust checks the weight itself, whoever sets it
        with pytest.raises(ConfigError, match=r"reward_weights\.yaw"):
            gym.make("quadgym/Track-v0", reward_weights={"yaw": bad})


def test_the_fast_backend_trains_the_yaw_task_and_names_it(tmp_path: Path) -> None:
    pytest.importorskip("skrl")
    result = compare.run(
        steps=4096, n_envs=64, eval_refs=1, out=tmp_path, plots=False, backend="fast", paper=False, yaw_weight=0.5
    )
    methods = {r["method"] for r in result.rows}
    assert "ppo-fast-direct+yaw0.5" in methods
    meta = json.loads((tmp_path / "results.json").read_text())
    assert meta["env_kwargs"]["observe_yaw_error"] is True
    assert meta["env_kwargs"]["reward_weights"] == {"yaw": 0.5}
    # The saved policy is the yaw task's: --load evaluates it on that task only (its observation is one longer).
    model = tmp_path / "models" / "ppo-fast-direct+yaw0.5.pt"
    again = compare.run(load=[model], eval_refs=1, out=tmp_path / "again", plots=False, paper=False, yaw_weight=0.5)
    assert {r["method"] for r in again.rows} >= {"ppo-fast-direct+yaw0.5"}
    with pytest.raises(ConfigError, match="observation"):
        compare.run(load=[model], eval_refs=1, out=tmp_path / "plain", plots=False, paper=False)


def test_the_fast_backend_trains_robust_v0_and_flies_every_set(tmp_path: Path) -> None:
    pytest.importorskip("skrl")
    result = compare.run(steps=4096, n_envs=64, eval_refs=1, out=tmp_path, plots=False, backend="fast", task="robust")
    cells = {(r["method"], r["set"]): r for r in result.rows}
    assert set(compare.ROBUST_SETS) == {"heldout", "heldout-undelayed", "crazyflie", "paper-vehicle"}
    for method in ("ppo-fast-robust", *compare.EXPERTS):
        for set_name in compare.ROBUST_SETS:
            assert cells[(method, set_name)]["episodes"] == 1, (method, set_name)
    from quadgym.train.fast import load_policy

    policy = load_policy(tmp_path / "models" / "ppo-fast-robust.pt")
    assert policy.agent.policy.mean[0].out_features == compare.FAST_ROBUST_HIDDEN[0]
    assert compare.default_steps("fast", "robust") == compare.FAST_ROBUST_STEPS
    assert compare.default_n_envs("fast", "robust") == compare.FAST_ROBUST_N_ENVS
    assert compare.default_n_envs("fast") == compare.DEFAULT_N_ENVS["fast"]
    # The export path takes it: the C actor and observation builder of the rotor-speed policy.
    from quadgym import export

    folder = tmp_path / "export"
    model = str(tmp_path / "models" / "ppo-fast-robust.pt")
    assert export.main([model, "--out", str(folder), "--format", "c"]) == 0
    header = (folder / "quadgym_policy.h").read_text()
    assert "#define QUADGYM_POLICY_OBSERVATION_SIZE 41" in header and "#define QUADGYM_POLICY_ACTION_SIZE 4" in header


def test_the_robust_comparison_trains_a_deployment_action_mode(tmp_path: Path) -> None:
    pytest.importorskip("skrl")
    result = compare.run(
        steps=2048, n_envs=64, eval_refs=1, out=tmp_path, plots=False, backend="fast", task="robust",
        action_mode="body_rates", paper=False,
    )  # fmt: skip
    rows = [r for r in result.rows if r["method"] == "ppo-fast-robust-body_rates"]
    assert {r["set"] for r in rows} == set(compare.ROBUST_SETS)
    meta = json.loads((tmp_path / "models" / "ppo-fast-robust-body_rates.json").read_text())
    assert meta["env_kwargs"] == {"action_mode": "body_rates"}
    # Evaluated (and loaded) in its own action mode: the saved policy acts in body_rates on every set.
    from quadgym.train import saved

    model = tmp_path / "models" / "ppo-fast-robust-body_rates.pt"
    assert saved.load(model).env_kwargs == {"action_mode": "body_rates"}
    # The export ships it for one vehicle: the body-rate map is built for the vehicle it is given.
    from quadgym import export

    with pytest.raises(ConfigError, match="vehicle_blend draws the designed vehicle per episode"):
        export.export(model, tmp_path / "drawn", formats=["c"])
    crazyflie = {"params": "crazyflie", "vehicle_blend": None}
    written = export.export(model, tmp_path / "cf", formats=["c"], env_kwargs=crazyflie)
    assert "BODY_RATES" in written["h"].read_text().upper()
    assert export.main([str(model), "--target", "crazyflie", "--out", str(tmp_path / "app"), "--env-options",
                        json.dumps(crazyflie)]) == 0  # fmt: skip
    with pytest.raises(ConfigError, match="--action-mode is --env robust's"):
        compare.run(action_mode="body_rates", out=tmp_path / "track", plots=False)
    with pytest.raises(ConfigError, match="action_mode"):
        compare.run(task="robust", action_mode="sideways", steps=64, out=tmp_path / "bad", plots=False)


def test_the_delays_off_set_has_no_delays() -> None:
    with gym.make("quadgym/Robust-v0", **compare.ROBUST_SETS["heldout-undelayed"]) as env:
        options = env.unwrapped.core_spec.options()
    assert options["action_delay_steps"] == 0 and options["observation_delay_steps"] == 0


def test_the_start_yaw_spread_turns_the_start_alone() -> None:
    spread = 1.0
    starts = []
    for seed in range(40):
        with gym.make("quadgym/Track-v0", start_yaw_spread_rad=spread) as env:
            env.reset(seed=seed)
            state, reference = env.unwrapped.state, env.unwrapped.reference
        with gym.make("quadgym/Track-v0") as plain:
            plain.reset(seed=seed)
            unturned = plain.unwrapped.state
        offset = float(state[5] - reference[9])
        assert abs(offset) <= spread
        starts.append(offset)
        # Only the yaw moves: the position, tilt and velocity start as without the spread.
        assert np.array_equal(np.delete(state, 5), np.delete(unturned, 5))
    assert max(starts) - min(starts) > spread, "the start yaw spreads over the range"
    with pytest.raises(ConfigError, match="start_yaw_spread_rad"):
        gym.make("quadgym/Track-v0", start_yaw_spread_rad=-0.1)


def test_quadgym_evaluate_knows_every_set_the_comparison_flies() -> None:
    from quadgym import evaluation

    assert evaluation.SETS["quadgym/Robust-v0"] == tuple(compare.ROBUST_SETS)
    assert evaluation.SETS["quadgym/Track-v0"] == compare.TRACK_SETS
    result = quadgym.evaluate(
        lambda obs: np.zeros(4, np.float32), "quadgym/Robust-v0", sets=["heldout-undelayed"], episodes=1, experts=False
    )
    assert {(r["method"], r["set"]) for r in result.rows} == {("policy", "heldout-undelayed")}
