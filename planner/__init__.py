"""The world model and the search: pure, no I/O, no MAVLink, no Textual.

The heavier parts (the search, the fleet planner, the mission loader) are imported on first use, so that
``import planner`` stays cheap for the emulator's physics and for ``groundctl check``.
"""

from __future__ import annotations

from importlib import import_module
from typing import Any

from planner.cost import Outcome, Transition, burn, outcome, transition
from planner.errors import InfeasiblePlan, MissionError, NoPathError, PlannerError
from planner.grid import Closure, Frame, FuelParams, World, empty_world
from planner.reservations import Reservations
from planner.route import Infeasible, Route, RouteQuery, RouteResult, RouteStep
from planner.types import MOVES, WAIT, Action, Cell, Move, Wind
from planner.wind import WindEpoch, WindSchedule

_LAZY = {
    "plan_route": "planner.astar",
    "validate_route": "planner.validate",
    "validate_fleet": "planner.validate",
    "load_mission": "planner.mission",
    "parse_mission": "planner.mission",
    "plan_document": "planner.plan_doc",
    "write_plan_document": "planner.plan_doc",
    "read_plan_document": "planner.plan_doc",
    "DroneTask": "planner.coordination",
    "FleetPlan": "planner.coordination",
    "plan_fleet": "planner.coordination",
    "FleetReplanner": "planner.replan",
    "ReplanResult": "planner.replan",
    "WindChange": "planner.replan",
    "ClosureChange": "planner.replan",
    "TrafficChange": "planner.replan",
    "GoalChange": "planner.replan",
    "StateChange": "planner.replan",
    "ReplanAll": "planner.replan",
    "plan_mission_fleet": "planner.fleet_io",
    "compute_metrics": "planner.metrics",
    "format_table1": "planner.metrics",
}


def __getattr__(name: str) -> Any:
    module = _LAZY.get(name)
    if module is None:
        raise AttributeError(f"module 'planner' has no attribute {name!r}")
    return getattr(import_module(module), name)


__all__ = [
    "MOVES", "WAIT", "Action", "Cell", "Closure", "Frame", "FuelParams", "Infeasible", "InfeasiblePlan",
    "MissionError", "Move", "NoPathError", "Outcome", "PlannerError", "Reservations", "Route", "RouteQuery",
    "RouteResult", "RouteStep", "Transition", "Wind", "WindEpoch", "WindSchedule", "World", "burn",
    "empty_world", "outcome", "transition", *_LAZY,
]
