"""The helper process of ``quadgym.logs.read_rrd`` (``python -m quadgym._rrd_worker``).

It reads paths from stdin and answers on stdout, each a frame of an 8-byte little-endian length and a pickle:
requests are ``str`` paths, answers ``("ok", contents)`` or ``("error", message)``. It announces itself with the
frame ``"ready"`` once imported. A file that makes rerun's decoder abort ends this process, not the caller.
"""

from __future__ import annotations

import pickle
import struct
import sys
from typing import IO, Any


def read_frame(stream: IO[bytes]) -> Any:
    """One frame, or ``None`` at the end of the stream."""
    header = stream.read(8)
    if len(header) < 8:
        return None
    (length,) = struct.unpack("<Q", header)
    payload = stream.read(length)
    if len(payload) < length:
        return None
    return pickle.loads(payload)


def write_frame(stream: IO[bytes], value: Any) -> None:
    payload = pickle.dumps(value, protocol=pickle.HIGHEST_PROTOCOL)
    stream.write(struct.pack("<Q", len(payload)))
    stream.write(payload)
    stream.flush()


def main() -> None:
    from quadgym.errors import QuadgymError
    from quadgym.logs import _read_rrd_here

    stdin, stdout = sys.stdin.buffer, sys.stdout.buffer
    write_frame(stdout, "ready")
    while (path := read_frame(stdin)) is not None:
        try:
            write_frame(stdout, ("ok", _read_rrd_here(path)))
        except QuadgymError as e:
            write_frame(stdout, ("error", str(e)))


if __name__ == "__main__":
    main()
