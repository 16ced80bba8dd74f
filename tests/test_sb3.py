"""The SB3 adapter (``quadgym.sb3.QuadgymVecEnv``): SB3's VecEnv contract, terminal observations and a short PPO
run. Skipped as a module without stable-baselines3; the native VectorEnv tests (``test_vector.py``) never are."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest

from tests.test_vector import KW, actions_for

pytest.importorskip("stable_baselines3", reason="stable-baselines3 (and torch) is not installed in this venv")


def test_sb3_vec_env_conformance_and_terminal_observation() -> None:
    from quadgym.sb3 import QuadgymVecEnv
    from stable_baselines3.common.vec_env import VecEnv

    env = QuadgymVecEnv("quadgym/Hover-v0", num_envs=4, seed=0, **KW)
    assert isinstance(env, VecEnv) and env.num_envs == 4
    obs = env.reset()
    assert obs.shape == (4, 28) and env.reset_infos == [{}, {}, {}, {}]
    # Shadow scalar env 2 to know the true last observation.
    shadow = gym.make("quadgym/Hover-v0", **KW)
    shadow.reset(seed=2)
    for k in range(30):
        a = actions_for(k, 4)
        obs, _rewards, dones, infos = env.step(a)
        s_obs, _, _s_term, _s_trunc, _ = shadow.step(a[2])
        if not dones[2]:
            assert infos[2] == {}
            np.testing.assert_array_equal(obs[2], s_obs)
    assert dones.all()
    np.testing.assert_array_equal(infos[2]["terminal_observation"], s_obs)
    assert infos[2]["TimeLimit.truncated"] is True
    assert env.seed(7) == [7, 8, 9, 10]
    assert env.get_attr("observation_space")[0] == env.observation_space
    env.set_attr("custom", 5, indices=[0, 1])
    assert env.get_attr("custom", [0, 1]) == [5, 5]
    assert env.env_is_wrapped(gym.Wrapper) == [False] * 4
    experts = env.env_method("expert_action", "af-pd-smc", indices=[1, 3])
    assert len(experts) == 2 and experts[0].shape == (4,)
    env.close()


def test_ppo_runs_2048_steps_on_8_envs() -> None:
    from quadgym.sb3 import QuadgymVecEnv
    from stable_baselines3 import PPO

    env = QuadgymVecEnv("quadgym/Track-v0", num_envs=8, seed=0, episode_secs=2.0)
    model = PPO("MlpPolicy", env, n_steps=256, batch_size=256, n_epochs=1, seed=0, device="cpu", verbose=0)
    model.learn(total_timesteps=2048)
    assert model.num_timesteps >= 2048


def test_get_attr_set_attr_and_env_method_act_on_the_real_envs() -> None:
    from quadgym.errors import ConfigError
    from quadgym.sb3 import QuadgymVecEnv

    env = QuadgymVecEnv("quadgym/Hover-v0", num_envs=3, seed=0, **KW)
    env.reset()
    for k in range(10):
        env.step(actions_for(k, 3))
    before = np.stack(env.get_attr("state"))
    # Each env's own state, not a never-stepped template's.
    np.testing.assert_array_equal(before, env.unwrapped._internal.states())
    assert not np.array_equal(before[0], before[1])
    # env_method("reset") resets exactly the chosen env: env 1 restarts, envs 0 and 2 are untouched.
    (obs1,) = env.env_method("reset", indices=[1])
    after = np.stack(env.get_attr("state"))
    np.testing.assert_array_equal(after[[0, 2]], before[[0, 2]])
    assert not np.array_equal(after[1], before[1])
    # Env 1's next episode is the scalar env's second episode after reset(seed=1).
    shadow = gym.make("quadgym/Hover-v0", **KW)
    shadow.reset(seed=1)
    s_obs, _ = shadow.reset()
    np.testing.assert_array_equal(obs1, s_obs)
    # set_attr is per env.
    env.set_attr("label", "a", indices=0)
    assert env.get_attr("label", 0) == ["a"]
    with pytest.raises(AttributeError, match="env 1"):
        env.get_attr("label", 1)
    with pytest.raises(ConfigError, match="allowed: 'reset', 'expert_action'"):
        env.env_method("close")
    with pytest.raises(ConfigError, match="out of range"):
        env.get_attr("state", [3])
    env.close()


@pytest.mark.parametrize("env_id", ["quadgym/Track-v0", "quadgym/PaperArc-v0"])
def test_get_attr_reads_every_public_attribute_of_the_scalar_env(env_id: str) -> None:
    # Each env i of the adapter against a scalar env seeded seed + i that is given the same actions. Track-v0
    # draws its reference and wind per episode; PaperArc-v0's wind steps start at 15 s, so its wind is checked
    # at zero here and through Track-v0's Dryden gusts.
    from quadgym.sb3 import ENV_ATTRIBUTES, SHARED_ATTRIBUTES, QuadgymVecEnv

    seed, n = 40, 3
    env = QuadgymVecEnv(env_id, num_envs=n, seed=seed, episode_secs=1.0)
    scalars = [gym.make(env_id, episode_secs=1.0).unwrapped for _ in range(n)]
    env.reset()
    for i, s in enumerate(scalars):
        s.reset(seed=seed + i)
    public = [name for name in dir(scalars[0]) if not name.startswith("_")]
    data = [name for name in public if not callable(getattr(scalars[0], name))]
    data = [name for name in data if name not in ("unwrapped", "np_random", "np_random_seed")]
    assert sorted(data) == sorted({*ENV_ATTRIBUTES, *SHARED_ATTRIBUTES}), "every data attribute is covered"
    for k in range(12):
        a = actions_for(k, n)
        env.step(a)
        for i, s in enumerate(scalars):
            s.step(a[i])
        for name in ENV_ATTRIBUTES:
            got = env.get_attr(name)
            for i, s in enumerate(scalars):
                np.testing.assert_array_equal(got[i], getattr(s, name), err_msg=f"{name} of env {i} at step {k}")
    assert any(np.any(w != 0) for w in env.get_attr("wind_force")) or env_id != "quadgym/Track-v0"
    got = env.get_attr("reference")
    got[0][:] = np.nan
    assert np.isfinite(env.get_attr("reference")[0]).all(), "a fresh copy each call"
    assert env.get_attr("time", [1]) == [scalars[1].time]
    for name in ("observation_space", "action_space"):
        assert env.get_attr(name)[0] == getattr(scalars[0], name)
    with pytest.raises(AttributeError, match="np_random"):
        env.get_attr("np_random")
    env.close()


def test_get_attr_before_the_first_reset_is_the_scalar_env_s_answer() -> None:
    from quadgym import ResetNeededError
    from quadgym.sb3 import QuadgymVecEnv

    env = QuadgymVecEnv("quadgym/Hover-v0", num_envs=2, seed=0)
    scalar = gym.make("quadgym/Hover-v0").unwrapped
    for name in ("state", "reference"):
        with pytest.raises(ResetNeededError):
            getattr(scalar, name)
        with pytest.raises(ResetNeededError, match=f"env 0 has no {name}"):
            env.get_attr(name)
    assert env.get_attr("time") == [scalar.time, scalar.time]
    np.testing.assert_array_equal(env.get_attr("last_input")[1], scalar.last_input)
    np.testing.assert_array_equal(env.get_attr("wind_force")[0], scalar.wind_force)
    env.close()


def test_ppo_trains_on_robust_v0() -> None:
    # SB3's own checker runs on every registered id, Robust-v0 included (tests/test_envs.py::test_sb3_check_env).
    from quadgym.sb3 import QuadgymVecEnv
    from stable_baselines3 import PPO

    env = QuadgymVecEnv("quadgym/Robust-v0", num_envs=8, seed=0)
    model = PPO("MlpPolicy", env, n_steps=128, batch_size=256, n_epochs=1, seed=0, device="cpu", verbose=0)
    model.learn(total_timesteps=2048)
    assert model.num_timesteps >= 2048
    action, _ = model.predict(env.reset(), deterministic=True)
    assert action.shape == (8, 4) and np.isfinite(action).all()
    env.close()
