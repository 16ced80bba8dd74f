"""Fault injection (the README's guarantee 4): log files cut at every record boundary and at random offsets read
back every episode that was flushed before the cut, with the official readers (mcap's ``NonSeekingReader`` behind
``read_mcap``, rerun's ``RrdReader`` behind ``read_rrd``).

The oracle: a recorded episode is flushed when the next ``reset`` (or ``close``) returns, so the file's size at that
moment bounds it; any cut at or beyond that size must hold the episode whole. (SIGKILL, a full disk and a lost
viewer are in ``test_logs.py``, ``test_foxglove.py`` and ``test_recording.py``.)
"""

from __future__ import annotations

import os
import random
import struct
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest
from quadgym.logs import read_mcap
from quadgym.wrappers import RecordEpisode

EPISODES = 4
STEPS = 60
CUTS = int(os.environ.get("QUADGYM_FAULT_CUTS", "150"))
# The knobs of `make fuzz` (the deep run): QUADGYM_FAULT_CUTS, QUADGYM_CORRUPT_TRIALS_MCAP / _RRD,
# QUADGYM_KILL_TRIALS.


def record(tmp_path: Path, kind: str) -> tuple[Path, list[int]]:
    """EPISODES episodes of STEPS control steps into one file; the file's size after each was flushed."""
    path = tmp_path / f"run.{kind}"
    env = RecordEpisode(gym.make("quadgym/Track-v0", max_episode_steps=STEPS), **{kind: str(path)})
    sizes = []
    env.reset(seed=0)
    for k in range(EPISODES):
        for _ in range(STEPS):
            _, _, terminated, truncated, _ = env.step(np.zeros(4, dtype=np.float32))
            if terminated or truncated:
                break
        if k + 1 < EPISODES:
            env.reset()
        else:
            env.close()
        sizes.append(path.stat().st_size)
    return path, sizes


def record_ends(data: bytes, first: int, length_at: int, header: int) -> list[int]:
    """The offsets where each top-level record ends, in a file whose records start at `first` and each have a
    `header`-byte header holding the content's length as u64 LE at `length_at`."""
    ends, i = [], first
    while i + header <= len(data):
        (length,) = struct.unpack_from("<Q", data, i + length_at)
        i += header + length
        ends.append(i)
    return ends


def mcap_record_ends(data: bytes) -> list[int]:
    """MCAP: 8 magic bytes, then records of opcode (u8), length (u64 LE) and content."""
    return record_ends(data, 8, 1, 9)


def rrd_message_ends(data: bytes) -> list[int]:
    """rrd (rerun 0.36's framing): a 12-byte file header, then messages of kind and length (u64 LE each) and
    content."""
    return record_ends(data, 12, 8, 16)


def cuts(size: int, boundaries: list[int]) -> list[int]:
    rng = random.Random(0)
    near = {b + d for b in boundaries for d in (-1, 0, 1)} | set(range(16))  # the file header's bytes too
    return sorted({c for c in near | {rng.randrange(size + 1) for _ in range(CUTS)} if 0 <= c <= size})


def test_an_mcap_file_cut_anywhere_keeps_every_episode_flushed_before_the_cut(tmp_path: Path) -> None:
    path, sizes = record(tmp_path, "mcap")
    data = path.read_bytes()
    full = read_mcap(path)["/quadgym/state"]
    per_episode = {
        int(e): int(c) for e, c in zip(*np.unique(full["episode"].astype(int), return_counts=True), strict=True)
    }
    assert len(per_episode) == EPISODES
    offsets = cuts(len(data), mcap_record_ends(data))
    cut_path = tmp_path / "cut.mcap"
    for c in offsets:
        cut_path.write_bytes(data[:c])
        state = read_mcap(cut_path).get("/quadgym/state", {"episode": np.zeros(0)})
        got = {
            int(e): int(n) for e, n in zip(*np.unique(state["episode"].astype(int), return_counts=True), strict=True)
        }
        for k, flushed_at in enumerate(sizes):
            if c >= flushed_at:
                assert got.get(k) == per_episode[k], (
                    f"cut at {c}: episode {k} (flushed by {flushed_at}) has {got.get(k)}"
                )
        assert all(n <= per_episode[k] for k, n in got.items())
    assert len(offsets) > CUTS // 2
    print(f"figure: MCAP {len(data)} bytes, {len(mcap_record_ends(data))} records, {len(offsets)} distinct cuts")


