"""The world model: cells and moves, the grid and its frame, wind, the transition and its fuel burn, a route as data.

The names below are the package's surface (what the rest of the project takes from it); each is imported from
its module on first use, so that importing one module of the package does not load the others.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from planner.lazy import lazy_surface

if TYPE_CHECKING:
    from planner.world.autopilot import HOVER_BURN as HOVER_BURN
    from planner.world.autopilot import MAH_PER_FUEL_UNIT as MAH_PER_FUEL_UNIT
    from planner.world.autopilot import choose_move as choose_move
    from planner.world.autopilot import hold_burn as hold_burn
    from planner.world.cost import BATCH_ACTIONS as BATCH_ACTIONS
    from planner.world.cost import FUEL_DIGITS as FUEL_DIGITS
    from planner.world.cost import Outcome as Outcome
    from planner.world.cost import Transition as Transition
    from planner.world.cost import batch_outcomes_by_action as batch_outcomes_by_action
    from planner.world.cost import batch_outcomes_rows as batch_outcomes_rows
    from planner.world.cost import burn as burn
    from planner.world.cost import fuel_after as fuel_after
    from planner.world.cost import geometry as geometry
    from planner.world.cost import open_mask as open_mask
    from planner.world.cost import outcome as outcome
    from planner.world.cost import outcome_arrays as outcome_arrays
    from planner.world.cost import pad_masks as pad_masks
    from planner.world.cost import transition as transition
    from planner.world.errors import InfeasiblePlan as InfeasiblePlan
    from planner.world.errors import MissionError as MissionError
    from planner.world.errors import NoPathError as NoPathError
    from planner.world.errors import PlannerError as PlannerError
    from planner.world.grid import Closure as Closure
    from planner.world.grid import Frame as Frame
    from planner.world.grid import FuelParams as FuelParams
    from planner.world.grid import World as World
    from planner.world.grid import empty_world as empty_world
    from planner.world.route import Infeasible as Infeasible
    from planner.world.route import Route as Route
    from planner.world.route import RouteQuery as RouteQuery
    from planner.world.route import RouteResult as RouteResult
    from planner.world.route import RouteStep as RouteStep
    from planner.world.types import MOVES as MOVES
    from planner.world.types import WAIT as WAIT
    from planner.world.types import Action as Action
    from planner.world.types import Cell as Cell
    from planner.world.types import Move as Move
    from planner.world.types import Objective as Objective
    from planner.world.types import Wind as Wind
    from planner.world.wind import WindEpoch as WindEpoch
    from planner.world.wind import WindSchedule as WindSchedule
    from planner.world.wind import calm as calm
    from planner.world.wind import field_from_cells as field_from_cells
    from planner.world.wind import seeded_schedule as seeded_schedule
    from planner.world.wind import uniform_field as uniform_field

_SURFACE = {
    "Action": "planner.world.types",
    "BATCH_ACTIONS": "planner.world.cost",
    "Cell": "planner.world.types",
    "Closure": "planner.world.grid",
    "FUEL_DIGITS": "planner.world.cost",
    "Frame": "planner.world.grid",
    "FuelParams": "planner.world.grid",
    "HOVER_BURN": "planner.world.autopilot",
    "Infeasible": "planner.world.route",
    "InfeasiblePlan": "planner.world.errors",
    "MAH_PER_FUEL_UNIT": "planner.world.autopilot",
    "MOVES": "planner.world.types",
    "MissionError": "planner.world.errors",
    "Move": "planner.world.types",
    "NoPathError": "planner.world.errors",
    "Objective": "planner.world.types",
    "Outcome": "planner.world.cost",
    "PlannerError": "planner.world.errors",
    "Route": "planner.world.route",
    "RouteQuery": "planner.world.route",
    "RouteResult": "planner.world.route",
    "RouteStep": "planner.world.route",
    "Transition": "planner.world.cost",
    "WAIT": "planner.world.types",
    "Wind": "planner.world.types",
    "WindEpoch": "planner.world.wind",
    "WindSchedule": "planner.world.wind",
    "World": "planner.world.grid",
    "batch_outcomes_by_action": "planner.world.cost",
    "batch_outcomes_rows": "planner.world.cost",
    "burn": "planner.world.cost",
    "calm": "planner.world.wind",
    "choose_move": "planner.world.autopilot",
    "empty_world": "planner.world.grid",
    "field_from_cells": "planner.world.wind",
    "fuel_after": "planner.world.cost",
    "geometry": "planner.world.cost",
    "hold_burn": "planner.world.autopilot",
    "open_mask": "planner.world.cost",
    "outcome": "planner.world.cost",
    "outcome_arrays": "planner.world.cost",
    "pad_masks": "planner.world.cost",
    "seeded_schedule": "planner.world.wind",
    "transition": "planner.world.cost",
    "uniform_field": "planner.world.wind",
}


__getattr__ = lazy_surface(_SURFACE, __name__)


__all__ = [
    "Action",
    "BATCH_ACTIONS",
    "Cell",
    "Closure",
    "FUEL_DIGITS",
    "Frame",
    "FuelParams",
    "HOVER_BURN",
    "Infeasible",
    "InfeasiblePlan",
    "MAH_PER_FUEL_UNIT",
    "MOVES",
    "MissionError",
    "Move",
    "NoPathError",
    "Objective",
    "Outcome",
    "PlannerError",
    "Route",
    "RouteQuery",
    "RouteResult",
    "RouteStep",
    "Transition",
    "WAIT",
    "Wind",
    "WindEpoch",
    "WindSchedule",
    "World",
    "batch_outcomes_by_action",
    "batch_outcomes_rows",
    "burn",
    "calm",
    "choose_move",
    "empty_world",
    "field_from_cells",
    "fuel_after",
    "geometry",
    "hold_burn",
    "open_mask",
    "outcome",
    "outcome_arrays",
    "pad_masks",
    "seeded_schedule",
    "transition",
    "uniform_field",
]
