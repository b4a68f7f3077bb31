"""The vehicle emulator: the true world, N ArduCopter-like MAVLink vehicles on UDP, and the referee."""

from __future__ import annotations

from sitl_sim.engine import SimOptions, Simulation
from sitl_sim.faults import FaultModel
from sitl_sim.referee import Referee, read_summary
from sitl_sim.udp import UdpServer

__all__ = ["FaultModel", "Referee", "SimOptions", "Simulation", "UdpServer", "read_summary"]
