"""The fleet's replanner in flight: which drones a change touches, repair, push, park, and the check of the result.

The names below are the package's surface (what the rest of the project takes from it); each is imported from
its module on first use, so that importing one module of the package does not load the others.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from planner.lazy import lazy_surface

if TYPE_CHECKING:
    from planner.replan.changes import Change as Change
    from planner.replan.changes import ClosureChange as ClosureChange
    from planner.replan.changes import GoalChange as GoalChange
    from planner.replan.changes import ReplanAll as ReplanAll
    from planner.replan.changes import ReplanResult as ReplanResult
    from planner.replan.changes import StateChange as StateChange
    from planner.replan.changes import TrafficChange as TrafficChange
    from planner.replan.changes import WindChange as WindChange
    from planner.replan.replanner import FleetReplanner as FleetReplanner

_SURFACE = {
    "Change": "planner.replan.changes",
    "ClosureChange": "planner.replan.changes",
    "FleetReplanner": "planner.replan.replanner",
    "GoalChange": "planner.replan.changes",
    "ReplanAll": "planner.replan.changes",
    "ReplanResult": "planner.replan.changes",
    "StateChange": "planner.replan.changes",
    "TrafficChange": "planner.replan.changes",
    "WindChange": "planner.replan.changes",
}


__getattr__ = lazy_surface(_SURFACE, __name__)


__all__ = [
    "Change",
    "ClosureChange",
    "FleetReplanner",
    "GoalChange",
    "ReplanAll",
    "ReplanResult",
    "StateChange",
    "TrafficChange",
    "WindChange",
]
