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
    # 400 transitions of whole 30-step episodes: the 4 envs end together, so 4 rounds of 4 episodes (480) are the
    # first count of at least 400.
    assert dataset.total_episodes == written.total_episodes == 16
    assert dataset.total_steps == 16 * 30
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
    for bad in ("quadgym/no-version", "quadgym/track-v", "", "/x-v0", "a//b-v0", 7):
        with pytest.raises(ConfigError, match=r"Minari refuses it .*\(namespace/\)name-vN"):
            quadgym.collect_demonstrations("quadgym/Hover-v0", 10, dataset_id=bad)
    with pytest.raises(ConfigError, match="dataset_metadata"):
        quadgym.collect_demonstrations("quadgym/Hover-v0", 10, dataset_id="quadgym/x-v0", dataset_metadata={"bad": 1})
    with pytest.raises(ConfigError, match="num_envs"):
        quadgym.collect_demonstrations("quadgym/Hover-v0", 10, dataset_id="quadgym/x-v0", num_envs=0)


@pytest.mark.parametrize("dataset_id", ["quadgym/track/af-pd-smc-v0", "quadgym/hover/expert-v0", "plain-v1"])
def test_minari_s_own_ids_are_accepted(dataset_id: str, tmp_path, monkeypatch) -> None:  # type: ignore[no-untyped-def]
    # The README's example id among them: a nested namespace, as Minari's own datasets use.
    monkeypatch.setenv("MINARI_DATASETS_PATH", str(tmp_path))
    written = quadgym.collect_demonstrations(
        "quadgym/Track-v0", 50, dataset_id=dataset_id, num_envs=2, dataset_metadata=METADATA, episode_secs=0.2
    )
    assert minari.load_dataset(dataset_id).total_episodes == written.total_episodes == 4


def test_n_steps_counts_the_transitions_of_whole_episodes(tmp_path, monkeypatch) -> None:  # type: ignore[no-untyped-def]
    # The case: 4000 steps of 5 s episodes on 2 envs. Whole 500-step episodes, at least 4000 of them.
    monkeypatch.setenv("MINARI_DATASETS_PATH", str(tmp_path))
    written = quadgym.collect_demonstrations(
        "quadgym/Hover-v0", 4000, num_envs=2, dataset_id="quadgym/count-v0", dataset_metadata=METADATA, episode_secs=5.0
    )
    assert written.total_steps == 4000 and written.total_episodes == 8
    written = quadgym.collect_demonstrations(
        "quadgym/Hover-v0", 10, num_envs=3, dataset_id="quadgym/few-v0", dataset_metadata=METADATA, episode_secs=0.3
    )
    assert written.total_steps == 90, "n_steps below one episode still writes whole episodes (3 envs end together)"
