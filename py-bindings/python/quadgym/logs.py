"""Reading the files quadgym writes: MCAP (the ``mcap`` package) and rerun ``.rrd`` (rerun's decoder, in Rust).

>>> data = read_mcap("runs/paper/paper.mcap")            # doctest: +SKIP
>>> data["/quadgym/state"]["e_z"]                         # one numpy array per field    # doctest: +SKIP
>>> rrd = read_rrd("runs/paper/paper.rrd")               # doctest: +SKIP
>>> rrd["quadgym-bench/episode-0"]["/errors"]["Scalars:scalars"]   # (rows, 3)          # doctest: +SKIP

The MCAP reader is sequential (``mcap.reader.NonSeekingReader``), so it also reads files whose writer was
killed: every complete chunk is returned, and an incomplete tail is ignored. Messages are decoded with the
official decoders: ``mcap-protobuf-support`` for the protobuf channels quadgym writes (with the descriptors the
file carries), and JSON for files from quadgym before its Foxglove SDK sink.
"""

from __future__ import annotations

import atexit
import contextlib
import json
import os
import struct
import subprocess
import sys
import tempfile
import threading
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
from mcap.decoder import DecoderFactory
from mcap.exceptions import McapError
from mcap.reader import NonSeekingReader
from mcap.records import Schema
from mcap_protobuf.decoder import DecoderFactory as ProtobufDecoderFactory

from quadgym import _core
from quadgym.errors import ConfigError, InternalError, LogFileError

__all__ = ["RRD_ENTITY_PATHS", "JsonDecoderFactory", "read_mcap", "read_mcap_metadata", "read_rrd"]

#: Every entity path the rerun sink writes (static and temporal), as documented in the README.
RRD_ENTITY_PATHS: tuple[str, ...] = tuple(_core.RRD_ENTITY_PATHS)


class JsonDecoderFactory(DecoderFactory):
    """Decodes ``json`` messages (the ``mcap`` package ships no JSON decoder)."""

    def decoder_for(self, message_encoding: str, schema: Schema | None) -> Callable[[bytes], Any] | None:
        """The decoder of an MCAP channel with JSON encoding (the ``mcap`` reader's ``DecoderFactory`` API)."""
        if message_encoding != "json":
            return None
        return lambda data: json.loads(data)


def _flatten(prefix: str, value: Any, out: dict[str, Any]) -> None:
    descriptor = getattr(value, "DESCRIPTOR", None)
    if descriptor is not None and hasattr(descriptor, "fields"):
        # A protobuf message: every field, set or at its default (proto3 leaves zeros off the wire).
        for field in descriptor.fields:
            name = f"{prefix}.{field.name}" if prefix else field.name
            v = getattr(value, field.name)
            if _is_repeated(field):
                out[f"{name}.len"] = len(v)
            else:
                _flatten(name, v, out)
    elif isinstance(value, dict):
        for k, v in value.items():
            _flatten(f"{prefix}.{k}" if prefix else k, v, out)
    elif isinstance(value, list):
        out[f"{prefix}.len" if prefix else "len"] = len(value)
    else:
        out[prefix] = value


def _is_repeated(field: Any) -> bool:
    # protobuf >= 5 has `is_repeated`; older releases only the label.
    flag = getattr(field, "is_repeated", None)
    if flag is not None:
        return bool(flag)
    return bool(field.label == field.LABEL_REPEATED)


def _open(path: str | Path) -> Any:
    p = Path(path)
    if not p.is_file():
        raise ConfigError(f"no MCAP file at {str(p)!r}")
    return p.open("rb")


#: What the ``mcap`` reader raises on the incomplete last record of an unfinished file. ``OverflowError``: a
#: writer killed inside a chunk leaves the chunk's header with its placeholder lengths (2^64 - 1), which the
#: reader tries to read (found by the SIGKILL test; ``tests/regressions/mcap-killed-mid-chunk-*.mcap``).
_UNFINISHED = (McapError, EOFError, ValueError, OSError, OverflowError, struct.error)


