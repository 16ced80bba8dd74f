"""Generative tests of the README's guarantees from Python (promises 1-3): any constructor keyword with a value of
any type, any action array (dtype, shape, NaN, inf, huge, non-contiguous, read-only), any seed and reset options,
and any interleaving of step, reset, close, pickle and expert_action on the scalar env, the native vector env and
the SB3 adapter either works or raises a typed :class:`quadgym.QuadgymError` (never an ``InternalError``, the
caught panic); a rejected call changes nothing (a twin env that never saw it stays equal, bit for bit); a finite
action never gives a non-finite observation or reward.

``QUADGYM_HYPOTHESIS_EXAMPLES`` sets the examples per property (default 200; the state machines run a quarter of
that, each a sequence of up to 30 calls); ``make fuzz`` runs 100 times more. Hypothesis shrinks a failure and
replays it from its database (``.hypothesis/``); a bug found here is kept as an ``@example`` below.
"""

from __future__ import annotations

import os
import pickle
from typing import Any

import gymnasium as gym
import numpy as np
import pytest
from hypothesis import HealthCheck, example, given, settings
from hypothesis import strategies as st
from hypothesis.extra import numpy as hnp
from hypothesis.stateful import RuleBasedStateMachine, initialize, invariant, precondition, rule
from quadgym import _core
from quadgym.envs import ENV_CLASSES
from quadgym.errors import InternalError, QuadgymError

EXAMPLES = int(os.environ.get("QUADGYM_HYPOTHESIS_EXAMPLES", "200"))
SETTINGS = settings(
    max_examples=EXAMPLES, deadline=None, suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large]
)
OPTION_NAMES = sorted(_core.EnvSpec("custom").options())
IDS = ("quadgym/Hover-v0", "quadgym/Track-v0", "quadgym/Robust-v0")
SHORT = {"episode_secs": 0.3}


def typed(e: BaseException) -> bool:
    return isinstance(e, QuadgymError) and not isinstance(e, InternalError)


# Values of every Python type a user might pass, numpy's included.
scalars = st.one_of(
    st.none(),
    st.booleans(),
    st.integers(-(2**70), 2**70),
    st.floats(allow_nan=True, allow_infinity=True),
    st.text(max_size=8),
    st.sampled_from(["paper", "crazyflie", "rigid_body", "rotor_speeds", "dryden", "random", "full", "residual"]),
    st.builds(np.float32, st.floats(width=32)),
    st.builds(np.int64, st.integers(-(2**63), 2**63 - 1)),
    st.just(object()),
    st.just(b"bytes"),
    st.just(1 + 2j),
)
values = st.recursive(
    scalars,
    lambda inner: st.one_of(
        st.lists(inner, max_size=4),
        st.tuples(inner, inner),
        st.dictionaries(
            st.sampled_from([*OPTION_NAMES, "toward", "fraction_range", "mass_kg", "x"]), inner, max_size=3
        ),
        hnp.arrays(np.float64, st.integers(0, 3)),
    ),
    max_leaves=8,
)
kwargs_strategy = st.dictionaries(
    st.sampled_from([*OPTION_NAMES, "max_episode_steps", "scenario", "bogus"]), values, max_size=4
)


@SETTINGS
@given(env_id=st.sampled_from(IDS), kwargs=kwargs_strategy, seed=st.integers(0, 2**64 - 1))
def test_any_constructor_keyword_builds_an_env_or_raises_a_typed_error(
    env_id: str, kwargs: dict[str, Any], seed: int
) -> None:
    # The env class itself: ``gym.make`` handles ``max_episode_steps`` in gymnasium's own TimeLimit (which asserts
    # on a bad value before quadgym sees it); the class is what hands every keyword to Rust.
    try:
        env = ENV_CLASSES[env_id](**kwargs)
    except Exception as e:
        assert typed(e), f"{type(e).__name__}: {e}"
        return
    try:
        obs, _ = env.reset(seed=seed)
        assert np.isfinite(obs).all()
        for _ in range(3):
            obs, reward, terminated, truncated, _ = env.step(np.zeros(env.action_space.shape, dtype=np.float32))
            assert np.isfinite(obs).all() and np.isfinite(reward)
            if terminated or truncated:
                break
    except Exception as e:
        assert typed(e), f"{type(e).__name__}: {e}"
    finally:
        env.close()


dtypes = st.one_of(
    hnp.floating_dtypes(),
    hnp.integer_dtypes(),
    hnp.unsigned_integer_dtypes(),
    hnp.boolean_dtypes(),
    hnp.complex_number_dtypes(),
)
arrays = hnp.arrays(
    dtype=dtypes,
    shape=st.one_of(st.just((4,)), hnp.array_shapes(min_dims=0, max_dims=3, max_side=5)),
)


