"""Processes and threads (the README's guarantee 6): a native batch created before a fork keeps working in the
child and the parent; separate envs step concurrently from Python threads with the results of a sequential run;
a vector env's pickle either round-trips or raises a typed error; and the thread count of a batch, including
``QUADGYM_NUM_THREADS``, never changes its results (guarantee 5)."""

from __future__ import annotations

import multiprocessing
import os
import pickle
import threading

import gymnasium as gym
import numpy as np
import pytest
import quadgym
from quadgym.errors import InternalError, QuadgymError

KW = {"episode_secs": 1.0}


def actions(k: int, n: int) -> np.ndarray:
    return (0.3 * np.sin(0.1 * k + np.arange(n * 4).reshape(n, 4))).astype(np.float32)


def run_batch(env: gym.vector.VectorEnv, steps: int) -> np.ndarray:
    out = []
    for k in range(steps):
        obs, *_ = env.step(actions(k, env.num_envs))
        out.append(obs)
    return np.stack(out)


def _child(env: gym.vector.VectorEnv, queue: multiprocessing.Queue) -> None:  # type: ignore[type-arg]
    try:
        queue.put(run_batch(env, 30))
    except BaseException as e:
        queue.put(repr(e))


@pytest.mark.skipif("fork" not in multiprocessing.get_all_start_methods(), reason="no fork on this platform")
def test_a_batch_created_before_a_fork_works_in_the_child_and_the_parent() -> None:
    # 40 envs on 2 threads: the batch's worker threads exist before the fork, and only the forking thread survives
    # in the child, so the child must not wait for workers that are not there.
    env = gym.make_vec("quadgym/Track-v0", num_envs=40, threads=2, **KW)
    env.reset(seed=5)
    reference = gym.make_vec("quadgym/Track-v0", num_envs=40, threads=1, **KW)
    reference.reset(seed=5)
    expected = run_batch(reference, 30)
    ctx = multiprocessing.get_context("fork")
    queue = ctx.Queue()
    child = ctx.Process(target=_child, args=(env, queue))
    child.start()
    got = queue.get(timeout=60)
    child.join(timeout=60)
    assert child.exitcode == 0, got
    assert not isinstance(got, str), got
    np.testing.assert_array_equal(got, expected)
    np.testing.assert_array_equal(run_batch(env, 30), expected)  # the parent's copy is untouched by the child
    env.close()


def test_separate_envs_step_concurrently_from_python_threads() -> None:
    ids = ["quadgym/Hover-v0", "quadgym/Track-v0", "quadgym/Robust-v0", "quadgym/Track-v0"]

    def fly(env_id: str, seed: int) -> np.ndarray:
        env = gym.make(env_id, **KW)
        obs, _ = env.reset(seed=seed)
        rows = [obs]
        for k in range(80):
            obs, _, terminated, truncated, _ = env.step(actions(k, 1)[0])
            rows.append(obs)
            if terminated or truncated:
                obs, _ = env.reset()
        return np.stack(rows)

    sequential = [fly(i, s) for s, i in enumerate(ids)]
    results: list[np.ndarray | None] = [None] * len(ids)
    errors: list[BaseException] = []

    def work(j: int) -> None:
        try:
            for _ in range(3):
                results[j] = fly(ids[j], j)
        except BaseException as e:
            errors.append(e)

    threads = [threading.Thread(target=work, args=(j,)) for j in range(len(ids))]
    for t in threads:
        t.start()
    for t in threads:
        t.join(timeout=120)
    assert not errors, errors
    for j, r in enumerate(results):
        np.testing.assert_array_equal(r, sequential[j])


@pytest.mark.parametrize("env_id", quadgym.ENV_IDS)
def test_a_vector_env_pickle_round_trips_or_raises_a_typed_error(env_id: str) -> None:
    env = gym.make_vec(env_id, num_envs=3, **KW)
    env.reset(seed=1)
    try:
        copy = pickle.loads(pickle.dumps(env))
    except Exception as e:
        assert isinstance(e, QuadgymError) and not isinstance(e, InternalError), f"{type(e).__name__}: {e}"
        assert "pickle" in str(e).lower()
        return
    a = env.step(actions(0, 3))[0]
    b = copy.step(actions(0, 3))[0]
    np.testing.assert_array_equal(a, b)


def test_the_sb3_adapter_s_pickle_is_a_typed_error_and_the_adapter_goes_on() -> None:
    """Found by the SB3 state machine (``tests/test_properties.py``): pickling it was a bare ``TypeError``."""
    pytest.importorskip("stable_baselines3")
    from quadgym.errors import NotPicklableError
    from quadgym.sb3 import QuadgymVecEnv

    env = QuadgymVecEnv("quadgym/Track-v0", num_envs=3, seed=1, **KW)
    twin = QuadgymVecEnv("quadgym/Track-v0", num_envs=3, seed=1, **KW)
    env.reset()
    twin.reset()
    with pytest.raises(NotPicklableError, match="QuadgymVecEnv cannot be pickled"):
        pickle.dumps(env)
    np.testing.assert_array_equal(env.step(actions(0, 3))[0], twin.step(actions(0, 3))[0])
    env.close()
    twin.close()


