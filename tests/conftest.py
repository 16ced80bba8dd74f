"""Shared fixtures of the end-to-end suite."""

from __future__ import annotations

import contextlib
import dataclasses
import os
import pathlib
import signal
import socket
import subprocess
import time
from collections.abc import Callable, Iterator

# Ray on loopback only: on Linux Ray replaces 127.0.0.1 by the machine's routable address unless its "cluster
# mode" is off (read when ray is first imported, so it is set before any test imports it).
os.environ.setdefault("RAY_ENABLE_WINDOWS_OR_OSX_CLUSTER", "0")

import gymnasium as gym
import pytest
import quadgym

ROOT = pathlib.Path(__file__).parents[1]
ALL_IDS = quadgym.ENV_IDS
MODES = ("thrust_accel", "residual", "gains")


@pytest.fixture(scope="session", autouse=True)
def _temporary_files_stay_in_the_session(tmp_path_factory):  # type: ignore[no-untyped-def]
    """Libraries' temporary files (stable-baselines3's default logger folders ``SB3-<date>``, for one) go into the
    session's temporary directory, which pytest cleans, not into the machine's ``/tmp``."""
    import tempfile

    before = tempfile.tempdir
    tempfile.tempdir = str(tmp_path_factory.mktemp("tempfile"))
    yield
    tempfile.tempdir = before


@pytest.fixture
def hover() -> gym.Env:
    return gym.make("quadgym/Hover-v0")


@pytest.fixture(scope="session")
def binaries() -> dict[str, pathlib.Path]:
    """The release `quadgym-bench` and the `record_until_killed` example, built once."""
    subprocess.run(
        [
            "cargo",
            "build",
            "--release",
            "--locked",
            "-q",
            "-p",
            "quadgym-baselines",
            "--bin",
            "quadgym-bench",
            "--example",
            "record_until_killed",
        ],
        cwd=ROOT,
        check=True,
    )
    target = pathlib.Path(os.environ.get("CARGO_TARGET_DIR", ROOT / "target"))
    return {
        "bench": target / "release" / "quadgym-bench",
        "record": target / "release" / "examples" / "record_until_killed",
    }


@pytest.fixture(scope="session")
def paper_run(binaries, tmp_path_factory) -> tuple[pathlib.Path, str]:  # type: ignore[no-untyped-def]
    """A folder holding `runs/paper/` as the README's main command (`make paper`) leaves it, minus the plots."""
    root = tmp_path_factory.mktemp("paper")
    out = root / "runs" / "paper"
    args = [
        "--scenario",
        "paper-a",
        "--scenario",
        "paper-b",
        "--gain-spread",
        "0.02",
        "--gain-spread",
        "0.2",
        "--mass",
        "1.5",
        "--mass",
        "1.0",
        "--mass",
        "2.0",
        "--out",
        str(out),
        "--mcap",
        str(out / "paper.mcap"),
        "--rrd",
        str(out / "paper.rrd"),
        "--no-plots",
    ]
    done = subprocess.run([binaries["bench"], *args], capture_output=True, text=True, check=True)
    return root, done.stderr


def rerun_executable() -> pathlib.Path:
    """The `rerun` binary of the venv's rerun-sdk, not the Python wrapper script in `bin/`: the wrapper runs the
    binary as a child, so a signal sent to the wrapper never reaches the process that holds the port and the file."""
    import rerun_cli  # shipped by rerun-sdk

    return pathlib.Path(rerun_cli.__file__).with_name("rerun")


def rerun_env(home: pathlib.Path) -> dict[str, str]:
    """An environment in which rerun keeps its config and data (analytics state) under `home`, fresh per test.

    rerun finds them through the XDG base directories; `$HOME` itself stays, because cargo lives there.
    """
    return {
        **os.environ,
        "XDG_CONFIG_HOME": str(home / "config"),
        "XDG_DATA_HOME": str(home / "data"),
        "XDG_CACHE_HOME": str(home / "cache"),
    }


@dataclasses.dataclass
class RerunServer:
    """A headless `rerun --save` gRPC server on loopback, in its own process group."""

    process: subprocess.Popen[bytes]
    saved: pathlib.Path
    url: str
    log: pathlib.Path

    def stop(self) -> None:
        """Stops the server and everything it started, with bounded waits: SIGINT, then SIGTERM, then SIGKILL."""
        for sig, wait_secs in ((signal.SIGINT, 10.0), (signal.SIGTERM, 5.0), (signal.SIGKILL, 5.0)):
            if self.process.poll() is not None:
                break
            try:
                os.killpg(self.process.pid, sig)
            except ProcessLookupError:
                break
            try:
                self.process.wait(timeout=wait_secs)
            except subprocess.TimeoutExpired:
                continue
        # Whatever the server left in its group (it is the group leader) goes too.
        with contextlib.suppress(ProcessLookupError):
            os.killpg(self.process.pid, signal.SIGKILL)
        self.process.wait(timeout=5)

    def group_is_empty(self) -> bool:
        try:
            os.killpg(self.process.pid, 0)
        except ProcessLookupError:
            return True
        return False


@pytest.fixture
def rerun_server(tmp_path: pathlib.Path) -> Iterator[Callable[[], RerunServer]]:
    """Starts headless rerun servers that save what they receive; each is stopped at teardown, pass or fail, and
    the test fails if any process of its group outlives that.

    Every server gets a fresh rerun config and data directory in which analytics are disabled first with
    `rerun analytics disable`, so no server ever runs rerun's first-run analytics path (a notice, a session file
    and, from the second run on, an upload attempt) and every run starts from the same state.
    """
    started: list[RerunServer] = []

    def start() -> RerunServer:
        home = tmp_path / f"rerun-home-{len(started)}"
        env = rerun_env(home)
        rerun = rerun_executable()
        subprocess.run([rerun, "analytics", "disable"], env=env, capture_output=True, check=True, timeout=60)
        with socket.socket() as s:
            s.bind(("127.0.0.1", 0))
            port = s.getsockname()[1]
        saved = tmp_path / f"received-{len(started)}.rrd"
        log = tmp_path / f"rerun-server-{len(started)}.log"
        with log.open("wb") as out:
            process = subprocess.Popen(
                [rerun, "--bind", "127.0.0.1", "--port", str(port), "--save", saved],
                env=env,
                stdout=out,
                stderr=subprocess.STDOUT,
                stdin=subprocess.DEVNULL,
                start_new_session=True,
            )
        server = RerunServer(process, saved, f"rerun+http://127.0.0.1:{port}/proxy", log)
        started.append(server)
        deadline = time.monotonic() + 30
        while time.monotonic() < deadline:
            if process.poll() is not None:
                pytest.fail(f"the rerun server exited with {process.returncode}: {log.read_text()}")
            with socket.socket() as probe:
                if probe.connect_ex(("127.0.0.1", port)) == 0:
                    return server
            time.sleep(0.1)
        pytest.fail(f"the rerun server did not listen on 127.0.0.1:{port} within 30 s: {log.read_text()}")

    yield start
    for server in started:
        server.stop()
    leaked = [server.process.pid for server in started if not server.group_is_empty()]
    assert not leaked, f"rerun server process groups outlived their test: {leaked}"
