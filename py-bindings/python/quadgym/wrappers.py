"""Wrappers: :class:`RecordEpisode` streams every episode of a quadgym env to MCAP and/or rerun.

The recording itself runs in Rust (``quadgym-logs``): each step of the wrapped env is captured inside the
Rust ``step`` call, at ``rate_hz`` (default 100 Hz), and the episode is written whole when it terminates, is
truncated, or the env is reset or closed. Files are complete after ``close()``, leaving a ``with`` block
(also on an exception or Ctrl-C), or garbage collection; an episode that was written before a crash stays
readable in the MCAP file.
"""

from __future__ import annotations

import os
from pathlib import Path
from typing import Any

import gymnasium as gym

from quadgym.envs import QuadgymEnv
from quadgym.errors import ConfigError

__all__ = ["RecordEpisode", "rate", "ws_address"]


def rate(value: Any) -> float:
    """``value`` as a float for Rust, or a :class:`ConfigError` naming it; Rust checks that it is a positive,
    finite number of Hz (``quadgym_logs::EnvRecorder::open``)."""
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise ConfigError(f"invalid rate_hz={value!r}; expected a positive number of Hz")
    return float(value)


def ws_address(value: Any) -> str | None:
    """``value`` as the live Foxglove server's ``"host:port"`` (Rust parses it), or a :class:`ConfigError`."""
    if value is None or isinstance(value, str):
        return value
    raise ConfigError(f"invalid foxglove_ws={value!r}; expected a 'host:port' string such as '127.0.0.1:8765'")


class RecordEpisode(gym.Wrapper[Any, Any, Any, Any]):
    """Record the episodes of a quadgym env.

    Args:
        env: a quadgym env (``gymnasium.make("quadgym/Track-v0")``, with any wrappers).
        rrd: rerun file to write (open it with ``rerun FILE.rrd``).
        mcap: MCAP file to write (open it in Foxglove, read it with ``quadgym.logs.read_mcap``).
        spawn: also spawn a rerun viewer and stream to it.
        connect: also stream to a rerun viewer at this gRPC URL.
        foxglove_ws: also serve the MCAP channels live to the Foxglove app on this ``"host:port"``
            (``"127.0.0.1:8765"`` is Foxglove's default; port 0 picks a free one). The steps go out as they are
            taken.
        rate_hz: logging rate (every ``round(1 / (rate · control dt))``-th control step).
        label: the policy's name in the episode metadata.

    Attributes:
        paths: the files being written (MCAP first).

    Raises:
        ConfigError: ``env`` is not a quadgym env, no target is given, or ``rate_hz`` is not a positive number.
        RecordingError: a file cannot be created or a viewer cannot be reached.
    """

    def __init__(
        self,
        env: gym.Env[Any, Any],
        *,
        rrd: str | os.PathLike[str] | None = None,
        mcap: str | os.PathLike[str] | None = None,
        spawn: bool = False,
        connect: str | None = None,
        foxglove_ws: str | None = None,
        rate_hz: float = 100.0,
        label: str = "policy",
    ) -> None:
        super().__init__(env)
        base = env.unwrapped
        if not isinstance(base, QuadgymEnv):
            raise ConfigError(f"RecordEpisode needs a quadgym env, got {type(base).__name__}")
        self._base = base
        self.paths = [Path(p) for p in (mcap, rrd) if p is not None]
        base._internal.attach_recorder(
            mcap=None if mcap is None else os.fspath(mcap),
            rrd=None if rrd is None else os.fspath(rrd),
            spawn=spawn,
            connect=connect,
            foxglove_ws=ws_address(foxglove_ws),
            rate_hz=rate(rate_hz),
            run_id="quadgym-env",
            label=label,
        )

    def close(self) -> None:
        """Writes the open episode, completes the files, and closes the env."""
        try:
            self._base._internal.detach_recorder()
        finally:
            super().close()
