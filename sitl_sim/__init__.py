"""The vehicle emulator: the true world, N ArduCopter-like MAVLink vehicles on UDP, and the referee."""

from __future__ import annotations

import os

# pymavlink picks its wire version from the environment when first imported (see FIELD-NOTES); the
# emulator also imports the v20 dialect explicitly, so this only keeps mavutil users in-process consistent.
os.environ.setdefault("MAVLINK20", "1")

from sitl_sim.engine import SimOptions, Simulation  # noqa: E402
from sitl_sim.faults import FaultModel  # noqa: E402
from sitl_sim.referee import Referee, read_summary  # noqa: E402
from sitl_sim.udp import UdpServer  # noqa: E402

__all__ = ["FaultModel", "Referee", "SimOptions", "Simulation", "UdpServer", "read_summary"]
