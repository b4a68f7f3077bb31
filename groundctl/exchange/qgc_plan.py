"""A QGroundControl ``.plan`` file (JSON, fileType Plan, mission version 2) for one drone's mission."""

from __future__ import annotations

from typing import Any

from groundctl.exchange.route_mission import RouteMission

MAV_AUTOPILOT_ARDUPILOTMEGA = 3
MAV_TYPE_QUADROTOR = 2
ALTITUDE_MODE_RELATIVE = 1
"""QGC's AltitudeMode for items in frame GLOBAL_RELATIVE_ALT (3): metres above home."""


def _frame_plain(frame: int) -> int:
    # QGC stores the plain frame; the _INT frames (5, 6, 11) are the same datum on the wire.
    return {5: 0, 6: 3, 11: 10}.get(frame, frame)


def qgc_plan(mission: RouteMission, *, cruise_speed_m_s: float = 10.0) -> dict[str, Any]:
    """The .plan document of one mission (QGC's plannedHomePosition holds item 0, the items the rest)."""
    items = []
    for n, item in enumerate(mission.items[1:], start=1):
        lat, lon = item.x / 1e7, item.y / 1e7
        items.append({
            "AMSLAltAboveTerrain": None,
            "Altitude": item.z,
            "AltitudeMode": ALTITUDE_MODE_RELATIVE,
            "autoContinue": bool(item.autocontinue),
            "command": item.command,
            "doJumpId": n,
            "frame": _frame_plain(item.frame),
            "params": [item.param1, item.param2, item.param3, item.param4, lat, lon, item.z],
            "type": "SimpleItem",
        })
    lat, lon, alt = mission.home
    return {
        "fileType": "Plan",
        "groundStation": "groundctl",
        "version": 1,
        "mission": {
            "cruiseSpeed": cruise_speed_m_s,
            "firmwareType": MAV_AUTOPILOT_ARDUPILOTMEGA,
            "globalPlanAltitudeMode": ALTITUDE_MODE_RELATIVE,
            "hoverSpeed": cruise_speed_m_s,
            "items": items,
            "plannedHomePosition": [lat, lon, alt],
            "vehicleType": MAV_TYPE_QUADROTOR,
            "version": 2,
        },
        "geoFence": {"circles": [], "polygons": [], "version": 2},
        "rallyPoints": {"points": [], "version": 2},
    }
