"""The mission file: the YAML loader, its schema checker with file:line:col errors, the timed events, the Mission model
it builds, the seeded fleet and obstacles.

The names below are the package's surface (what the rest of the project takes from it); each is imported from
its module on first use, so that importing one module of the package does not load the others.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from planner.lazy import lazy_surface

if TYPE_CHECKING:
    from planner.missionfile.fleetgen import seeded_obstacles as seeded_obstacles
    from planner.missionfile.fleetgen import spread_cells as spread_cells
    from planner.missionfile.loader import RATE_RANGE as RATE_RANGE
    from planner.missionfile.loader import load_mission as load_mission
    from planner.missionfile.loader import parse_mission as parse_mission
    from planner.missionfile.model import ArdupilotSpec as ArdupilotSpec
    from planner.missionfile.model import BatteryMap as BatteryMap
    from planner.missionfile.model import DroneSpec as DroneSpec
    from planner.missionfile.model import Event as Event
    from planner.missionfile.model import Mission as Mission
    from planner.missionfile.model import RunOptions as RunOptions
    from planner.missionfile.model import Traffic as Traffic

_SURFACE = {
    "ArdupilotSpec": "planner.missionfile.model",
    "BatteryMap": "planner.missionfile.model",
    "DroneSpec": "planner.missionfile.model",
    "Event": "planner.missionfile.model",
    "Mission": "planner.missionfile.model",
    "RATE_RANGE": "planner.missionfile.loader",
    "RunOptions": "planner.missionfile.model",
    "Traffic": "planner.missionfile.model",
    "load_mission": "planner.missionfile.loader",
    "parse_mission": "planner.missionfile.loader",
    "seeded_obstacles": "planner.missionfile.fleetgen",
    "spread_cells": "planner.missionfile.fleetgen",
}


__getattr__ = lazy_surface(_SURFACE, __name__)


__all__ = [
    "ArdupilotSpec",
    "BatteryMap",
    "DroneSpec",
    "Event",
    "Mission",
    "RATE_RANGE",
    "RunOptions",
    "Traffic",
    "load_mission",
    "parse_mission",
    "seeded_obstacles",
    "spread_cells",
]