def test_an_rrd_file_cut_anywhere_keeps_every_episode_flushed_before_the_cut(tmp_path: Path) -> None:
    from quadgym.logs import read_rrd

    path, sizes = record(tmp_path, "rrd")
    data = path.read_bytes()
    full = read_rrd(path)
    assert len(full) == EPISODES
    steps = {rid: len(next(iter(ent.values()))["step"]) for rid, ent in full.items()}
    order = sorted(full, key=lambda rid: list(full).index(rid))
    cut_path = tmp_path / "cut.rrd"
    offsets = cuts(len(data), rrd_message_ends(data))
    for c in offsets:
        cut_path.write_bytes(data[:c])
        try:
            got = read_rrd(cut_path, isolate=False)  # cuts never reach the decoder's abort; in-process is faster
        except Exception as e:
            pytest.fail(f"cut at {c}: read_rrd raised {type(e).__name__}: {e}")
        for k, flushed_at in enumerate(sizes):
            if c >= flushed_at:
                rid = order[k]
                assert rid in got, f"cut at {c}: episode {k} (flushed by {flushed_at}) missing"
                assert len(next(iter(got[rid].values()))["step"]) == steps[rid]
    print(f"figure: rrd {len(data)} bytes, {len(rrd_message_ends(data))} messages, {len(offsets)} distinct cuts")


REGRESSIONS = Path(__file__).parent / "regressions"


def test_an_mcap_writer_killed_inside_a_chunk_leaves_a_readable_file() -> None:
    """The shrunk case of the SIGKILL test: the file's header and the chunk the writer was killed in, whose header
    still holds the writer's placeholder lengths (2^64 - 1); ``mcap``'s reader raised ``OverflowError`` on it.
    The unfinished chunk is the end of the readable file, like any incomplete last record."""
    path = REGRESSIONS / "mcap-killed-mid-chunk-placeholder-lengths.mcap"
    (uncompressed_size,) = struct.unpack_from("<Q", path.read_bytes(), 66 + 9 + 16)
    assert uncompressed_size == 2**64 - 1, "the placeholder is there"
    assert read_mcap(path) == {}


def test_an_rrd_message_that_aborts_rerun_s_decoder_is_a_log_file_error(tmp_path: Path) -> None:
    """The shrunk case of the mutation loop: one message whose damaged arrow length makes rerun's decoder ask
    for 8 PiB, and the failed allocation aborts its process (rerun-sdk's reader took the caller with it)."""
    from quadgym.errors import LogFileError
    from quadgym.logs import read_rrd

    with pytest.raises(LogFileError, match=r"ended its process on it.*memory allocation"):
        read_rrd(REGRESSIONS / "rrd-ipc-length-aborts-the-decoder.rrd")
    # The helper process is replaced: the next read works.
    path, _ = record(tmp_path, "rrd")
    assert len(read_rrd(path)) == EPISODES


def test_an_rrd_message_that_panics_rerun_s_decoder_is_a_log_file_error_in_process() -> None:
    """The other shrunk case: a damaged buffer offset panics inside arrow; the panic is caught even in-process."""
    from quadgym.errors import LogFileError
    from quadgym.logs import read_rrd

    for isolate in (False, True):
        with pytest.raises(LogFileError, match=r"rrd-buffer-offset-panics-the-decoder\.rrd.*panicked"):
            read_rrd(REGRESSIONS / "rrd-buffer-offset-panics-the-decoder.rrd", isolate=isolate)


_RECORDED: dict[str, tuple[bytes, list[int]]] = {}


def recorded(tmp_path_factory: pytest.TempPathFactory, kind: str) -> bytes:
    if kind not in _RECORDED:
        path, sizes = record(tmp_path_factory.mktemp(kind), kind)
        _RECORDED[kind] = (path.read_bytes(), sizes)
    return _RECORDED[kind][0]


