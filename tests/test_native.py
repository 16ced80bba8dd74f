"""The native learner (``quadgym.train.native``, PPO in Rust): a tiny run's outputs, determinism and the prefix
property the time-to-fly bench relies on, that it learns, the callback's contract, and clear errors for bad
input. No torch is needed."""

from __future__ import annotations

import numpy as np
import pytest
from quadgym.errors import ConfigError
from quadgym.train.native import DEFAULTS, NativePolicy, NativeTrained, train_ppo

TINY = {"rollout_steps": 8, "hidden": (16, 16)}
UPDATE = 16 * 8  # env steps per update of a tiny run on 16 envs


def probe(policy: NativePolicy | NativeTrained) -> np.ndarray:
    """The mean actions on a fixed batch of observations."""
    rng = np.random.default_rng(0)
    return policy.predict(rng.normal(size=(5, policy_size(policy))).astype(np.float32))[0]


def policy_size(policy: NativePolicy | NativeTrained) -> int:
    core = policy.policy.core if isinstance(policy, NativeTrained) else policy.core
    return core.observation_size


def test_defaults_come_from_rust_and_match_the_fast_backend() -> None:
    from dataclasses import asdict

    from quadgym.train.fast import FastPPO

    fast = asdict(FastPPO())
    hidden = fast.pop("hidden")
    assert DEFAULTS["hidden"] == hidden
    assert {k: DEFAULTS[k] for k in fast} == pytest.approx(fast)


def test_a_tiny_run_gives_a_policy_a_curve_and_timings() -> None:
    t = train_ppo("quadgym/Hover-v0", 3 * UPDATE, n_envs=16, seed=1, progress=False, **TINY)
    assert t.steps_done == 3 * UPDATE
    assert 0 < t.env_secs < t.wall_secs and 0 < t.update_secs < t.wall_secs
    single = t.predict(np.zeros(policy_size(t), dtype=np.float32))[0]
    assert single.shape == (4,) and single.dtype == np.float32
    batch = probe(t)
    assert batch.shape == (5, 4) and np.all(np.abs(batch) <= 1.0)
    for timesteps, ret, length, secs, success in t.curve:
        assert 0 < timesteps <= t.steps_done and length >= 1 and secs > 0 and np.isfinite(ret)
        assert success in (True, False)


def test_same_seed_same_policy_and_a_prefix_is_a_shorter_run() -> None:
    seen: list[tuple[int, float, NativePolicy]] = []
    long = train_ppo("quadgym/Hover-v0", 3 * UPDATE, 16, 2, progress=False, on_update=lambda *a: seen.append(a), **TINY)
    short = train_ppo("quadgym/Hover-v0", 2 * UPDATE, 16, 2, progress=False, **TINY)
    assert [(done, isinstance(p, NativePolicy)) for done, _, p in seen] == [(UPDATE, True), (2 * UPDATE, True)]
    assert all(secs > 0 for _, secs, _ in seen)
    np.testing.assert_array_equal(probe(seen[1][2]), probe(short))
    again = train_ppo("quadgym/Hover-v0", 3 * UPDATE, 16, 2, progress=False, **TINY)
    np.testing.assert_array_equal(probe(again), probe(long))
    assert [c[:3] for c in again.curve] == [c[:3] for c in long.curve]
    other = train_ppo("quadgym/Hover-v0", 3 * UPDATE, 16, 3, progress=False, **TINY)
    assert not np.array_equal(probe(other), probe(long))


def test_it_learns_to_hover() -> None:
    # 2·10⁵ steps (about a second): the drones stay up far longer in the last episodes than in the first ones
    # (80 against 134 control steps here; Hover-v0's episodes end when the drone crashes or leaves).
    t = train_ppo("quadgym/Hover-v0", 200_000, seed=0, progress=False)
    lengths = np.array([c[2] for c in t.curve])
    first, last = lengths[:100].mean(), lengths[-100:].mean()
    assert last > 1.3 * first, (first, last)


