"""The replanner's checks: a replanned fleet's future by the validator, and whether an old route still holds."""

from __future__ import annotations

from collections.abc import Collection, Iterable
from contextlib import nullcontext

from planner.fleet.plan import FleetPlan, check_plan, route_tail
from planner.fleet.table import FleetTable
from planner.search.reservations import Reservations
from planner.search.validate import validate_route
from planner.world.errors import InfeasiblePlan
from planner.world.grid import World
from planner.world.route import Route
from planner.world.types import Cell


def check_replanned(
    world: World,
    plan: FleetPlan,
    replanned: Iterable[str],
    table: FleetTable,
    traffic_table: Reservations,
    validation: str,
    horizon: int,
    now_step: int,
    airborne: Collection[str] = (),
) -> tuple[str, ...]:
    """Validate the plan's future (from ``now_step``); raise InfeasiblePlan on a finding, return the notes.

    The present (``now_step``) cannot be replanned: a drone already inside a new traffic buffer, or observed
    next to another drone, is reported as a note, and its route must leave at once.

    Args:
        world: the world after the changes.
        plan: the new fleet plan (``table`` holds every route of it).
        replanned: the drones whose route changed.
        table: the fleet's reservation table (each drone is released and held again while it is checked).
        traffic_table: the traffic holds alone.
        validation: "full" (validate_route and validate_fleet on the whole future) or "incremental" (each
            replanned route against everyone else's reservations).
        horizon: steps allowed from each route's start.
        now_step: the current step.
        airborne: drones in flight whose route may start after ``now_step`` (replanned from a predicted state
            off their route); every other route starting after ``now_step`` is a take-off still to come.

    Returns:
        The notes about the present.

    Raises:
        InfeasiblePlan: the future breaks the model (a bug, never expected).
    """
    notes: list[str] = []
    problems: list[str] = []
    for drone in replanned:
        route = plan.routes.get(drone)
        if route is None:
            continue
        parked = drone in plan.parked
        table.remove(drone)  # everyone else's holds: what this route must fit
        try:
            here = route.cell_at(now_step)
            if here is not None and not table.is_free(here, now_step):
                notes.append(f"{drone}: at step {now_step} already inside a held cell {tuple(here)}")
            tail = route_tail(route, now_step, parked) if validation == "incremental" else None
            if tail is not None:
                goal = None if parked else plan.goals.get(drone)
                takeoff = route.start.step > now_step and drone not in airborne
                with nullcontext() if takeoff else table.excused(tail.start.cell, tail.start.step):
                    problems += [
                        f"{drone}: {p}" for p in _tail_problems(world, tail, goal, table, takeoff=takeoff)
                    ]
                    if parked and table.first_conflict(tail, parked=True) is not None:
                        problems.append(f"{drone}: parked cell {tuple(tail.end.cell)} is not free for good")
        finally:
            table.add_route(drone, route, parked=parked)
    if validation == "full":
        future = Reservations()
        for step, held in traffic_table.cells.items():
            if step > now_step:
                future.cells[step] = set(held)
        for found_line in check_plan(world, plan, future, horizon, from_step=now_step, airborne=airborne):
            present = f" at step {now_step}" in found_line
            if present and ("collision in" in found_line or "closer than" in found_line):
                notes.append(found_line)
            else:
                problems.append(found_line)
    if problems:
        raise InfeasiblePlan(problems)
    return tuple(notes)


def still_good(world: World, plan: FleetPlan, table: FleetTable, drone: str, now_step: int, reason: str) -> bool:
    """May ``drone`` keep its route of ``plan`` (legal in ``world``, clear of everyone ``table`` holds now)?

    Only a new goal or an operator's replan may fall back on the old route: the other reasons say it broke.
    """
    route = plan.routes.get(drone)
    if reason not in ("goal", "replan") or route is None:
        return False
    parked = drone in plan.parked
    tail = route_tail(route, now_step, parked)
    if tail is None:
        return False
    goal = None if parked else plan.goals.get(drone)
    # A route not launched yet must still find its take-off open (check_replanned checks the kept route so).
    takeoff = route.start.step > now_step
    return not _tail_problems(world, tail, goal, table, takeoff=takeoff) \
        and table.first_conflict(tail, parked=parked) is None


def _tail_problems(world: World, tail: Route, goal: Cell | None, table: FleetTable, takeoff: bool) -> list[str]:
    """The validator's findings on ``tail``, a route's rest flown from its own first entry (cell, step, fuel).

    ``takeoff``: the tail is a whole route launching after now (else its first entry is the drone's present).
    """
    return validate_route(world, tail, start=tail.start.cell, goal=goal, start_step=tail.start.step,
                          start_fuel=tail.start.fuel, reservations=table, takeoff=takeoff)
