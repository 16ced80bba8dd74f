"""Reading the files quadgym writes: MCAP (``mcap`` package) and rerun ``.rrd`` (``rerun-sdk``, optional).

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

import json
import struct
import tempfile
import warnings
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
from quadgym.errors import ConfigError, LogFileError

__all__ = ["RRD_ENTITY_PATHS", "JsonDecoderFactory", "read_mcap", "read_mcap_metadata", "read_rrd"]

#: Every entity path the rerun sink writes (static and temporal), as documented in the README.
RRD_ENTITY_PATHS: tuple[str, ...] = tuple(_core.RRD_ENTITY_PATHS)


class JsonDecoderFactory(DecoderFactory):
    """Decodes ``json`` messages (the ``mcap`` package ships no JSON decoder)."""

    def decoder_for(self, message_encoding: str, schema: Schema | None) -> Callable[[bytes], Any] | None:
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
        except (McapError, EOFError, ValueError, OSError, struct.error):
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
        except (McapError, EOFError, ValueError, OSError, struct.error):
            pass
        except Exception as e:  # as in read_mcap
            raise LogFileError(f"{str(path)!r} is damaged: {type(e).__name__}: {e}") from e
    return out


def _column(values: Any) -> np.ndarray:
    """A pyarrow column of per-row lists as (rows, width, ...) when every row has the same shape."""
    rows = values.to_pylist()
    try:
        return np.asarray(rows, dtype=float)
    except (TypeError, ValueError):
        return np.asarray(rows, dtype=object)


def read_rrd(path: str | Path, *, isolate: bool = False) -> dict[str, dict[str, dict[str, np.ndarray]]]:
    """The temporal data of every recording in an ``.rrd`` file (needs ``rerun-sdk==0.36.3``).

    Returns ``{recording id: {entity path: {"step": (n,), "sim_time": (n,) s, "<Archetype:component>": (n, ...)}}}``,
    rows sorted by step. Static data (styles, the scenario text) is left out. A file that ends early (a crash, a
    full disk) gives every recording written before the end; a damaged one raises :class:`LogFileError`.

    ``isolate=True`` reads in a child process: rerun-sdk 0.36.3's reader aborts the whole process on some damaged
    files (found by ``tests/test_faults.py``), which no ``except`` can catch; isolated, that abort becomes a
    ``LogFileError``. Use it for files of unknown origin; it costs a process start.
    """
    p = Path(path)
    if not p.is_file():
        raise ConfigError(f"no .rrd file at {str(p)!r}")
    if isolate:
        return _read_rrd_isolated(p)
    try:
        from rerun.experimental import RrdReader
    except ImportError as e:  # pragma: no cover - depends on the environment
        raise ConfigError("read_rrd needs rerun-sdk: pip install 'rerun-sdk==0.36.3'") from e
    with warnings.catch_warnings():
        # A file cut short (a crash, a full disk) has no footer: rerun falls back to scanning it, which is what
        # `stream()` does anyway; the warning says nothing the caller can act on.
        warnings.filterwarnings("ignore", message="RRD file has no footer")
        try:
            return _read_rrd(RrdReader(p))
        except RuntimeError as e:  # rerun's reader: a damaged block (lz4, protobuf), an early end, not an rrd
            end = _last_whole_rrd_message(p) if "failed to fill whole buffer" in str(e) else None
            if end is None:
                raise LogFileError(f"{str(p)!r} is damaged or not an .rrd file: {e}") from e
        # The file ends inside a message, and rerun's reader gave up while listing its recordings: read the
        # messages before that end (none: nothing was flushed yet).
        if end <= 12:
            return {}
        with tempfile.TemporaryDirectory() as tmp:
            whole = Path(tmp) / p.name
            with p.open("rb") as src:
                whole.write_bytes(src.read(end))
            try:
                return _read_rrd(RrdReader(whole))
            except RuntimeError as e:
                raise LogFileError(f"{str(p)!r} is damaged or not an .rrd file: {e}") from e


def _last_whole_rrd_message(p: Path) -> int | None:
    """The offset just past the last whole message of an rrd file that ends early, or None if it does not read as
    rerun 0.36's framing (a 12-byte file header "RRF2", then messages of a 16-byte header: kind, length as u64 LE,
    and `length` bytes)."""
    data = p.read_bytes()
    if data[:4] != b"RRF2":
        return None
    i = 12
    while i + 16 <= len(data):
        _kind, length = struct.unpack_from("<QQ", data, i)
        if i + 16 + length > len(data):
            break
        i += 16 + length
    return i if i < len(data) else None


def _read_rrd_isolated(p: Path) -> dict[str, dict[str, dict[str, np.ndarray]]]:
    import multiprocessing
    from concurrent.futures import ProcessPoolExecutor
    from concurrent.futures.process import BrokenProcessPool

    methods = multiprocessing.get_all_start_methods()
    context = multiprocessing.get_context("forkserver" if "forkserver" in methods else "spawn")
    with ProcessPoolExecutor(max_workers=1, mp_context=context) as pool:
        try:
            return pool.submit(read_rrd, str(p)).result()
        except BrokenProcessPool as e:
            raise LogFileError(f"{str(p)!r} is damaged: rerun's reader crashed on it") from e


def _read_rrd(reader: Any) -> dict[str, dict[str, dict[str, np.ndarray]]]:
    out: dict[str, dict[str, dict[str, np.ndarray]]] = {}
    for entry in reader.recordings():
        parts: dict[str, list[dict[str, np.ndarray]]] = {}
        for chunk in reader.stream(store=entry):
            if chunk.is_static or chunk.num_rows == 0:
                continue
            batch = chunk.to_record_batch()
            part: dict[str, np.ndarray] = {}
            for name, column in zip(batch.schema.names, batch.columns, strict=True):
                if name == "step":
                    part["step"] = np.asarray(column.to_numpy(zero_copy_only=False), dtype=np.int64)
                elif name == "sim_time":
                    ns = column.cast("int64").to_numpy(zero_copy_only=False)
                    part["sim_time"] = np.asarray(ns, dtype=np.float64) / 1e9
                elif not name.startswith("rerun."):
                    part[name] = _column(column)
            parts.setdefault(chunk.entity_path, []).append(part)
        entities: dict[str, dict[str, np.ndarray]] = {}
        for entity, chunks in parts.items():
            chunks.sort(key=lambda c: int(c["step"][0]) if "step" in c and len(c["step"]) else 0)
            keys = {k for c in chunks for k in c}
            entities[entity] = {k: np.concatenate([c[k] for c in chunks if k in c]) for k in sorted(keys)}
        out[entry.recording_id] = entities
    return out
