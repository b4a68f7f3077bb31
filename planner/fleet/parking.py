"""The way out for a drone that cannot reach its goal: the nearest pad it can reach and stay on for good."""

from __future__ import annotations

from planner.fleet.plan import DroneTask, task_query
from planner.fleet.table import FleetTable
from planner.search.astar import plan_route
from planner.world.grid import World
from planner.world.route import Route, RouteStep
from planner.world.types import Cell, Objective

MAX_PADS = 6
"""Pads searched per drone (nearest first), so a drone blocked everywhere costs a bounded number of searches."""


def pads_by_distance(world: World, cell: Cell) -> list[Cell]:
    """Every pad, nearest (Chebyshev) first, ties by cell order."""
    return sorted(
        world.stations | world.safe_zones,
        key=lambda p: (max(abs(p[0] - cell[0]), abs(p[1] - cell[1]), abs(p[2] - cell[2])), p),
    )


def park_route(
    world: World,
    table: FleetTable,
    task: DroneTask,
    horizon: int,
    objective: Objective,
    max_pads: int = MAX_PADS,
    expansions: dict[str, int] | None = None,
) -> Route | None:
    """A route to the nearest pad the drone can reach and stay on for good, or None.

    Pads are tried nearest first (straight-line Chebyshev distance), at most ``max_pads`` of them, so a
    drone that is blocked everywhere costs a bounded number of searches. A drone already on a free pad
    simply stays (a one-entry route).

    Args:
        world: the world.
        table: everyone else's reservations (the pad must stay free for good in it).
        task: the drone, from its replanning start.
        horizon: steps allowed to reach the pad.
        objective: "fuel" or "steps".
        max_pads: pads tried at most.
        expansions: adds the searches' expansions to ``expansions[task.id]`` (None: not counted).

    Returns:
        The route ending on the pad, or None when no pad within reach stays free.
    """
    for pad in pads_by_distance(world, task.start)[:max_pads]:
        if pad == task.start:
            fuel = world.fuel.capacity if task.fuel is None else task.fuel
            route: Route | None = Route((RouteStep(task.start_step, task.start, fuel),))
        else:
            result = plan_route(world, task_query(task, horizon, objective, goal=pad), table)
            route = result.route
            if expansions is not None:
                expansions[task.id] = expansions.get(task.id, 0) + result.expansions
        if route is not None and table.first_conflict(route, parked=True) is None:
            return route
    return None
