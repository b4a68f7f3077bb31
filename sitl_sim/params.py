"""A minimal parameter table: a handful of real ArduCopter parameters plus the emulator's SIM_* ones."""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

from sitl_sim.mav import mavlink

REAL32 = mavlink.MAV_PARAM_TYPE_REAL32
INT8 = mavlink.MAV_PARAM_TYPE_INT8
INT16 = mavlink.MAV_PARAM_TYPE_INT16
INT32 = mavlink.MAV_PARAM_TYPE_INT32
MAX_PARAM_VALUE = 1e9
"""PARAM_SET with a value that is not finite or larger than this leaves the parameter as it was (the reply
says so: it carries the unchanged value)."""


@dataclass
class Param:
    """One parameter; ``getter``/``setter`` make it live (SIM_T0 is world-wide, not per vehicle)."""

    name: str
    value: float
    ptype: int
    getter: Callable[[], float] | None = None
    setter: Callable[[float], None] | None = None
    read_only: bool = False

    def get(self) -> float:
        return self.getter() if self.getter is not None else self.value


@dataclass
class ParamTable:
    """Ordered parameters of one vehicle, answering PARAM_REQUEST_LIST / _READ / PARAM_SET."""

    params: list[Param] = field(default_factory=list)

    def __post_init__(self) -> None:
        self._by_name = {p.name: p for p in self.params}

    def add(self, param: Param) -> None:
        self.params.append(param)
        self._by_name[param.name] = param

    def get(self, name: str) -> float | None:
        p = self._by_name.get(name)
        return None if p is None else p.get()

    def value_message(self, param: Param) -> Any:
        index = self.params.index(param)
        return mavlink.MAVLink_param_value_message(
            param.name.encode(), float(param.get()), param.ptype, len(self.params), index
        )

    def handle(self, msg: Any) -> list[Any]:
        """Answer one parameter message with the PARAM_VALUE messages to send."""
        kind = msg.get_type()
        if kind == "PARAM_REQUEST_LIST":
            return [self.value_message(p) for p in self.params]
        if kind == "PARAM_REQUEST_READ":
            index = int(msg.param_index)
            if index >= 0:
                return [self.value_message(self.params[index])] if index < len(self.params) else []
            p = self._by_name.get(_name(msg.param_id))
            return [] if p is None else [self.value_message(p)]
        if kind == "PARAM_SET":
            p = self._by_name.get(_name(msg.param_id))
            if p is None:
                return []  # ArduPilot ignores unknown names (the ground station times out and says so)
            value = float(msg.param_value)
            if not p.read_only and math.isfinite(value) and abs(value) <= MAX_PARAM_VALUE:
                if p.ptype != REAL32:
                    value = float(round(value))
                if p.setter is not None:
                    p.setter(value)
                else:
                    p.value = value
            return [self.value_message(p)]
        return []


def _name(raw: Any) -> str:
    if isinstance(raw, bytes):
        raw = raw.decode("ascii", "replace")
    return str(raw).rstrip("\x00")


def vehicle_params(
    sysid: int,
    capacity_mah: float,
    step_s: float,
    rate: float,
    t0_get: Callable[[], float],
    t0_set: Callable[[float], None],
) -> ParamTable:
    """The parameter table of one vehicle.

    Args:
        sysid: the vehicle's MAVLink system id (SYSID_THISMAV, read-only here).
        capacity_mah: the tank as a battery (1 fuel unit = 100 mAh).
        step_s: mission seconds per step (SIM_STEP_S, read-only).
        rate: emulator steps per wall second (SIM_RATE, read-only).
        t0_get: reads the launch step T0 (-1 when unset).
        t0_set: sets it (world-wide).
    """
    return ParamTable(
        [
            Param("SYSID_THISMAV", sysid, INT16, read_only=True),
            Param("SYSID_MYGCS", 255, INT16),
            Param("FRAME_CLASS", 1, INT8, read_only=True),
            Param("FRAME_TYPE", 1, INT8, read_only=True),
            Param("ARMING_CHECK", 1, INT32),
            Param("DISARM_DELAY", 10, INT8, read_only=True),
            Param("WPNAV_SPEED", 1000, REAL32),
            # ArduCopter's defaults; with --kinematics ardupilot they limit the continuous flight.
            Param("WPNAV_SPEED_UP", 250, REAL32),
            Param("WPNAV_SPEED_DN", 150, REAL32),
            Param("WPNAV_ACCEL", 250, REAL32),
            Param("WPNAV_ACCEL_Z", 100, REAL32),
            Param("PSC_JERK_XY", 5, REAL32),
            Param("RTL_ALT", 1500, INT32),
            # The GCS failsafe (0 off, 1 RTL, 5 LAND; others: LAND) after FS_GCS_TIMEOUT s without a GCS
            # HEARTBEAT, and the guided timeout (s) after which a stale GUIDED target stops: ArduCopter's defaults.
            Param("FS_GCS_ENABLE", 0, INT8),
            Param("FS_GCS_TIMEOUT", 5, REAL32),
            Param("GUID_TIMEOUT", 3, REAL32),
            Param("FENCE_ENABLE", 0, INT8, read_only=True),
            Param("BATT_MONITOR", 4, INT8, read_only=True),
            Param("BATT_CAPACITY", capacity_mah, INT32, read_only=True),
            Param("MIS_RESTART", 1, INT8, read_only=True),
            Param("SIM_STEP_S", step_s, REAL32, read_only=True),
            Param("SIM_RATE", rate, REAL32, read_only=True),
            Param("SIM_T0", -1.0, REAL32, getter=t0_get, setter=t0_set),
        ]
    )