def test_what_the_callback_raises_stops_the_run_and_is_raised() -> None:
    class StopError(Exception):
        pass

    calls: list[int] = []

    def stop(done: int, secs: float, policy: NativePolicy) -> None:
        calls.append(done)
        raise StopError("enough")

    with pytest.raises(StopError, match="enough"):
        train_ppo("quadgym/Hover-v0", 10 * UPDATE, 16, 0, progress=False, on_update=stop, **TINY)
    assert calls == [UPDATE]


def test_the_progress_bar_reaches_the_end(capsys: pytest.CaptureFixture[str]) -> None:
    train_ppo("quadgym/Hover-v0", 3 * UPDATE, 16, 0, progress=True, **TINY)
    err = capsys.readouterr().err
    assert "Hover-v0" in err and "100%" in err


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        ({"epochs": 0}, "`epochs` = 0"),
        ({"gamma": 1.5}, "`gamma` = 1.5"),
        ({"hidden": (64, 0)}, "`hidden`"),
        ({"hidden": "wide"}, "invalid hidden='wide'"),
        ({"epochs": True}, "invalid epochs=True"),
        ({"learning_rate": "fast"}, "invalid learning_rate='fast'"),
        ({"learning_rte": 1e-3}, 'unknown PPO setting "learning_rte"; allowed: rollout_steps'),
        ({"n_envs": 0}, "invalid n_envs=0"),
        ({"steps": 0}, "invalid steps=0"),
        ({"seed": -1}, "invalid seed=-1"),
        ({"threads": 0}, "invalid threads=0"),
    ],
)
def test_bad_input_is_a_config_error_naming_it(kwargs: dict[str, object], message: str) -> None:
    args: dict[str, object] = {"steps": UPDATE, "n_envs": 16, "seed": 0, "progress": False, **kwargs}
    with pytest.raises(ConfigError, match=message.replace("(", r"\(").replace(")", r"\)")):
        train_ppo("quadgym/Hover-v0", **args)  # type: ignore[arg-type]


def test_unknown_ids_options_and_observations_are_config_errors() -> None:
    with pytest.raises(ConfigError, match="unknown env id 'quadgym/Swap-v0'"):
        train_ppo("quadgym/Swap-v0", UPDATE, 16, progress=False)
    with pytest.raises(ConfigError, match="max_tilt"):
        train_ppo("quadgym/Hover-v0", UPDATE, 16, env_kwargs={"max_tilt_degrees": 3}, progress=False)
    t = train_ppo("quadgym/Hover-v0", UPDATE, 16, progress=False, **TINY)
    with pytest.raises(ConfigError, match=r"observations must have shape \(rows, \d+\), got \[2, 3\]"):
        t.predict(np.zeros((2, 3), dtype=np.float32))
    with pytest.raises(ConfigError, match=r"observations must have shape \(rows, \d+\), got \[2, 3, \d+\]"):
        t.predict(np.zeros((2, 3, policy_size(t)), dtype=np.float32))
    with pytest.raises(ConfigError, match="deterministic must be True"):
        t.predict(np.zeros(policy_size(t), dtype=np.float32), deterministic=False)


def test_the_time_to_fly_bench_stops_at_the_first_evaluation_that_meets_the_milestone() -> None:
    import sys
    from pathlib import Path

    sys.path.insert(0, str(Path(__file__).parent / "bench"))
    try:
        import time_to_fly
    finally:
        sys.path.pop(0)
    scores = iter([3, 9, 10])
    tried = time_to_fly.native_milestone(
        "quadgym/Hover-v0", {}, 10 * UPDATE, 16, 2 * UPDATE, 0, lambda policy: next(scores), 9, TINY
    )
    # Evaluated after updates 2 and 4; the second meets the milestone (9 of 10) and ends the run.
    assert [(r["budget_steps"], r["passed"]) for r in tried] == [(2 * UPDATE, 3), (4 * UPDATE, 9)]
    assert 0 < tried[0]["train_secs"] < tried[1]["train_secs"]


