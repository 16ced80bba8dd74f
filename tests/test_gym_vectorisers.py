"""gymnasium's own vectorisers (``SyncVectorEnv``, ``AsyncVectorEnv`` with every start method) over every quadgym
id: every info value must fit gymnasium's batching, and env i must still be the scalar env seeded ``seed + i``."""

from __future__ import annotations

import multiprocessing

import gymnasium as gym
import numpy as np
import pytest
import quadgym

START_METHODS = [m for m in ("fork", "spawn", "forkserver") if m in multiprocessing.get_all_start_methods()]
MODES = [("sync", {})] + [("async", {"context": m}) for m in START_METHODS]
MODE_IDS = ["sync"] + [f"async-{m}" for m in START_METHODS]


@pytest.mark.parametrize("env_id", quadgym.ENV_IDS)
@pytest.mark.parametrize(("mode", "vector_kwargs"), MODES, ids=MODE_IDS)
def test_gymnasium_vectorisers_batch_every_info(env_id: str, mode: str, vector_kwargs: dict[str, str]) -> None:
    envs = gym.make_vec(env_id, num_envs=2, vectorization_mode=mode, vector_kwargs=vector_kwargs, episode_secs=0.2)
    try:
        obs, info = envs.reset(seed=3)
        # The episode seed spans [0, 2**64): it is batched as uint64, not squeezed into int64.
        assert info["episode_seed"].dtype == np.uint64 and info["_episode_seed"].all()
        assert info["plant_mass_kg"].dtype == np.float64
        scalar = gym.make(env_id, episode_secs=0.2)
        s_obs, s_info = scalar.reset(seed=4)
        np.testing.assert_array_equal(obs[1], s_obs)
        assert info["episode_seed"][1] == s_info["episode_seed"]
        rng = np.random.default_rng(0)
        done = np.zeros(2, dtype=bool)
        resets = 0
        for _ in range(25):  # past the 20-step episode: NEXT_STEP autoreset, with the reset infos batched too
            actions = rng.uniform(-0.2, 0.2, envs.action_space.shape).astype(np.float32)
            obs, rewards, terminated, truncated, info = envs.step(actions)
            assert np.all(np.isfinite(rewards)) and envs.observation_space.contains(obs)
            stepped = ~done
            np.testing.assert_array_equal(info.get("_reward_terms", np.zeros(2, dtype=bool)), stepped)
            if done.any():
                resets += 1
                np.testing.assert_array_equal(info["_episode_seed"], done)
                assert info["episode_seed"].dtype == np.uint64
            done = terminated | truncated
        assert resets >= 1
    finally:
        envs.close()
