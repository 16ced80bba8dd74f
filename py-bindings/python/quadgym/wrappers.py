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

__all__ = ["RecordEpisode"]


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
        ConfigError: ``env`` is not a quadgym env, no target is given, or a value has the wrong type or range
            (checked in Rust, each error naming its keyword).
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
        request = {
            "mcap": mcap,
            "rrd": rrd,
            "spawn": spawn,
            "connect": connect,
            "foxglove_ws": foxglove_ws,
            "rate_hz": rate_hz,
            "label": label,
        }
        base._internal.attach_recorder(request, run_id="quadgym-env")
        self.paths = [Path(p) for p in (mcap, rrd) if p is not None]

    def close(self) -> None:
        """Writes the open episode, completes the files, and closes the env."""
        try:
            self._base._internal.detach_recorder()
        finally:
            super().close()
