"""One ``max_episode_steps`` means one episode length on every path a user builds an env by: ``gymnasium.make``,
``gymnasium.make_vec`` (quadgym's native batch and gymnasium's SYNC vectoriser), RLlib's env creator and the SB3
adapter, above and below the env's own default length."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest
import quadgym
from quadgym import ConfigError

ENV_ID = "quadgym/Hover-v0"
DEFAULT_STEPS = 1000  # Hover-v0: 10 s at 100 Hz control
LENGTHS = (400, 1300)  # below and above the default


def scalar_length(env: gym.Env) -> int:
    env.reset(seed=3)
    base = env.unwrapped
    for k in range(1, 5000):
        _, _, terminated, truncated, _ = env.step(base.expert_action("pid"))
        assert not terminated, "the expert hovers; only the time limit ends the episode"
        if truncated:
            return k
    raise AssertionError("no truncation in 5000 steps")


def vector_length(env: gym.vector.VectorEnv, expert_actions) -> int:  # type: ignore[no-untyped-def]
    env.reset(seed=3)
    for k in range(1, 5000):
        _, _, terminated, truncated, _ = env.step(expert_actions())
        assert not terminated.any()
        if truncated.any():
            assert truncated.all(), "every env of the batch started together"
            return k
    raise AssertionError("no truncation in 5000 steps")


def test_the_default_length_is_the_same_everywhere() -> None:
    assert scalar_length(gym.make(ENV_ID)) == DEFAULT_STEPS
    v = gym.make_vec(ENV_ID, num_envs=2, vectorization_mode="vector_entry_point")
    assert vector_length(v, lambda: v.unwrapped.expert_actions("pid")) == DEFAULT_STEPS


@pytest.mark.parametrize("steps", LENGTHS)
def test_gym_make_max_episode_steps_sets_the_env_s_own_length(steps: int) -> None:
    env = gym.make(ENV_ID, max_episode_steps=steps)
    assert scalar_length(env) == steps
    assert env.spec is not None and env.spec.max_episode_steps == steps
    # The env itself ends there too, with or without gymnasium's TimeLimit around it.
    inner = env.unwrapped
    inner.reset(seed=3)
    ends = [inner.step(inner.expert_action("pid"))[3] for _ in range(steps)]
    assert ends[-1] and not any(ends[:-1])
    # Rebuilt from its spec (as Minari's recover_environment does), it keeps the length.
    assert scalar_length(gym.make(env.spec)) == steps


@pytest.mark.parametrize("steps", LENGTHS)
def test_make_vec_max_episode_steps_gives_the_same_length(steps: int) -> None:
    native = gym.make_vec(ENV_ID, num_envs=2, vectorization_mode="vector_entry_point", max_episode_steps=steps)
    assert vector_length(native, lambda: native.unwrapped.expert_actions("pid")) == steps
    sync = gym.make_vec(ENV_ID, num_envs=2, vectorization_mode="sync", max_episode_steps=steps)
    assert vector_length(sync, lambda: np.stack(sync.call("expert_action", "pid"))) == steps


@pytest.mark.parametrize("steps", LENGTHS)
def test_rllib_s_env_creator_gives_the_same_length(steps: int) -> None:
    from quadgym.train.rllib import make_env  # imports no ray

    batch = make_env(ENV_ID, {"num_envs": 2, "max_episode_steps": steps})
    assert vector_length(batch, lambda: batch.unwrapped.expert_actions("pid")) == steps


@pytest.mark.parametrize("steps", LENGTHS)
def test_the_sb3_adapter_gives_the_same_length(steps: int) -> None:
    pytest.importorskip("stable_baselines3", reason="stable-baselines3 (and torch) is not installed in this venv")
    from quadgym.sb3 import QuadgymVecEnv

    env = QuadgymVecEnv(ENV_ID, num_envs=2, seed=3, max_episode_steps=steps)
    env.reset()
    for k in range(1, 5000):
        _, _, dones, infos = env.step(np.stack(env.env_method("expert_action", "pid")))
        if dones.any():
            assert dones.all() and all(i["TimeLimit.truncated"] for i in infos)
            assert k == steps
            return
    raise AssertionError("no episode end in 5000 steps")


def test_gym_make_with_both_lengths_is_a_config_error() -> None:
    with pytest.raises(ConfigError, match="episode_secs or max_episode_steps, not both"):
        gym.make(ENV_ID, max_episode_steps=50, episode_secs=2.0)


def test_max_episode_steps_minus_one_keeps_the_env_s_own_length() -> None:
    # gymnasium's -1 means "no TimeLimit wrapper"; the env still ends at its own length.
    env = gym.make(ENV_ID, max_episode_steps=-1)
    assert not isinstance(env, gym.wrappers.TimeLimit)
    assert scalar_length(env) == DEFAULT_STEPS


def test_an_env_built_by_its_class_is_untouched_by_the_spec() -> None:
    env = quadgym.HoverEnv(max_episode_steps=30)
    assert env.spec is None
    assert scalar_length(env) == 30