def read_mcap(path: str | Path) -> dict[str, dict[str, np.ndarray]]:
    """Every topic of the file as a dict of numpy arrays: ``log_time`` (ns), ``schema`` and one array per field.

    Nested fields are flattened with dots (``translation.x``); lists become their length (``entities.len``).
    Integer fields (``episode``, ``step``, ``timestamp.sec``) come back as integer arrays, floats as float64.
    """
    rows: dict[str, list[dict[str, Any]]] = {}
    with _open(path) as fh:
        reader = NonSeekingReader(fh, decoder_factories=[ProtobufDecoderFactory(), JsonDecoderFactory()])
        try:
            for schema, channel, message, decoded in reader.iter_decoded_messages(log_time_order=False):
                row: dict[str, Any] = {"log_time": message.log_time, "schema": schema.name if schema else ""}
                _flatten("", decoded, row)
                rows.setdefault(channel.topic, []).append(row)
        except _UNFINISHED:
            # An unfinished file ends in an incomplete record: keep everything before it.
            pass
        except Exception as e:  # a damaged compressed chunk or message (zstd, lz4, protobuf): no partial answer
            raise LogFileError(f"{str(path)!r} is damaged: {type(e).__name__}: {e}") from e
    out: dict[str, dict[str, np.ndarray]] = {}
    for topic, topic_rows in rows.items():
        keys: dict[str, None] = {}
        for r in topic_rows:
            keys.update(dict.fromkeys(r))
        out[topic] = {k: np.asarray([r.get(k) for r in topic_rows]) for k in keys}
    return out


def read_mcap_metadata(path: str | Path) -> list[tuple[str, dict[str, str]]]:
    """The metadata records, in file order: ``("episode-0", {"seed": ..., "controller": ..., ...})``, ..."""
    out: list[tuple[str, dict[str, str]]] = []
    with _open(path) as fh:
        try:
            for m in NonSeekingReader(fh).iter_metadata():
                out.append((m.name, dict(m.metadata)))
        except _UNFINISHED:
            pass
        except Exception as e:  # as in read_mcap
            raise LogFileError(f"{str(path)!r} is damaged: {type(e).__name__}: {e}") from e
    return out


def read_rrd(path: str | Path, *, isolate: bool = True) -> dict[str, dict[str, dict[str, np.ndarray]]]:
    """The temporal data of every recording in an ``.rrd`` file, in one pass with rerun's own decoder (compiled
    into quadgym: no ``rerun-sdk`` needed).

    Returns ``{recording id: {entity path: {"step": (n,), "sim_time": (n,) s, "<Archetype:component>": ...}}}``,
    recordings in file order, rows ordered by step. A component whose rows share one shape is a float64 array of
    shape ``(n, ...)`` (``"Scalars:scalars"``: ``(n, 3)``; ``"Transform3D:translation"``: ``(n, 1, 3)``); one
    whose rows differ (the trails' ``"LineStrips3D:strips"``) is an object array of nested lists. Static data
    (styles, the scenario text) is left out. A file that ends early (a crash, a full disk) gives every recording
    written before the end; a damaged one raises :class:`LogFileError` naming the file.

    By default the file is read in a helper process (one, kept for later calls): rerun's arrow decoder aborts
    the process on some damaged files (a length field that asks for petabytes; found by
    ``tests/test_faults.py``), which no ``except`` can catch, and isolated that abort becomes a ``LogFileError``.
    ``isolate=False`` reads in this process (no helper, no copy of the result through its pipe), for files you
    trust: a damaged one can then end your process.
    """
    p = Path(path)
    if not p.is_file():
        raise ConfigError(f"no .rrd file at {str(p)!r}")
    if isolate:
        # Absolute: the helper keeps the working directory it was started in.
        return _READER.read(Path(os.path.abspath(p)))
    return _read_rrd_here(str(p))


def _read_rrd_here(path: str) -> dict[str, dict[str, dict[str, np.ndarray]]]:
    out = _core.read_rrd_columns(path)
    for entities in out.values():
        for columns in entities.values():
            for name, value in columns.items():
                if isinstance(value, list):
                    columns[name] = _ragged(value)
    return out


def _ragged(rows: list[Any]) -> np.ndarray:
    """Rows of different shapes as an object array (numpy goes as deep as the rows agree)."""
    try:
        return np.asarray(rows, dtype=object)
    except ValueError:  # rows that agree in depth but not in length at some level numpy cannot split
        out = np.empty(len(rows), dtype=object)
        out[:] = rows
        return out