@st.composite
def actions(draw: st.DrawFn) -> Any:
    kind = draw(st.integers(0, 9))
    if kind < 5:
        a = draw(hnp.arrays(np.float32, (4,), elements=st.floats(-2, 2, width=32)))
    elif kind == 5:
        a = draw(hnp.arrays(np.float64, (4,), elements=st.floats(allow_nan=True, allow_infinity=True)))
    elif kind == 6:
        a = draw(arrays)
    elif kind == 7:
        a = draw(hnp.arrays(np.float64, (8,), elements=st.floats(-1, 1)))[::2]  # non-contiguous
    elif kind == 8:
        a = draw(hnp.arrays(np.float64, (4,), elements=st.floats(-1, 1)))
        a.setflags(write=False)
    else:
        a = draw(st.one_of(st.lists(st.floats(-1, 1), min_size=4, max_size=4), values))
    return a


def valid(a: Any) -> bool:
    try:
        arr = np.asarray(a)
    except Exception:
        return False
    return (
        arr.shape == (4,)
        and arr.dtype.kind in "fiu"  # booleans are rejected on purpose: an action is a number
        and bool(np.isfinite(arr.astype(np.float64)).all())
    )


@SETTINGS
@given(env_id=st.sampled_from(IDS), seed=st.integers(0, 2**64 - 1), seq=st.lists(actions(), min_size=1, max_size=25))
@example(env_id="quadgym/Hover-v0", seed=0, seq=[np.zeros(8)[::2]])  # found: a strided view was a TypeError
@example(env_id="quadgym/Hover-v0", seed=0, seq=[[None, []]])  # found: a ragged list was numpy's ValueError
def test_any_action_steps_or_raises_a_typed_error_and_a_rejection_changes_nothing(
    env_id: str, seed: int, seq: list[Any]
) -> None:
    env, twin = gym.make(env_id, **SHORT).unwrapped, gym.make(env_id, **SHORT).unwrapped
    np.testing.assert_array_equal(env.reset(seed=seed)[0], twin.reset(seed=seed)[0])
    for a in seq:
        try:
            obs, reward, terminated, truncated, _ = env.step(a)
        except Exception as e:
            assert typed(e), f"{type(e).__name__}: {e} for {a!r}"
            assert not valid(a), f"a valid action was rejected: {a!r}: {e}"
            continue
        t_obs, t_reward, *_ = twin.step(np.asarray(a, dtype=np.float64))
        np.testing.assert_array_equal(obs, t_obs)
        assert reward == t_reward
        assert np.isfinite(obs).all() and np.isfinite(reward)
        if terminated or truncated:
            np.testing.assert_array_equal(env.reset()[0], twin.reset()[0])


@SETTINGS
@given(seed=st.one_of(values, st.integers(-(2**70), 2**70)), options=st.one_of(st.none(), values))
@example(seed=np.int64(0), options=None)  # found: gymnasium's seeding rejected a numpy integer untyped
def test_any_seed_and_reset_options_reset_or_raise_a_typed_error(seed: Any, options: Any) -> None:
    env = gym.make("quadgym/Hover-v0").unwrapped
    try:
        obs, _info = env.reset(seed=seed, options=options)
    except Exception as e:
        assert typed(e), f"{type(e).__name__}: {e} for seed={seed!r} options={options!r}"
        # The env is still usable, and a valid reset is the same as in a fresh env.
        np.testing.assert_array_equal(env.reset(seed=3)[0], gym.make("quadgym/Hover-v0").unwrapped.reset(seed=3)[0])
        return
    assert np.isfinite(obs).all()


