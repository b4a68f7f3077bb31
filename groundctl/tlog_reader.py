"""Read a ``.tlog`` fast: scan the frames, decode with pymavlink only the message types asked for."""

from __future__ import annotations

import struct
from collections.abc import Iterable, Iterator
from dataclasses import dataclass
from pathlib import Path

from pymavlink.dialects.v20 import ardupilotmega as mavlink2

_STAMP = struct.Struct(">Q")
_V2_MAGIC = 0xFD
_V1_MAGIC = 0xFE
_V2_SIGNED = 0x01


@dataclass(frozen=True)
class TlogMessage:
    """One decoded packet with its log stamp (wall-clock seconds since the epoch)."""

    wall_s: float
    message: mavlink2.MAVLink_message


def _message_ids(names: Iterable[str]) -> set[int]:
    ids: set[int] = set()
    for name in names:
        msg_id = getattr(mavlink2, f"MAVLINK_MSG_ID_{name}", None)
        if not isinstance(msg_id, int):
            raise ValueError(f"unknown MAVLink message {name!r}")
        ids.add(msg_id)
    return ids


def read_tlog(path: str | Path, types: Iterable[str]) -> Iterator[TlogMessage]:
    """The packets of the given types, in log order.

    A tlog is records of an 8-byte big-endian microsecond stamp followed by one MAVLink packet (what
    ``groundctl.tlog.TlogWriter`` and mavutil write). Only the frame header is read for the other packets:
    a fleet100 flight holds hundreds of thousands of packets, and decoding them all in pymavlink costs
    about 30 us each, most of them for messages no picture uses. A record that does not parse (a torn
    tail) ends the scan.

    Args:
        path: the ``.tlog`` file.
        types: MAVLink message names, e.g. ``("GLOBAL_POSITION_INT", "BATTERY_STATUS")``.

    Raises:
        ValueError: an unknown message name.
    """
    wanted = _message_ids(types)
    data = Path(path).read_bytes()
    parser = mavlink2.MAVLink(None)
    parser.robust_parsing = True
    pos, end = 0, len(data)
    while pos + 8 + 8 <= end:
        (stamp_us,) = _STAMP.unpack_from(data, pos)
        start = pos + 8
        magic = data[start]
        if magic == _V2_MAGIC:
            length, incompat = data[start + 1], data[start + 2]
            msg_id = data[start + 7] | (data[start + 8] << 8) | (data[start + 9] << 16)
            size = 10 + length + 2 + (13 if incompat & _V2_SIGNED else 0)
        elif magic == _V1_MAGIC:
            length = data[start + 1]
            msg_id = data[start + 5]
            size = 6 + length + 2
        else:
            return
        if start + size > end:
            return
        pos = start + size
        if msg_id not in wanted:
            continue
        try:
            message = parser.decode(bytearray(data[start:pos]))
        except mavlink2.MAVError:
            continue  # a corrupt packet: skip it as mavutil's robust parsing would
        yield TlogMessage(stamp_us / 1e6, message)