@pytest.mark.parametrize("threads", ["1", "2", "3"])
def test_quadgym_num_threads_never_changes_the_results(monkeypatch: pytest.MonkeyPatch, threads: str) -> None:
    def run() -> np.ndarray:
        env = gym.make_vec("quadgym/Robust-v0", num_envs=48, **KW)
        env.reset(seed=11)
        return run_batch(env, 40)

    monkeypatch.delenv("QUADGYM_NUM_THREADS", raising=False)
    monkeypatch.setenv("QUADGYM_NUM_THREADS", "1")
    one = run()
    monkeypatch.setenv("QUADGYM_NUM_THREADS", threads)
    env = gym.make_vec("quadgym/Robust-v0", num_envs=48, **KW)
    assert env.unwrapped.threads == min(int(threads), 3)
    np.testing.assert_array_equal(run(), one)
    assert os.environ["QUADGYM_NUM_THREADS"] == threads


def _recorded_rrd(path, steps: int, episodes: int = 1):  # type: ignore[no-untyped-def]
    """``episodes`` episodes of ``steps`` zero-action steps recorded into ``path``; the path."""
    from quadgym.wrappers import RecordEpisode

    env = RecordEpisode(gym.make("quadgym/Track-v0", max_episode_steps=steps), rrd=path)
    env.reset(seed=0)
    for k in range(episodes):
        while not any(env.step(np.zeros(4, dtype=np.float32))[2:4]):
            pass
        if k + 1 < episodes:
            env.reset()
    env.close()
    return path


def _read_in_child(path: str, queue: multiprocessing.Queue) -> None:  # type: ignore[type-arg]
    from quadgym.logs import read_rrd

    try:
        queue.put(len(read_rrd(path)))
    except Exception as e:  # reported to the parent, which fails the test with it
        queue.put(f"{type(e).__name__}: {e}")


def test_read_rrd_takes_turns_across_threads_and_a_forked_child_starts_its_own_helper(tmp_path) -> None:  # type: ignore[no-untyped-def]
    """``read_rrd``'s helper process serves one call at a time, from any thread; a forked child must not talk to
    its parent's helper (their pipes would cross), so it starts its own."""
    from quadgym.logs import read_rrd

    path = _recorded_rrd(tmp_path / "t.rrd", steps=20, episodes=3)
    expected = read_rrd(path, isolate=False)
    got: list[object] = []
    threads = [threading.Thread(target=lambda: got.append(read_rrd(path))) for _ in range(4)]
    for t in threads:
        t.start()
    for t in threads:
        t.join(timeout=120)
    assert len(got) == 4
    for contents in got:
        assert isinstance(contents, dict) and list(contents) == list(expected)
        for rid, entities in expected.items():
            np.testing.assert_array_equal(
                contents[rid]["/errors"]["Scalars:scalars"], entities["/errors"]["Scalars:scalars"]
            )
    ctx = multiprocessing.get_context("fork")
    queue = ctx.Queue()
    child = ctx.Process(target=_read_in_child, args=(str(path), queue))
    child.start()
    answer = queue.get(timeout=120)
    child.join(timeout=60)
    assert answer == 3 and child.exitcode == 0, answer
    assert len(read_rrd(path)) == 3, "the parent's helper still answers"


def test_read_rrd_interrupted_mid_answer_starts_a_fresh_helper(tmp_path, monkeypatch: pytest.MonkeyPatch) -> None:  # type: ignore[no-untyped-def]
    """Ctrl-C while the helper answers leaves its pipe out of step; the next call must not read the stale answer."""
    import quadgym._rrd_worker as worker
    from quadgym.logs import read_rrd

    paths = [_recorded_rrd(tmp_path / f"{steps}.rrd", steps) for steps in (10, 30)]
    read_rrd(paths[0])  # the helper is running
    real = worker.read_frame
    calls = []

    def interrupted(stream):  # type: ignore[no-untyped-def]
        if not calls:
            calls.append(1)
            raise KeyboardInterrupt
        return real(stream)

    monkeypatch.setattr(worker, "read_frame", interrupted)
    with pytest.raises(KeyboardInterrupt):
        read_rrd(paths[0])
    monkeypatch.setattr(worker, "read_frame", real)
    (recording,) = read_rrd(paths[1]).values()
    assert len(recording["/errors"]["step"]) == 31, "the answer for this file, not the interrupted one"


def test_read_rrd_reads_a_relative_path_after_the_working_directory_changed(tmp_path, monkeypatch) -> None:  # type: ignore[no-untyped-def]
    """Found by the README's quickstart test: the helper keeps the directory it was started in, so a relative
    path given after a ``chdir`` was looked up there."""
    from quadgym.logs import read_rrd

    (tmp_path / "here").mkdir()
    _recorded_rrd(tmp_path / "here" / "r.rrd", steps=5)
    read_rrd(tmp_path / "here" / "r.rrd")  # the helper is running, started in the old directory
    monkeypatch.chdir(tmp_path / "here")
    assert len(read_rrd("r.rrd")) == 1