class ScalarEnvMachine(RuleBasedStateMachine):
    """Interleavings of step, reset, close, pickle and expert_action on a scalar env and its twin, which sees only
    the calls that succeeded."""

    @initialize(env_id=st.sampled_from(IDS), seed=st.integers(0, 2**32))
    def build(self, env_id: str, seed: int) -> None:
        self.env = gym.make(env_id, **SHORT).unwrapped
        self.twin = gym.make(env_id, **SHORT).unwrapped
        np.testing.assert_array_equal(self.env.reset(seed=seed)[0], self.twin.reset(seed=seed)[0])
        self.closed = False

    def call(self, name: str, *args: Any, **kwargs: Any) -> tuple[bool, Any]:
        try:
            return True, getattr(self.env, name)(*args, **kwargs)
        except Exception as e:
            assert typed(e), f"{name}: {type(e).__name__}: {e}"
            return False, e

    @rule(a=actions())
    def step(self, a: Any) -> None:
        ok, out = self.call("step", a)
        if ok:
            t = self.twin.step(np.asarray(a, dtype=np.float64))
            np.testing.assert_array_equal(out[0], t[0])
            assert out[1:4] == t[1:4]
            assert np.isfinite(out[0]).all() and np.isfinite(out[1])

    @rule(seed=st.one_of(st.none(), st.integers(0, 2**32), st.integers(-5, -1), st.text(max_size=2)))
    def reset(self, seed: Any) -> None:
        ok, out = self.call("reset", seed=seed)
        if ok:
            np.testing.assert_array_equal(out[0], self.twin.reset(seed=seed)[0])

    @rule(name=st.sampled_from(["af-pd-smc", "pid", "no-such-expert"]))
    def expert_action(self, name: str) -> None:
        ok, out = self.call("expert_action", name)
        if ok:
            np.testing.assert_array_equal(out, self.twin.expert_action(name))

    @rule()
    def pickle_round_trip(self) -> None:
        self.env = pickle.loads(pickle.dumps(self.env))

    @precondition(lambda self: not self.closed)
    @rule()
    def close(self) -> None:
        self.env.close()
        self.twin.close()
        self.closed = True

    @invariant()
    def same_state(self) -> None:
        if hasattr(self, "env"):
            np.testing.assert_array_equal(self.env.state, self.twin.state)


class VectorEnvMachine(RuleBasedStateMachine):
    """Interleavings of step, masked reset, expert_actions, pickle and close on the native vector env, under valid
    and invalid batches, against a twin (on one thread) that sees only the calls that succeeded."""

    @initialize(seed=st.integers(0, 2**32), threads=st.integers(1, 3))
    def build(self, seed: int, threads: int) -> None:
        self.env = gym.make_vec(
            "quadgym/Track-v0", num_envs=3, vectorization_mode="vector_entry_point", threads=threads, **SHORT
        )
        self.twin = gym.make_vec(
            "quadgym/Track-v0", num_envs=3, vectorization_mode="vector_entry_point", threads=1, **SHORT
        )
        np.testing.assert_array_equal(self.env.reset(seed=seed)[0], self.twin.reset(seed=seed)[0])

    @rule(a=st.one_of(hnp.arrays(np.float32, (3, 4), elements=st.floats(-2, 2, width=32)), actions(), arrays))
    def step(self, a: Any) -> None:
        try:
            out = self.env.step(a)
        except Exception as e:
            assert typed(e), f"{type(e).__name__}: {e}"
            return
        t = self.twin.step(np.asarray(a, dtype=np.float64))
        np.testing.assert_array_equal(out[0], t[0])
        np.testing.assert_array_equal(out[1], t[1])
        assert np.isfinite(out[0]).all() and np.isfinite(out[1]).all()

    @rule(mask=st.one_of(hnp.arrays(np.bool_, (3,)), hnp.arrays(np.bool_, st.integers(0, 5)), st.just("x")))
    def masked_reset(self, mask: Any) -> None:
        try:
            out = self.env.reset(options={"reset_mask": mask})
        except Exception as e:
            assert typed(e), f"{type(e).__name__}: {e}"
            return
        np.testing.assert_array_equal(out[0], self.twin.reset(options={"reset_mask": mask})[0])

    @rule(seed=st.one_of(st.none(), st.integers(0, 2**32)))
    def reset(self, seed: Any) -> None:
        np.testing.assert_array_equal(self.env.reset(seed=seed)[0], self.twin.reset(seed=seed)[0])

    @rule(name=st.sampled_from(["af-pd-smc", "pid", "no-such-expert"]))
    def expert_actions(self, name: str) -> None:
        try:
            out = self.env.unwrapped.expert_actions(name)
        except Exception as e:
            assert typed(e), f"{type(e).__name__}: {e}"
            return
        np.testing.assert_array_equal(out, self.twin.unwrapped.expert_actions(name))

    @rule()
    def pickle_is_refused_by_name(self) -> None:
        from quadgym.errors import NotPicklableError

        with pytest.raises(NotPicklableError):
            pickle.dumps(self.env)

    @rule()
    def close(self) -> None:  # closing twice is harmless; a step after it asks for a reset (typed)
        self.env.close()
        self.twin.close()

    def teardown(self) -> None:
        self.env.close()
        self.twin.close()


