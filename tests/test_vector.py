"""The native VectorEnv and the SB3 adapter: gymnasium's vector contract, agreement with scalar envs,
autoreset semantics, SB3 conformance and a short PPO run."""

from __future__ import annotations

import sys

import gymnasium as gym
import numpy as np
import pytest
import quadgym
from gymnasium.vector import AutoresetMode
from quadgym import ActionError, ConfigError, ResetNeededError

KW = {"episode_secs": 0.3}  # 30 control steps: episodes end inside every test


def actions_for(step: int, n: int, size: int = 4) -> np.ndarray:
    rng = np.random.default_rng(step)
    return rng.uniform(-0.3, 0.3, (n, size)).astype(np.float32)


def test_make_vec_returns_the_native_vector_env_with_batched_spaces() -> None:
    v = gym.make_vec("quadgym/Track-v0", num_envs=5, max_episode_steps=20)
    assert isinstance(v, quadgym.vector.QuadgymVectorEnv)
    assert v.metadata["autoreset_mode"] == AutoresetMode.NEXT_STEP
    assert v.observation_space.shape == (5, *v.single_observation_space.shape)
    assert v.action_space.shape == (5, 4)
    obs, info = v.reset(seed=0)
    assert obs.shape == (5, 28) and obs.dtype == np.float32 and v.observation_space.contains(obs)
    for _k in range(20):
        obs, _rewards, _terminated, truncated, info = v.step(v.action_space.sample())
        assert info["reward_terms"]["alive"].shape == (5,) and info["_reward_terms"].all()
    assert truncated.all(), "max_episode_steps=20 sets the episode length"


@pytest.mark.parametrize("env_id", quadgym.ENV_IDS)
@pytest.mark.parametrize("threads", [1, 2])
def test_env_i_equals_a_scalar_env_seeded_seed_plus_i(env_id: str, threads: int) -> None:
    n, seed = 37, 100
    v = gym.make_vec(env_id, num_envs=n, threads=threads, **KW)
    obs, info = v.reset(seed=seed)
    scalars = [gym.make(env_id, **KW) for _ in (0, 17, 36)]
    scalar_resets = [s.reset(seed=seed + i) for s, i in zip(scalars, (0, 17, 36), strict=True)]
    for (s, s_info), i in zip(scalar_resets, (0, 17, 36), strict=True):
        np.testing.assert_array_equal(obs[i], s)
        # The batched reset info is the scalar env's, with gymnasium's `_key` masks.
        assert info["episode_seed"][i] == s_info["episode_seed"]
        assert info["episode_seed"].dtype == np.uint64
        assert info["plant_mass_kg"][i] == s_info["plant_mass_kg"]
    assert info["_episode_seed"].all() and info["_plant_mass_kg"].all()
    for k in range(25):
        a = actions_for(k, n)
        obs, rewards, terminated, truncated, _ = v.step(a)
        for env, i in zip(scalars, (0, 17, 36), strict=True):
            o, r, te, tr, _ = env.step(a[i])
            np.testing.assert_array_equal(obs[i], o)
            assert (rewards[i], terminated[i], truncated[i]) == (r, te, tr)


def test_the_batch_names_each_termination_as_the_scalar_env_does() -> None:
    # Hard roll commands of different sizes crash the envs at different steps.
    n = 6
    v = gym.make_vec("quadgym/Hover-v0", num_envs=n)
    scalars = [gym.make("quadgym/Hover-v0") for _ in range(n)]
    v.reset(seed=5)
    for i, s in enumerate(scalars):
        s.reset(seed=5 + i)
    roll = np.linspace(0.2, 1.0, n, dtype=np.float32)
    a = np.stack([np.array([-0.5, r, 0.0, 0.0], dtype=np.float32) for r in roll])
    ended = [False] * n  # the scalar copies are followed through their first episode only
    seen: set[str] = set()
    for _k in range(300):
        _, _, terminated, _, info = v.step(a)
        if not terminated.any():
            assert "termination_reason" not in info
        else:
            assert np.array_equal(info["_termination_reason"], terminated)
        for i, s in enumerate(scalars):
            if ended[i]:
                continue
            _, _, te, tr, s_info = s.step(a[i])
            assert terminated[i] == te
            if terminated.any():
                assert info["termination_reason"][i] == (s_info["termination_reason"] if te else "")
            if te:
                seen.add(s_info["termination_reason"])
            ended[i] = te or tr
    assert all(ended) and seen, "the roll commands must crash every env"


