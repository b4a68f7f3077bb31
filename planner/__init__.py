"""The world model and the search: pure, no I/O, no MAVLink, no Textual."""

from __future__ import annotations

from planner.cost import Outcome, Transition, burn, outcome, transition
from planner.errors import InfeasiblePlan, MissionError, NoPathError, PlannerError
from planner.grid import Closure, Frame, FuelParams, World, empty_world
from planner.route import Infeasible, Route, RouteQuery, RouteResult, RouteStep
from planner.types import MOVES, WAIT, Action, Cell, Move, Wind
from planner.wind import WindEpoch, WindSchedule

__all__ = [
    "MOVES", "WAIT", "Action", "Cell", "Closure", "Frame", "FuelParams", "Infeasible", "InfeasiblePlan",
    "MissionError", "Move", "NoPathError", "Outcome", "PlannerError", "Route", "RouteQuery", "RouteResult",
    "RouteStep", "Transition", "Wind", "WindEpoch", "WindSchedule", "World", "burn", "empty_world", "outcome",
    "transition",
]
