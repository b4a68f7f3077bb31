"""MAVLink 2 signing keys for `groundctl fly` (from a file or the environment, never the command line), and a
signature check that verifies before it trusts a frame's timestamp.

pymavlink records a frame's timestamp before it checks the signature, so one forged frame with a far-future
timestamp would make every genuine frame of that stream "old"; ``install_safe_check`` fixes the order.
"""

from __future__ import annotations

import hashlib
import os
import struct
from collections.abc import Mapping
from pathlib import Path
from typing import Any

KEY_ENV = "GROUNDCTL_SIGNING_KEY"
"""A fleet-wide key, 64 hex digits."""
KEY_FILE_ENV = "GROUNDCTL_SIGNING_KEY_FILE"
"""A key file (the --signing-key-file format) when the option is not given."""
FLEET_WIDE = "*"
NEW_STREAM_SLACK = 6000 * 1000
"""A new stream may start at most one minute (10 us units) behind our clock (MAVLink signing spec)."""


class SigningKeyError(ValueError):
    """A key or key file that cannot be used (the message is one line, never the key)."""


def parse_key(text: str, where: str) -> bytes:
    try:
        key = bytes.fromhex(text.strip())
    except ValueError:
        raise SigningKeyError(f"{where}: a signing key must be 64 hex digits") from None
    if len(key) != 32:
        raise SigningKeyError(f"{where}: a signing key must be 32 bytes (64 hex digits), got {len(key)}")
    return key


def load_key_file(path: Path) -> dict[str, bytes]:
    """One ``KEY`` line (fleet-wide) or ``ID KEY`` lines (``*`` as ID for every other drone); ``#`` comments.

    Raises:
        SigningKeyError: unreadable or malformed (file:line).
    """
    try:
        text = path.read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as exc:
        raise SigningKeyError(f"{path}: cannot read the signing key file: {exc}") from None
    keys: dict[str, bytes] = {}
    for number, line in enumerate(text.splitlines(), 1):
        words = line.split("#", 1)[0].split()
        if not words:
            continue
        if len(words) > 2:
            raise SigningKeyError(f"{path}:{number}: expected KEY or ID KEY")
        drone, key_text = (FLEET_WIDE, words[0]) if len(words) == 1 else (words[0], words[1])
        if drone in keys:
            raise SigningKeyError(f"{path}:{number}: a second key for {drone!r}")
        keys[drone] = parse_key(key_text, f"{path}:{number}")
    if not keys:
        raise SigningKeyError(f"{path}: no signing key in the file")
    return keys


def resolve_keys(key_file: Path | None, environ: Mapping[str, str] | None = None
                 ) -> tuple[dict[str, bytes], Path | None]:
    """The keys to sign with: the file given, else $GROUNDCTL_SIGNING_KEY_FILE, else $GROUNDCTL_SIGNING_KEY.

    Returns:
        (drone id or ``*`` -> key, the key file used or None); empty keys: no signing.
    """
    env = environ if environ is not None else os.environ
    if key_file is None and env.get(KEY_FILE_ENV):
        key_file = Path(env[KEY_FILE_ENV])
    if key_file is not None:
        return load_key_file(key_file), key_file.resolve()
    if env.get(KEY_ENV):
        return {FLEET_WIDE: parse_key(env[KEY_ENV], KEY_ENV)}, None
    return {}, None


def key_for(keys: Mapping[str, bytes], drone_id: str) -> bytes | None:
    """The drone's own key, else the fleet-wide one, else None (unsigned)."""
    return keys.get(drone_id, keys.get(FLEET_WIDE))


_STAMP = struct.Struct("<IH")


def install_safe_check(mav: Any) -> None:
    """Replace ``mav.check_signature`` by one that verifies the signature before it records the timestamp."""
    streams: dict[tuple[int, int, int], int] = mav.signing.stream_timestamps

    def check_signature(msgbuf: bytearray, src_system: int, src_component: int) -> bool:
        signing = mav.signing
        low, high = _STAMP.unpack(bytes(msgbuf[-12:-6]))
        timestamp = low + (high << 32)
        if hashlib.sha256(signing.secret_key + bytes(msgbuf[:-6])).digest()[:6] != bytes(msgbuf[-6:]):
            return False
        stream = (msgbuf[-13], src_system, src_component)
        last = streams.get(stream)
        if last is not None and timestamp <= last:
            return False
        if last is None and timestamp + NEW_STREAM_SLACK < signing.timestamp:
            return False
        streams[stream] = timestamp
        signing.timestamp = max(signing.timestamp, timestamp)
        return True

    mav.check_signature = check_signature
