"""Action and observation delays from Python: the drawn delays in the reset info (scalar and batch), gymnasium's
checker on a delayed env, and named errors for bad delays. Exactness is tested in Rust
(`env-core/tests/delays.rs`)."""

from __future__ import annotations

import gymnasium as gym
import pytest
import quadgym
from gymnasium.utils.env_checker import check_env


def test_the_drawn_delays_are_in_the_reset_info() -> None:
    env = gym.make("quadgym/Track-v0", action_delay=2, observation_delay=[0, 3])
    seen = set()
    for seed in range(12):
        _, info = env.reset(seed=seed)
        assert info["action_delay_steps"] == 2
        assert 0 <= info["observation_delay_steps"] <= 3
        seen.add(info["observation_delay_steps"])
    assert len(seen) > 1, "the observation delay is drawn per episode"
    _, again = env.reset(seed=5)
    _, first = env.reset(seed=5)
    assert again["observation_delay_steps"] == first["observation_delay_steps"], "reproducible per seed"
    _, plain = gym.make("quadgym/Track-v0").reset(seed=0)
    assert "action_delay_steps" not in plain, "envs without delays keep their info"


def test_a_delayed_env_passes_gymnasiums_checker() -> None:
    check_env(gym.make("quadgym/Hover-v0", action_delay=[1, 3], observation_delay=2).unwrapped)


def test_the_batch_reports_every_envs_delays() -> None:
    envs = gym.make_vec("quadgym/Hover-v0", num_envs=16, action_delay=[0, 3], observation_delay=[0, 3])
    _, info = envs.reset(seed=1)
    for key in ("action_delay_steps", "observation_delay_steps"):
        assert info[key].shape == (16,) and info[f"_{key}"].all()
        assert info[key].max() <= 3 and len(set(info[key].tolist())) > 1
    for i in (0, 7):
        _, single = gym.make("quadgym/Hover-v0", action_delay=[0, 3], observation_delay=[0, 3]).reset(seed=1 + i)
        assert single["action_delay_steps"] == info["action_delay_steps"][i]
        assert single["observation_delay_steps"] == info["observation_delay_steps"][i]
    envs.close()


@pytest.mark.parametrize(
    ("kwargs", "key"),
    [
        ({"action_delay": -1}, "action_delay"),
        ({"action_delay": 1.5}, "action_delay"),
        ({"observation_delay": [3, 1]}, "observation_delay"),
        ({"observation_delay": 1000}, "observation_delay"),
        ({"action_delay": "two"}, "action_delay"),
    ],
)
def test_bad_delays_are_config_errors_naming_the_key(kwargs: dict[str, object], key: str) -> None:
    with pytest.raises(quadgym.ConfigError, match=key):
        gym.make("quadgym/Hover-v0", **kwargs)
