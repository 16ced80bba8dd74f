"""The exception hierarchy of quadgym. Every error the package raises is a :class:`QuadgymError`."""

from __future__ import annotations

__all__ = [
    "ActionError",
    "ConfigError",
    "InternalError",
    "LogFileError",
    "NotPicklableError",
    "QuadgymError",
    "RecordingError",
    "RecordingWarning",
    "ResetNeededError",
    "SimulationError",
]


class QuadgymError(Exception):
    """Base class of every quadgym error."""


class ConfigError(QuadgymError, ValueError):
    """An unknown or invalid keyword argument or config value; the message names the key and the allowed values."""


class ActionError(QuadgymError, ValueError):
    """An action of the wrong shape or dtype, or with NaN/inf; the message names the expected shape."""


class ResetNeededError(QuadgymError, RuntimeError):
    """``step`` before ``reset``, or after the episode terminated or was truncated."""


class SimulationError(QuadgymError, RuntimeError):
    """The simulation produced a non-finite value where it cannot be reported as a termination."""


class InternalError(QuadgymError):
    """A bug: a Rust panic was caught and turned into this exception (please report it)."""


class RecordingError(QuadgymError, OSError):
    """An output cannot be written: a log file (``.mcap``, ``.rrd``), a rerun viewer, a results file or a plot.
    The message names it.

    Raised when a recorder is attached (unwritable path, no viewer) and when it is closed (the file could not be
    completed). What was written before stays readable.
    """


class NotPicklableError(QuadgymError, TypeError):
    """An object that cannot be pickled (a native vector env: its envs live in one Rust batch); the message says
    what to pickle instead."""


class LogFileError(QuadgymError, ValueError):
    """A log file (``.mcap``, ``.rrd``) is damaged inside: a checksum, a compressed block or a message does not
    decode. The message names the file and what failed. (A file that merely ends early, as after a crash or a full
    disk, is not an error: the readers return every record before the end.)"""


class RecordingWarning(UserWarning):
    """Recording stopped while the simulation went on (full disk, lost viewer); episodes flushed before are kept."""


def positive_int(name: str, value: object) -> int:
    """``value`` if it is a positive integer (not a bool), else a ConfigError naming ``name``."""
    if not isinstance(value, int) or isinstance(value, bool) or value < 1:
        raise ConfigError(f"invalid {name}={value!r}; expected a positive integer")
    return value
