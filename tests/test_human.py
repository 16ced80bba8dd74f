"""``render_mode="human"``: the episode streamed live to a rerun viewer (a headless server stands in for it), paced
to wall-clock time, and a clear error where no viewer can be spawned."""

from __future__ import annotations

import time
import warnings

import gymnasium as gym
import numpy as np
import pytest
import quadgym  # noqa: F401  (registers the ids)
from quadgym.errors import ConfigError, RecordingError, RecordingWarning
from quadgym.logs import read_rrd

from tests.test_recording import _rows_saved

RECORDING = "quadgym-human/episode-0"


def test_the_steps_reach_the_viewer_while_the_episode_is_still_open(rerun_server) -> None:  # type: ignore[no-untyped-def]
    server = rerun_server()
    env = gym.make("quadgym/Hover-v0", render_mode="human", render_viewer_url=server.url, render_realtime_factor=0.0)
    env.reset(seed=0)
    assert env.render() is None
    for _ in range(40):
        env.step(env.unwrapped.expert_action("af-pd-smc"))
    # The episode has not ended: what the server holds came step by step (the reset state and 40 steps).
    deadline = time.monotonic() + 30
    while _rows_saved(server.saved, RECORDING, "/errors") < 41 and time.monotonic() < deadline:
        time.sleep(0.1)
    assert _rows_saved(server.saved, RECORDING, "/errors") == 41
    env.close()
    server.stop()
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # a stream has no footer; the reader says so
        received = read_rrd(server.saved)
    body = received[RECORDING]["/world/body"]
    assert body["step"].tolist() == list(range(41))


def test_steps_are_held_to_wall_clock_pace_or_run_free(rerun_server) -> None:  # type: ignore[no-untyped-def]
    server = rerun_server()

    def wall_secs(factor: float) -> float:
        env = gym.make(
            "quadgym/Hover-v0", render_mode="human", render_viewer_url=server.url, render_realtime_factor=factor
        )
        env.reset(seed=0)
        start = time.perf_counter()
        for _ in range(25):  # 0.25 s of simulated time at 100 Hz
            env.step(np.zeros(4, dtype=np.float32))
        elapsed = time.perf_counter() - start
        env.close()
        return elapsed

    # A lower bound only: the pacer sleeps until each step is due, so 0.25 simulated seconds take at least
    # 0.25 s at 1x and at least 0.125 s at 2x; unpaced they are not held back at all.
    assert wall_secs(1.0) >= 0.24
    assert wall_secs(2.0) >= 0.12
    assert wall_secs(0.0) < wall_secs(1.0)
    server.stop()


def test_with_no_display_and_no_url_the_env_warns_once_and_runs_without_a_viewer(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    for key in ("DISPLAY", "WAYLAND_DISPLAY", "WAYLAND_SOCKET"):
        monkeypatch.delenv(key, raising=False)
    env = gym.make("quadgym/Hover-v0", render_mode="human")  # building opens nothing
    with pytest.warns(RecordingWarning, match=r"no display.*render_viewer_url") as caught:
        env.reset(seed=0)
        for _ in range(200):  # 2 s of simulated time, not held to wall-clock pace without a viewer
            env.step(np.zeros(4, dtype=np.float32))
        env.reset(seed=1)
    assert len(caught) == 1, [str(w.message) for w in caught]
    assert env.render() is None
    env.close()


@pytest.mark.parametrize(
    ("kwargs", "key"),
    [
        ({"render_mode": "human", "render_realtime_factor": -1.0}, "render_realtime_factor"),
        ({"render_mode": "human", "render_realtime_factor": float("nan")}, "render_realtime_factor"),
        ({"render_mode": "rgb_array", "render_viewer_url": "rerun+http://127.0.0.1:9876/proxy"}, "render_viewer_url"),
        ({"render_mode": "human", "render_viewer_url": " "}, "render_viewer_url"),
    ],
)
def test_bad_human_options_are_config_errors_naming_the_key(kwargs: dict[str, object], key: str) -> None:
    with pytest.raises(ConfigError, match=key):
        gym.make("quadgym/Hover-v0", **kwargs)


def test_a_batch_refuses_human_and_says_what_to_use() -> None:
    with pytest.raises(ConfigError, match=r"rgb_array.*spawn"):
        gym.make_vec("quadgym/Hover-v0", num_envs=2, vectorization_mode="vector_entry_point", render_mode="human")


def test_a_url_where_no_viewer_listens_is_refused_at_once() -> None:
    import socket

    from quadgym.wrappers import RecordEpisode

    with socket.socket() as s:  # a port that was free a moment ago, with nothing listening now
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    url = f"rerun+http://127.0.0.1:{port}/proxy"
    env = gym.make("quadgym/Hover-v0", render_mode="human", render_viewer_url=url)
    with pytest.raises(RecordingError, match=f"no rerun viewer accepts connections at 127.0.0.1:{port}"):
        env.reset(seed=0)
    env.close()
    # The recorder's own connect= refuses it the same way, instead of waiting on every flush.
    with pytest.raises(RecordingError, match="no rerun viewer accepts connections"):
        RecordEpisode(gym.make("quadgym/Hover-v0"), connect=url)
