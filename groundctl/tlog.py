"""One ``.tlog`` for all links: records are an 8-byte big-endian microsecond stamp, then the packet."""

from __future__ import annotations

import struct
import time
from collections.abc import Callable
from pathlib import Path
from typing import BinaryIO

_STAMP = struct.Struct(">Q")


class TlogWriter:
    """Appends MAVLink packets of both directions to one telemetry log, as mavutil's logfile writes them.

    mavlogdump.py and MAVExplorer read the result; the timestamp is wall-clock microseconds since the epoch
    (that is what they expect), taken from ``clock`` so tests can pin it.
    """

    def __init__(self, path: str | Path, clock: Callable[[], float] = time.time) -> None:
        self.path = Path(path)
        self._clock = clock
        self._file: BinaryIO | None = open(self.path, "wb")  # noqa: SIM115 - closed by close()
        self.records = 0
        """Packets written so far."""

    def write(self, packet: bytes) -> None:
        """Record one whole MAVLink packet (no-op once closed)."""
        if self._file is None or not packet:
            return
        self._file.write(_STAMP.pack(int(self._clock() * 1e6)) + packet)
        self.records += 1

    def flush(self) -> None:
        if self._file is not None:
            self._file.flush()

    def close(self) -> None:
        if self._file is not None:
            self._file.close()
            self._file = None

    def __enter__(self) -> TlogWriter:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()