class Sb3AdapterMachine(RuleBasedStateMachine):
    """The same interleavings on the SB3 adapter (``QuadgymVecEnv``), through SB3's own calls: ``step``,
    ``reset``, ``env_method("reset", indices=...)``, ``env_method("expert_action", ...)``, pickle and close."""

    @initialize(seed=st.integers(0, 2**32), threads=st.integers(1, 3))
    def build(self, seed: int, threads: int) -> None:
        pytest.importorskip("stable_baselines3")
        from quadgym.sb3 import QuadgymVecEnv

        self.env = QuadgymVecEnv("quadgym/Track-v0", num_envs=3, seed=seed, threads=threads, **SHORT)
        self.twin = QuadgymVecEnv("quadgym/Track-v0", num_envs=3, seed=seed, threads=1, **SHORT)
        np.testing.assert_array_equal(self.env.reset(), self.twin.reset())

    def call(self, f: Any, *args: Any, **kwargs: Any) -> tuple[bool, Any]:
        try:
            return True, f(*args, **kwargs)
        except Exception as e:
            assert typed(e), f"{type(e).__name__}: {e}"
            return False, e

    @rule(a=st.one_of(hnp.arrays(np.float32, (3, 4), elements=st.floats(-2, 2, width=32)), actions(), arrays))
    def step(self, a: Any) -> None:
        ok, out = self.call(self.env.step, a)
        if ok:
            t = self.twin.step(np.asarray(a, dtype=np.float64))
            for got, expected in zip(out[:3], t[:3], strict=True):
                np.testing.assert_array_equal(got, expected)
            assert np.isfinite(out[0]).all() and np.isfinite(out[1]).all()

    @rule()
    def reset(self) -> None:
        np.testing.assert_array_equal(self.env.reset(), self.twin.reset())

    @rule(indices=st.one_of(st.none(), st.integers(0, 2), st.lists(st.integers(0, 2), max_size=3), st.just(7)))
    def reset_some(self, indices: Any) -> None:
        ok, out = self.call(self.env.env_method, "reset", indices=indices)
        if ok:
            for got, expected in zip(out, self.twin.env_method("reset", indices=indices), strict=True):
                np.testing.assert_array_equal(got, expected)

    @rule(name=st.sampled_from(["af-pd-smc", "pid", "no-such-expert"]))
    def expert_action(self, name: str) -> None:
        ok, out = self.call(self.env.env_method, "expert_action", name)
        if ok:
            for got, expected in zip(out, self.twin.env_method("expert_action", name), strict=True):
                np.testing.assert_array_equal(got, expected)

    @rule()
    def pickle_is_refused_by_name(self) -> None:
        from quadgym.errors import NotPicklableError

        with pytest.raises(NotPicklableError):
            pickle.dumps(self.env)

    @rule()
    def close(self) -> None:
        self.env.close()
        self.twin.close()

    def teardown(self) -> None:
        if hasattr(self, "env"):
            self.env.close()
            self.twin.close()


ScalarEnvMachine.TestCase.settings = settings(SETTINGS, max_examples=max(1, EXAMPLES // 4), stateful_step_count=30)
VectorEnvMachine.TestCase.settings = settings(SETTINGS, max_examples=max(1, EXAMPLES // 4), stateful_step_count=30)
Sb3AdapterMachine.TestCase.settings = settings(SETTINGS, max_examples=max(1, EXAMPLES // 4), stateful_step_count=30)
test_scalar_env_call_sequences = ScalarEnvMachine.TestCase
test_vector_env_call_sequences = VectorEnvMachine.TestCase
test_sb3_adapter_call_sequences = Sb3AdapterMachine.TestCase


@SETTINGS
@given(
    seq=st.lists(st.one_of(hnp.arrays(np.float32, (2, 4), elements=st.floats(-2, 2, width=32)), arrays), max_size=10)
)
@example(seq=[np.array(0.0, dtype=np.float16)])  # found: a 0-d array was numpy's reshape ValueError
def test_the_sb3_adapter_steps_or_raises_a_typed_error(seq: list[Any]) -> None:
    pytest.importorskip("stable_baselines3")
    from quadgym.sb3 import QuadgymVecEnv

    env = QuadgymVecEnv("quadgym/Hover-v0", num_envs=2, seed=0, **SHORT)
    env.reset()
    for a in seq:
        try:
            obs, rewards, _dones, _infos = env.step(a)
        except Exception as e:
            assert typed(e), f"{type(e).__name__}: {e}"
            continue
        assert np.isfinite(obs).all() and np.isfinite(rewards).all()
    env.close()
