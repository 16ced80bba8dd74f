"""Reading the MCAP files quadgym writes (``quadgym-bench --mcap``), with the ``mcap`` package.

>>> data = read_mcap("runs/paper/paper.mcap")            # doctest: +SKIP
>>> data["/quadgym/state"]["e_z"]                         # one numpy array per field    # doctest: +SKIP

The reader is sequential (``mcap.reader.NonSeekingReader``), so it also reads files whose writer was killed:
every complete chunk is returned, and an incomplete tail is ignored.
"""

from __future__ import annotations

import json
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
from mcap.decoder import DecoderFactory
from mcap.exceptions import McapError
from mcap.reader import NonSeekingReader
from mcap.records import Schema

from quadgym.errors import ConfigError

__all__ = ["JsonDecoderFactory", "read_mcap", "read_mcap_metadata"]


class JsonDecoderFactory(DecoderFactory):
    """Decodes ``json`` messages (the ``mcap`` package ships no JSON decoder)."""

    def decoder_for(self, message_encoding: str, schema: Schema | None) -> Callable[[bytes], Any] | None:
        if message_encoding != "json":
            return None
        return lambda data: json.loads(data)


def _flatten(prefix: str, value: Any, out: dict[str, Any]) -> None:
    if isinstance(value, dict):
        for k, v in value.items():
            _flatten(f"{prefix}.{k}" if prefix else k, v, out)
    elif isinstance(value, list):
        out[f"{prefix}.len" if prefix else "len"] = len(value)
    else:
        out[prefix] = value


def _open(path: str | Path) -> Any:
    p = Path(path)
    if not p.is_file():
        raise ConfigError(f"no MCAP file at {str(p)!r}")
    return p.open("rb")


def read_mcap(path: str | Path) -> dict[str, dict[str, np.ndarray]]:
    """Every topic of the file as a dict of numpy arrays: ``log_time`` (ns), ``schema`` and one array per field.

    Nested fields are flattened with dots (``translation.x``); lists become their length (``entities.len``).
    """
    rows: dict[str, list[dict[str, Any]]] = {}
    with _open(path) as fh:
        reader = NonSeekingReader(fh, decoder_factories=[JsonDecoderFactory()])
        try:
            for schema, channel, message, decoded in reader.iter_decoded_messages(log_time_order=False):
                row: dict[str, Any] = {"log_time": message.log_time, "schema": schema.name if schema else ""}
                _flatten("", decoded, row)
                rows.setdefault(channel.topic, []).append(row)
        except (McapError, EOFError, ValueError, OSError):
            # An unfinished file ends in an incomplete record: keep everything before it.
            pass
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
        except (McapError, EOFError, ValueError, OSError):
            pass
    return out
