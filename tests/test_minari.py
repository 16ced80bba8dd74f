"""Minari datasets of the experts, collected from the native vector env: the round trip through minari's own
reader, the env recovered from the dataset, agreement with the scalar env, and bad ids."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest
import quadgym
from quadgym.errors import ConfigError

minari = pytest.importorskip("minari")

METADATA = {
    "author": "quadgym tests",
    "author_email": "tests@quadgym.invalid",
    "code_permalink": "tests/test_minari.py",
}


def test_a_dataset_round_trips_and_matches_the_scalar_env(tmp_path, monkeypatch) -> None:  # type: ignore[no-untyped-def]
    monkeypatch.setenv("MINARI_DATASETS_PATH", str(tmp_path))
    kwargs = {"episode_secs": 0.3}  # 30 control steps, so that episodes end within the budget
    written = quadgym.collect_demonstrations(
        "quadgym/Hover-v0",
        400,
        seed=5,
        dataset_id="quadgym/hover-af-pd-smc-v0",
        num_envs=4,
        dataset_metadata=METADATA,
        **kwargs,
    )
    dataset = minari.load_dataset("quadgym/hover-af-pd-smc-v0")
    # 100 batch steps of 4 envs: three 30-step episodes per env, each followed by its autoreset step.
    assert dataset.total_episodes == written.total_episodes == 12
    assert dataset.total_steps == 12 * 30
    episodes = list(dataset.iterate_episodes())
    first = episodes[0]
    assert first.observations.shape == (31, 28) and first.observations.dtype == np.float32
    assert first.actions.shape == (30, 4) and first.actions.dtype == np.float32
    assert first.rewards.shape == first.terminations.shape == first.truncations.shape == (30,)
    assert first.truncations[-1] and not first.terminations.any()
    # The recorded spec rebuilds the same env.
    env = dataset.recover_environment()
    assert env.spec is not None and env.spec.id == "quadgym/Hover-v0" and env.spec.kwargs == kwargs
    # Env 0 of the batch was seeded 5: the scalar env flying the expert from seed 5 gives the same episode.
    with gym.make("quadgym/Hover-v0", **kwargs) as scalar:
        obs, _ = scalar.reset(seed=5)
        observations, actions = [obs], []
        for _ in range(30):
            action = scalar.unwrapped.expert_action("af-pd-smc")
            obs, *_ = scalar.step(action)
            observations.append(obs)
            actions.append(action)
    np.testing.assert_array_equal(first.observations, np.asarray(observations))
    np.testing.assert_array_equal(first.actions, np.asarray(actions))


def test_bad_dataset_input_is_a_clear_error(tmp_path, monkeypatch) -> None:  # type: ignore[no-untyped-def]
    monkeypatch.setenv("MINARI_DATASETS_PATH", str(tmp_path))
    for bad in ("no-namespace-v0", "quadgym/no-version", "quadgym/track-v", "a/b/c-v0"):
        with pytest.raises(ConfigError, match="namespace/name-vN"):
            quadgym.collect_demonstrations("quadgym/Hover-v0", 10, dataset_id=bad)
    with pytest.raises(ConfigError, match="no episode"):
        quadgym.collect_demonstrations("quadgym/Hover-v0", 10, dataset_id="quadgym/short-v0", dataset_metadata=METADATA)
    with pytest.raises(ConfigError, match="dataset_metadata"):
        quadgym.collect_demonstrations("quadgym/Hover-v0", 10, dataset_id="quadgym/x-v0", dataset_metadata={"bad": 1})
    with pytest.raises(ConfigError, match="num_envs"):
        quadgym.collect_demonstrations("quadgym/Hover-v0", 10, dataset_id="quadgym/x-v0", num_envs=0)
