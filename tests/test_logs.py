"""MCAP logs: the benchmark's file, crash safety under SIGKILL, and bad paths."""

from __future__ import annotations

import signal
import subprocess

import numpy as np
import pytest
import quadgym
from quadgym.logs import read_mcap, read_mcap_metadata


def test_benchmark_mcap_has_every_episode_and_foxglove_schemas(paper_run) -> None:  # type: ignore[no-untyped-def]
    root, stderr = paper_run
    out = root / "runs" / "paper"
    mcap = out / "paper.mcap"
    assert "recorded 12 episodes" in stderr and "Foxglove" in stderr
    data = read_mcap(mcap)
    assert set(data) == {"/tf", "/scene", "/quadgym/state"}
    assert set(data["/tf"]["schema"]) == {"foxglove.FrameTransform"}
    assert set(data["/scene"]["schema"]) == {"foxglove.SceneUpdate"}
    state = data["/quadgym/state"]
    assert len(state["e_z"]) == 12 * 6000, "12 episodes of 60 s at 100 Hz"
    assert np.all(np.diff(state["log_time"]) > 0)
    assert sorted(set(state["episode"].astype(int))) == list(range(12))
    meta = read_mcap_metadata(mcap)
    assert [name for name, _ in meta] == [f"episode-{i}" for i in range(12)]
    assert {m["scenario"] for _, m in meta} == {"paper-a", "paper-b"}
    assert all(m["crate_version"] == quadgym.__version__ for _, m in meta)
    assert (out / "results.csv").is_file()


@pytest.mark.parametrize("kill_after", [1, 3, 5])
def test_episodes_flushed_before_a_sigkill_read_back_whole(binaries, tmp_path, kill_after) -> None:  # type: ignore[no-untyped-def]
    path = tmp_path / "killed.mcap"
    proc = subprocess.Popen([binaries["record"], str(path)], stdout=subprocess.PIPE, text=True)
    assert proc.stdout is not None
    flushed = 0
    for line in proc.stdout:
        if line.startswith("flushed"):
            flushed += 1
            if flushed == kill_after:
                break
    proc.send_signal(signal.SIGKILL)
    proc.wait()
    proc.stdout.close()
    data = read_mcap(path)["/quadgym/state"]
    episodes, counts = np.unique(data["episode"].astype(int), return_counts=True)
    # `flushed i` is printed after episode i's end returned: each of them is in the file, whole (2 s at 100 Hz =
    # 200 records); the one being written at the kill may be cut.
    whole = [int(e) for e, c in zip(episodes, counts, strict=True) if c == 200]
    assert whole[:flushed] == list(range(flushed)), f"{flushed} flushed, whole in the file: {whole}"
    assert all(c <= 200 for c in counts)
    assert len(read_mcap_metadata(path)) >= flushed


def test_an_unwritable_path_is_a_clear_error_and_keeps_the_results(binaries, tmp_path) -> None:  # type: ignore[no-untyped-def]
    bad = "/proc/quadgym-cannot-write/run.mcap"
    done = subprocess.run(
        [
            binaries["bench"],
            "--scenario",
            "hover",
            "--controller",
            "pid",
            "--out",
            str(tmp_path),
            "--mcap",
            bad,
            "--no-plots",
        ],
        capture_output=True,
        text=True,
    )
    assert done.returncode != 0 and "quadgym-cannot-write" in done.stderr
    assert (tmp_path / "results.csv").is_file(), "the results written before the log file stay"


def test_read_mcap_of_a_missing_file_is_a_config_error(tmp_path) -> None:  # type: ignore[no-untyped-def]
    with pytest.raises(quadgym.ConfigError, match="no MCAP file"):
        read_mcap(tmp_path / "missing.mcap")
