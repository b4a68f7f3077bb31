"""groundctl: the ground station (links, mission client, commands, telemetry, controller, UI)."""

from __future__ import annotations

import os

# pymavlink picks its wire protocol once, from this variable, when it is first imported (FIELD-NOTES):
# without it mavutil speaks MAVLink 1, which cannot carry the extension fields we use (mission_type,
# COMMAND_ACK target) nor signing. The emulator and ArduPilot SITL both speak MAVLink 2. setdefault so a
# user who deliberately sets MAVLINK20=0 keeps their choice. Our own modules also import the v20 dialect
# explicitly, so this only matters for other code (MAVProxy helpers, tests) that goes through mavutil.
os.environ.setdefault("MAVLINK20", "1")
