"""MAVLink 2 signing for the emulator: keys from a file or the environment, and a signature check that
cannot be poisoned or replayed across vehicles.

pymavlink's own check records a frame's timestamp before it verifies the signature, so one forged frame with
a far-future timestamp would make every later genuine frame of that stream "old". Here the signature is
checked first, and the replay table is shared by every vehicle with the same key: a signed frame captured
on one vehicle's link is old news to all of them.
"""

from __future__ import annotations

import hashlib
import os
import struct
from pathlib import Path
from typing import Any

KEY_ENV = "SITL_SIM_SIGNING_KEY"
"""A fleet-wide key (64 hex digits) in the environment, the alternative to --signing-key-file."""
FLEET_WIDE = "*"
NEW_STREAM_SLACK = 6000 * 1000
"""A new stream may start at most one minute (in 10 us units) behind our clock (the MAVLink signing spec)."""


def parse_key(text: str, where: str) -> bytes:
    """A 32-byte key from 64 hex digits; ValueError naming ``where`` otherwise."""
    try:
        key = bytes.fromhex(text.strip())
    except ValueError:
        raise ValueError(f"{where}: a signing key must be 64 hex digits") from None
    if len(key) != 32:
        raise ValueError(f"{where}: a signing key must be 32 bytes (64 hex digits), got {len(key)}")
    return key


def load_keys(path: Path) -> dict[str, bytes]:
    """Keys from a file: one ``KEY`` line (fleet-wide) or ``ID KEY`` lines (``*`` as ID: the default).

    Blank lines and ``#`` comments are skipped. Raises ValueError (file:line) or OSError.
    """
    keys: dict[str, bytes] = {}
    for number, line in enumerate(path.read_text(encoding="utf-8").splitlines(), 1):
        text = line.split("#", 1)[0].strip()
        if not text:
            continue
        parts = text.split()
        if len(parts) == 1:
            drone, key_text = FLEET_WIDE, parts[0]
        elif len(parts) == 2:
            drone, key_text = parts
        else:
            raise ValueError(f"{path}:{number}: expected KEY or ID KEY")
        if drone in keys:
            raise ValueError(f"{path}:{number}: a second key for {drone!r}")
        keys[drone] = parse_key(key_text, f"{path}:{number}")
    if not keys:
        raise ValueError(f"{path}: no signing key in the file")
    return keys


def env_keys(variable: str = KEY_ENV, environ: dict[str, str] | None = None) -> dict[str, bytes]:
    """The fleet-wide key in environment variable ``variable`` (SITL_SIM_SIGNING_KEY), if set."""
    text = (environ if environ is not None else dict(os.environ)).get(variable, "")
    return {FLEET_WIDE: parse_key(text, variable)} if text else {}


def key_for(keys: dict[str, bytes], drone_id: str) -> bytes | None:
    return keys.get(drone_id, keys.get(FLEET_WIDE))


_STAMP = struct.Struct("<IH")


def install_safe_check(mav: Any, streams: dict[tuple[int, int, int], int]) -> None:
    """Replace ``mav.check_signature`` by one that verifies first and keeps timestamps in ``streams``."""

    def check_signature(msgbuf: bytearray, src_system: int, src_component: int) -> bool:
        signing = mav.signing
        low, high = _STAMP.unpack(bytes(msgbuf[-12:-6]))
        timestamp = low + (high << 32)
        digest = hashlib.sha256(signing.secret_key + bytes(msgbuf[:-6])).digest()[:6]
        if digest != bytes(msgbuf[-6:]):
            return False
        stream = (msgbuf[-13], src_system, src_component)
        last = streams.get(stream)
        if last is not None and timestamp <= last:
            return False  # replayed (here or on another vehicle with this key) or out of order
        if last is None and timestamp + NEW_STREAM_SLACK < signing.timestamp:
            return False
        streams[stream] = timestamp
        signing.timestamp = max(signing.timestamp, timestamp)
        return True

    mav.check_signature = check_signature