def test_a_saved_run_is_a_fast_backend_checkpoint_that_loads_evaluates_and_exports(tmp_path) -> None:  # type: ignore[no-untyped-def]
    pytest.importorskip("skrl", reason="reading fast-backend checkpoints needs quadgym[fast]")
    ort = pytest.importorskip("onnxruntime")
    from quadgym import export
    from quadgym.train.fast import load_policy

    kwargs = {"action_mode": "thrust_accel"}
    t = train_ppo("quadgym/Track-v0", 4 * UPDATE, 16, 0, kwargs, progress=False, **TINY)
    path = t.save(tmp_path / "models" / "native.pt")
    assert path.stat().st_size > 0 and not list(path.parent.glob("*.partial"))
    rng = np.random.default_rng(1)
    obs = rng.normal(scale=2.0, size=(500, policy_size(t))).astype(np.float32)
    native = t.predict(obs)[0]
    assert np.mean(np.abs(native) < 1.0) > 0.1  # not only the clip bounds are compared
    np.testing.assert_allclose(load_policy(path).predict(obs)[0], native, atol=2e-5)
    written = export.export(path, tmp_path / "out")
    session = ort.InferenceSession(str(written["onnx"]), providers=["CPUExecutionProvider"])
    (onnx,) = session.run(None, {"observation": obs})
    np.testing.assert_allclose(onnx, native, atol=2e-5)


def test_saving_where_nothing_can_be_written_is_a_recording_error(tmp_path) -> None:  # type: ignore[no-untyped-def]
    pytest.importorskip("torch")
    from quadgym.errors import RecordingError

    t = train_ppo("quadgym/Hover-v0", UPDATE, 16, 0, progress=False, **TINY)
    blocker = tmp_path / "file"
    blocker.write_text("kept")
    with pytest.raises(RecordingError, match="cannot write the checkpoint"):
        t.save(blocker / "native.pt")
    assert blocker.read_text() == "kept"


def test_a_signal_stops_a_run_without_a_callback() -> None:
    import signal
    import subprocess
    import sys
    import time

    # In a fresh interpreter, with Python's own SIGINT handler (a process started in the background by a
    # non-interactive shell inherits SIGINT ignored, and so would the test): SIGINT arrives while Rust trains
    # with the GIL released, and the run ends with a KeyboardInterrupt at its next update.
    script = (
        "import signal\n"
        "signal.signal(signal.SIGINT, signal.default_int_handler)\n"
        "from quadgym.train.native import train_ppo\n"
        "print('training', flush=True)\n"
        "train_ppo('quadgym/Hover-v0', 20_000_000, 16, 0, progress=False, rollout_steps=8, hidden=(16, 16))\n"
        "print('finished', flush=True)\n"
    )
    with subprocess.Popen(
        [sys.executable, "-c", script], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True
    ) as proc:
        try:
            assert proc.stdout is not None and proc.stdout.readline() == "training\n"
            time.sleep(0.5)
            start = time.perf_counter()
            proc.send_signal(signal.SIGINT)
            out, err = proc.communicate(timeout=60)
        finally:
            if proc.poll() is None:
                proc.kill()
                proc.communicate()
    assert proc.returncode != 0 and "finished" not in out
    assert err.strip().splitlines()[-1].startswith("KeyboardInterrupt"), err[-2000:]
    assert time.perf_counter() - start < 5.0


def test_the_comparison_refuses_checkpoints_during_a_native_run_in_one_line(tmp_path, capsys) -> None:  # type: ignore[no-untyped-def]
    from quadgym.train import compare

    argv = ["--backend", "native", "--checkpoint-every", "1000", "--out", str(tmp_path), "--no-paper", "--no-plots"]
    assert compare.main(argv) == 2
    lines = capsys.readouterr().err.strip().splitlines()
    assert len(lines) == 1 and "Traceback" not in lines[0], lines
    assert "--checkpoint-every and --eval-every are not for the native backend" in lines[0]
    assert compare.main(["--backend", "native", "--env", "robust", "--out", str(tmp_path)]) == 2
    assert "--env robust trains with" in capsys.readouterr().err
