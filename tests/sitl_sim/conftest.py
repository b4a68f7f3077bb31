"""Shared fixtures for the emulator tests."""

from __future__ import annotations

import sitl_sim  # noqa: F401  (sets MAVLINK20 before anything imports pymavlink.mavutil)
