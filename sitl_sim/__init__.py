"""The vehicle emulator: the true world, N ArduCopter-like MAVLink vehicles on UDP, and the referee."""

from __future__ import annotations

import os

# pymavlink picks its wire version from the environment when first imported (see FIELD-NOTES); the
# emulator also imports the v20 dialect explicitly, so this only keeps mavutil users in-process consistent.
os.environ.setdefault("MAVLINK20", "1")

__all__: list[str] = []