@pytest.mark.parametrize("kind", ["mcap", "rrd"])
def test_a_corrupted_log_reads_back_or_raises_a_typed_error(
    kind: str, tmp_path_factory: pytest.TempPathFactory
) -> None:
    """A mutation loop over the recorded file (bytes flipped, spans zeroed or repeated, the end cut): the readers
    return what they can read or raise a typed ``QuadgymError``; never another exception, never a crash."""
    from quadgym.errors import QuadgymError
    from quadgym.logs import read_rrd

    # read_rrd as a user calls it: its default reads in its helper process, which rerun's decoder may abort.
    reader = read_mcap if kind == "mcap" else read_rrd
    data = recorded(tmp_path_factory, kind)
    rng = random.Random(1)
    path = tmp_path_factory.mktemp("corrupt") / f"bad.{kind}"
    trials = int(os.environ.get(f"QUADGYM_CORRUPT_TRIALS_{kind.upper()}", "50"))
    outcomes = {"read": 0, "LogFileError": 0, "of which the reader crashed": 0}
    for trial in range(trials):
        b = bytearray(data)
        for _ in range(rng.randint(1, 4)):
            op, at = rng.randrange(4), rng.randrange(len(b))
            if op == 0:
                b[at] ^= 1 << rng.randrange(8)
            elif op == 1:
                b[at : at + rng.randint(1, 64)] = bytes(min(64, len(b) - at))
            elif op == 2:
                span = b[at : at + rng.randint(1, 256)]
                b[at:at] = span
            else:
                del b[at:]
        path.write_bytes(bytes(b))
        try:
            reader(path)
            outcomes["read"] += 1
        except QuadgymError as e:
            outcomes["LogFileError"] += 1
            outcomes["of which the reader crashed"] += "ended its process" in str(e)
        except Exception as e:
            pytest.fail(f"trial {trial}: {kind} reader raised {type(e).__name__}: {e}")
    print(f"figure: {trials} corrupted {kind} files: {outcomes}")


def test_a_viewer_that_vanishes_mid_episode_loses_no_step_of_the_file(rerun_server, tmp_path: Path) -> None:  # type: ignore[no-untyped-def]
    """The rerun viewer (a headless server) is killed mid-episode: the simulation goes on without an error, and
    the MCAP file written beside the stream keeps every step of every episode."""
    import warnings

    server = rerun_server()
    env = RecordEpisode(
        gym.make("quadgym/Track-v0", max_episode_steps=STEPS), connect=server.url, mcap=str(tmp_path / "side.mcap")
    )
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # a RecordingWarning for the lost viewer is allowed, not required
        env.reset(seed=0)
        for k in range(3 * STEPS):
            _, _, terminated, truncated, _ = env.step(np.zeros(4, dtype=np.float32))
            if k == STEPS + STEPS // 2:
                server.stop()  # mid-episode 1
            if terminated or truncated:
                env.reset()
        env.close()
    state = read_mcap(tmp_path / "side.mcap")["/quadgym/state"]
    episodes, counts = np.unique(state["episode"].astype(int), return_counts=True)
    assert list(episodes[:3]) == [0, 1, 2]
    assert list(counts[:3]) == [STEPS + 1] * 3, counts  # every step plus the reset state


KILL_TRIALS = int(os.environ.get("QUADGYM_KILL_TRIALS", "6"))


def test_sigkill_at_random_times_keeps_every_flushed_episode(binaries, tmp_path: Path) -> None:  # type: ignore[no-untyped-def]
    """KILL_TRIALS recording processes killed after a random delay (not at a flush): every episode the process
    reported flushed before the kill reads back whole."""
    import signal
    import subprocess
    import threading
    import time

    rng = random.Random(7)
    survived = flushed_total = 0
    for trial in range(KILL_TRIALS):
        path = tmp_path / f"kill-{trial}.mcap"
        proc = subprocess.Popen([binaries["record"], str(path)], stdout=subprocess.PIPE, text=True)
        assert proc.stdout is not None
        lines: list[str] = []
        reader = threading.Thread(target=lines.extend, args=(proc.stdout,), daemon=True)
        reader.start()
        time.sleep(rng.uniform(0.005, 0.1))  # the process writes hundreds of 2 s episodes a second
        flushed = sum(line.startswith("flushed") for line in list(lines))
        proc.send_signal(signal.SIGKILL)
        proc.wait()
        reader.join(timeout=10)
        proc.stdout.close()
        data = read_mcap(path).get("/quadgym/state", {"episode": np.zeros(0)})
        episodes, counts = np.unique(data["episode"].astype(int), return_counts=True)
        whole = [int(e) for e, c in zip(episodes, counts, strict=True) if c == 200]
        assert whole[:flushed] == list(range(flushed)), f"trial {trial}: {flushed} flushed, whole: {whole}"
        survived += len(whole)
        flushed_total += flushed
    assert survived >= flushed_total
    print(f"figure: {KILL_TRIALS} kills, {flushed_total} episodes reported flushed, {survived} whole in the files")
