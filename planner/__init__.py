"""The world model and the search: pure, no I/O, no MAVLink, no Textual.

The heavier parts (the search, the fleet planner, the mission loader) are imported on first use, so that
``import planner`` stays cheap for the emulator's physics and for ``groundctl check``.
"""

from __future__ import annotations

from planner.lazy import lazy_surface
from planner.search.reservations import Reservations
from planner.world.cost import Outcome, Transition, burn, outcome, transition
from planner.world.errors import InfeasiblePlan, MissionError, NoPathError, PlannerError
from planner.world.grid import Closure, Frame, FuelParams, World, empty_world
from planner.world.route import Infeasible, Route, RouteQuery, RouteResult, RouteStep
from planner.world.types import MOVES, WAIT, Action, Cell, Move, Wind
from planner.world.wind import WindEpoch, WindSchedule

_LAZY = {
    "plan_route": "planner.search.astar",
    "validate_route": "planner.search.validate",
    "validate_fleet": "planner.search.validate",
    "load_mission": "planner.missionfile.loader",
    "parse_mission": "planner.missionfile.loader",
    "plan_document": "planner.plandoc.document",
    "write_plan_document": "planner.plandoc.document",
    "read_plan_document": "planner.plandoc.document",
    "DroneTask": "planner.fleet.coordination",
    "FleetPlan": "planner.fleet.coordination",
    "plan_fleet": "planner.fleet.coordination",
    "FleetReplanner": "planner.replan.replanner",
    "ReplanResult": "planner.replan.replanner",
    "WindChange": "planner.replan.replanner",
    "ClosureChange": "planner.replan.replanner",
    "TrafficChange": "planner.replan.replanner",
    "GoalChange": "planner.replan.replanner",
    "StateChange": "planner.replan.replanner",
    "ReplanAll": "planner.replan.replanner",
    "plan_mission_fleet": "planner.plandoc.fleet_io",
    "compute_metrics": "planner.fleet.metrics",
    "format_table1": "planner.fleet.metrics",
}


__getattr__ = lazy_surface(_LAZY, __name__)


__all__ = [
    "MOVES", "WAIT", "Action", "Cell", "Closure", "Frame", "FuelParams", "Infeasible", "InfeasiblePlan",
    "MissionError", "Move", "NoPathError", "Outcome", "PlannerError", "Reservations", "Route", "RouteQuery",
    "RouteResult", "RouteStep", "Transition", "Wind", "WindEpoch", "WindSchedule", "World", "burn",
    "empty_world", "outcome", "transition", *_LAZY,
]
