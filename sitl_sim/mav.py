"""The MAVLink 2 ardupilotmega dialect and the ArduCopter constants the emulator speaks."""

from __future__ import annotations

from pymavlink.dialects.v20 import ardupilotmega as mavlink

__all__ = [
    "mavlink",
    "COPTER_MODES",
    "STABILIZE",
    "ALT_HOLD",
    "AUTO",
    "GUIDED",
    "LOITER",
    "RTL",
    "LAND",
    "BRAKE",
    "FORCE_ARM_MAGIC",
    "NAV_COMMANDS",
]

STABILIZE = 0
ALT_HOLD = 2
AUTO = 3
GUIDED = 4
LOITER = 5
RTL = 6
LAND = 9
BRAKE = 17

COPTER_MODES: dict[int, str] = {
    STABILIZE: "STABILIZE",
    ALT_HOLD: "ALT_HOLD",
    AUTO: "AUTO",
    GUIDED: "GUIDED",
    LOITER: "LOITER",
    RTL: "RTL",
    LAND: "LAND",
    BRAKE: "BRAKE",
}
"""ArduCopter custom_mode numbers the emulator accepts (others are refused with MAV_RESULT_FAILED)."""

ARMABLE_MODES = frozenset({STABILIZE, ALT_HOLD, GUIDED, LOITER})
"""As in ArduCopter, AUTO, RTL, LAND and BRAKE refuse arming ("Mode not armable") unless forced."""

FORCE_ARM_MAGIC = 21196
"""param2 of MAV_CMD_COMPONENT_ARM_DISARM that skips the checks (ArduPilot's force arm/disarm)."""

NAV_COMMANDS = frozenset(
    {
        mavlink.MAV_CMD_NAV_WAYPOINT,
        mavlink.MAV_CMD_NAV_TAKEOFF,
        mavlink.MAV_CMD_NAV_LAND,
        mavlink.MAV_CMD_NAV_RETURN_TO_LAUNCH,
        mavlink.MAV_CMD_NAV_LOITER_UNLIM,
        mavlink.MAV_CMD_NAV_LOITER_TIME,
    }
)
"""Mission commands that have a position and take flight time; other items are skipped in passing."""