def test_results_do_not_depend_on_batch_size_or_threads() -> None:
    def run(n: int, threads: int) -> np.ndarray:
        v = gym.make_vec("quadgym/Track-v0", num_envs=n, threads=threads, **KW)
        assert v.unwrapped.threads == min(threads, -(-n // 16))
        v.reset(seed=3)
        out = []
        for k in range(40):
            # The first 8 envs get the same actions whatever n is.
            out.append(v.step(actions_for(k, 64)[:n])[0][:8].copy())
        return np.array(out)

    reference = run(64, 2)
    np.testing.assert_array_equal(reference, run(64, 1))
    np.testing.assert_array_equal(reference, run(8, 1))
    np.testing.assert_array_equal(reference, run(33, 2))


def test_next_step_autoreset_and_reset_mask() -> None:
    v = gym.make_vec("quadgym/Hover-v0", num_envs=3, **KW)
    v.reset(seed=0)
    for _ in range(30):
        _, rewards, terminated, truncated, _ = v.step(np.zeros((3, 4), dtype=np.float32))
    assert truncated.all()
    _obs, rewards, terminated, truncated, _ = v.step(np.ones((3, 4), dtype=np.float32))
    assert (rewards == 0).all() and not terminated.any() and not truncated.any(), "the step after the end resets"
    # reset_mask resets only the masked envs.
    before = v.step(np.zeros((3, 4), dtype=np.float32))[0]
    after, info = v.reset(seed=5, options={"reset_mask": np.array([False, True, False])})
    np.testing.assert_array_equal(after[0], before[0])
    np.testing.assert_array_equal(after[2], before[2])
    single = gym.make("quadgym/Hover-v0", **KW)
    obs1, info1 = single.reset(seed=6)
    np.testing.assert_array_equal(after[1], obs1)
    assert info["_episode_seed"].tolist() == [False, True, False]
    assert info["episode_seed"][1] == info1["episode_seed"]


def test_the_autoreset_step_carries_the_new_episode_s_reset_info() -> None:
    # Robust-v0 draws the mass and both delays per episode: the autoreset step says what it drew, for the envs it
    # reset only, and the values are what the scalar env seeded the same way reports for that episode.
    kw = {"episode_secs": 0.05}  # 5 control steps
    v = gym.make_vec("quadgym/Robust-v0", num_envs=3, **kw)
    _, first = v.reset(seed=11)
    zeros = np.zeros((3, 4), dtype=np.float32)
    for _ in range(4):
        _, _, terminated, truncated, info = v.step(zeros)
        assert "episode_seed" not in info, "no env was reset on this step"
    _, _, terminated, truncated, info = v.step(zeros)
    done = terminated | truncated
    assert done.all() and "episode_seed" not in info
    _, _, _, _, info = v.step(zeros)  # the autoreset step
    for key in ("episode_seed", "plant_mass_kg", "action_delay_steps", "observation_delay_steps"):
        assert info[f"_{key}"].tolist() == [True, True, True], key
    assert not np.array_equal(info["plant_mass_kg"], first["plant_mass_kg"]), "a new draw"
    single = gym.make("quadgym/Robust-v0", **kw).unwrapped
    single.reset(seed=12)
    for _ in range(5):
        single.step(np.zeros(4, dtype=np.float32))
    _, second = single.reset()  # the scalar env's next episode, from its own generator
    assert info["episode_seed"][1] == second["episode_seed"]
    assert info["plant_mass_kg"][1] == second["plant_mass_kg"]
    assert info["action_delay_steps"][1] == second["action_delay_steps"]
    _, _, _, _, info = v.step(zeros)
    assert "episode_seed" not in info, "only the step that reset carries it"


def test_bad_action_batches_raise_the_scalar_errors() -> None:
    v = gym.make_vec("quadgym/Hover-v0", num_envs=2, **KW)
    with pytest.raises(ResetNeededError):
        v.step(np.zeros((2, 4)))
    v.reset(seed=0)
    with pytest.raises(ActionError, match=r"\(2, 4\)"):
        v.step(np.zeros((2, 3)))
    with pytest.raises(ActionError, match="finite"):
        v.step(np.array([[0, 0, 0, 0], [0, np.nan, 0, 0]], dtype=np.float32))
    with pytest.raises(ActionError, match="dtype"):
        v.step(np.full((2, 4), "x"))
    with pytest.raises(ConfigError, match="reset_mask"):
        v.reset(options={"reset_mask": np.array([True])})
    with pytest.raises(ConfigError, match="threads"):
        gym.make_vec("quadgym/Hover-v0", num_envs=2, threads=0)


def test_thread_count_from_keyword_and_environment(monkeypatch: pytest.MonkeyPatch) -> None:
    assert quadgym.vector.resolve_threads(3) == 3
    # One convention everywhere (env-core's resolve_threads): at most one thread per 16 envs.
    assert quadgym.vector.resolve_threads(8, num_envs=20) == 2
    assert gym.make_vec("quadgym/Hover-v0", num_envs=20, threads=8).unwrapped.threads == 2
    for bad in (0, -1, "two", 1.5, True):
        with pytest.raises(ConfigError, match="threads"):
            quadgym.vector.resolve_threads(bad)
    monkeypatch.setenv("QUADGYM_NUM_THREADS", "1")
    v = gym.make_vec("quadgym/Hover-v0", num_envs=64)
    assert v.unwrapped.threads == 1
    monkeypatch.setenv("QUADGYM_NUM_THREADS", "two")
    with pytest.raises(ConfigError, match="QUADGYM_NUM_THREADS"):
        quadgym.vector.resolve_threads(None)


def test_import_quadgym_does_not_import_torch_skrl_or_ray() -> None:
    import subprocess

    code = (
        "import sys, quadgym, gymnasium as g; g.make_vec('quadgym/Hover-v0', num_envs=2); "
        "print(sorted(m for m in ('torch', 'skrl', 'ray', 'stable_baselines3') if m in sys.modules))"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "[]"