class _Reader:
    """The helper process of ``read_rrd`` (``quadgym._rrd_worker``, a plain subprocess: nothing of the caller's
    ``__main__`` is imported again), started on first use, kept for later calls, replaced after a crash or in a
    forked child. Calls from several threads take turns."""

    def __init__(self) -> None:
        self._lock = threading.Lock()
        self._proc: subprocess.Popen[bytes] | None = None
        self._stderr: Any = None
        self._pid = 0

    def _start(self) -> subprocess.Popen[bytes]:
        from quadgym._rrd_worker import read_frame

        self._stderr = tempfile.TemporaryFile()  # noqa: SIM115  (kept open with the process; closed in _discard)
        # The child imports this very package, wherever it was imported from here.
        root = str(Path(__file__).resolve().parent.parent)
        path = os.pathsep.join(p for p in (root, os.environ.get("PYTHONPATH", "")) if p)
        proc = subprocess.Popen(
            [sys.executable, "-m", "quadgym._rrd_worker"],
            stdin=subprocess.PIPE,
            stdout=subprocess.PIPE,
            stderr=self._stderr,
            env={**os.environ, "RUST_BACKTRACE": "0", "PYTHONPATH": path},
        )
        assert proc.stdout is not None
        if read_frame(proc.stdout) != "ready":
            why = self._stderr_tail()
            self._discard(proc)
            raise InternalError(f"read_rrd's helper process did not start: {why}")
        self._proc, self._pid = proc, os.getpid()
        return proc

    def _discard(self, proc: subprocess.Popen[bytes]) -> int:
        """Closes the process's pipes and error file and waits for it; its exit code."""
        for stream in (proc.stdin, proc.stdout):
            if stream is not None:
                with contextlib.suppress(OSError):  # a pipe whose reader is gone
                    stream.close()
        code = proc.wait()
        if self._stderr is not None:
            self._stderr.close()
            self._stderr = None
        if self._proc is proc:
            self._proc = None
        return code

    def _stderr_tail(self) -> str:
        if self._stderr is None:
            return ""
        self._stderr.seek(0)
        lines = self._stderr.read().decode(errors="replace").strip().splitlines()
        return lines[0] if lines else "no message"

    def read(self, p: Path) -> dict[str, dict[str, dict[str, np.ndarray]]]:
        from quadgym._rrd_worker import read_frame, write_frame

        with self._lock:
            proc = self._proc if self._proc is not None and self._pid == os.getpid() else self._start()
            assert proc.stdin is not None and proc.stdout is not None
            if self._stderr is not None:  # this call's messages only (the child shares the file's offset)
                self._stderr.seek(0)
                self._stderr.truncate()
            try:
                write_frame(proc.stdin, str(p))
                answer = read_frame(proc.stdout)
            except OSError:  # a broken pipe: the process is gone
                answer = None
            except BaseException:  # interrupted (Ctrl-C) mid-answer: the pipe is out of step, start afresh
                proc.kill()
                self._discard(proc)
                raise
            if answer is None:  # the process died on this file
                why = self._stderr_tail()
                code = self._discard(proc)
                raise LogFileError(
                    f"{str(p)!r} is damaged: rerun's decoder ended its process on it (exit {code}: {why})"
                )
        kind, value = answer
        if kind == "error":
            raise LogFileError(value)
        return value  # type: ignore[no-any-return]

    def close(self) -> None:
        with self._lock:
            if self._proc is not None and self._pid == os.getpid():
                self._discard(self._proc)

    def after_fork_in_child(self) -> None:
        """A forked child starts its own helper: the parent's pipes are not its to use, and the lock may have been
        held by a thread the fork did not copy. The child closes its copies of the parent's pipes (so the parent's
        helper still sees its end when the parent closes them) and keeps the parent's process object referenced:
        collected here, it would warn that a process it does not own is running."""
        if self._proc is not None:
            for stream in (self._proc.stdin, self._proc.stdout, self._stderr):
                if stream is not None:
                    with contextlib.suppress(OSError):
                        stream.close()
            _INHERITED.append(self._proc)
        self._lock, self._proc, self._stderr = threading.Lock(), None, None


_INHERITED: list[object] = []
_READER = _Reader()
atexit.register(_READER.close)
if hasattr(os, "register_at_fork"):
    os.register_at_fork(after_in_child=_READER.after_fork_in_child)
