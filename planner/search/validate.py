"""Independent checks of routes and fleet plans against the world (shares only planner.world.cost with the search).

Occupancy rule for fleets: a drone is airborne from its route's first entry to its arrival step inclusive (it
counts in its goal cell at the arrival step, then it has landed and is gone); before its first entry it is on
the ground (a launch delayed past its start step included) and takes no cell. A route that does not end at its
goal (a parked drone, goal None or elsewhere) stays in its last cell forever. The rules are written down for
other checkers in docs/plan-format.md.
"""

from __future__ import annotations

from collections.abc import Collection, Mapping

from planner.search.reservations import Reservations
from planner.world.cost import transition
from planner.world.grid import World
from planner.world.route import Route
from planner.world.types import Cell

FUEL_TOLERANCE = 1e-6
"""Fuel and burn figures in a route may differ from the recomputed ones by this much (float rounding)."""


def validate_route(world: World, route: Route, *, start: Cell, goal: Cell | None, start_step: int,
                   start_fuel: float | None = None, reservations: Reservations | None = None,
                   horizon_step: int | None = None, takeoff: bool = True) -> list[str]:
    """Check one route against the world; an empty list means it is valid.

    Args:
        world: the world the route must be legal in.
        route: the route; its first entry is the start state.
        start: where the drone is at ``start_step``.
        goal: where it must land (first arrival ends the route); None: a parked route that may end on any pad.
        start_step: the step of the first entry.
        start_fuel: fuel at the start; None means a full tank.
        reservations: cells and swaps the route must avoid, including its start cell at the start step.
        horizon_step: the route must end at or before this step.
        takeoff: the first entry is a take-off, so a route that flies (two entries or more) must find its
            first cell open then; False for a route's rest from a state in flight (a replan's future),
            whose present cannot be changed any more.

    Returns:
        One line per problem found.
    """
    problems: list[str] = []
    if not route.steps:
        return ["route has no steps"]
    first = route.steps[0]
    fuel0 = world.fuel.capacity if start_fuel is None else start_fuel
    if first.step != start_step:
        problems.append(f"starts at step {first.step}, expected {start_step}")
    if tuple(first.cell) != tuple(start):
        problems.append(f"starts in {tuple(first.cell)}, expected {tuple(start)}")
    if abs(first.fuel - fuel0) > FUEL_TOLERANCE and not first.fuel == fuel0:
        problems.append(f"starts with fuel {first.fuel}, expected {fuel0}")
    if first.action is not None:
        problems.append("the start entry has an action")
    if not 0 <= first.fuel <= world.fuel.capacity:
        problems.append(f"start fuel {first.fuel} outside [0, {world.fuel.capacity}]")
    if takeoff and len(route.steps) > 1 and not world.is_open(first.cell, first.step):
        # The transitions check the cells a drone enters; the cell it takes off in is checked here. A
        # one-entry route never leaves its pad: a storm closes the airspace, not the ground.
        problems.append(f"step {first.step}: takes off in {tuple(first.cell)}, which is closed then")
    if reservations is not None and not reservations.is_free(first.cell, first.step):
        problems.append(f"step {first.step}: start cell {tuple(first.cell)} is reserved")
    for index, (prev, cur) in enumerate(zip(route.steps, route.steps[1:], strict=False), start=1):
        where = f"step {cur.step} (entry {index})"
        if cur.step != prev.step + 1:
            problems.append(f"{where}: step does not follow {prev.step}")
        if goal is not None and tuple(prev.cell) == tuple(goal):
            problems.append(f"{where}: continues after landing at the goal at step {prev.step}")
        if cur.action is None:
            problems.append(f"{where}: no action")
            continue
        result = transition(world, prev.cell, prev.fuel, prev.step, cur.action)
        if isinstance(result, str):
            problems.append(f"{where}: action {cur.action} from {tuple(prev.cell)} is illegal: {result}")
            continue
        if tuple(result.cell) != tuple(cur.cell):
            problems.append(f"{where}: lands in {tuple(result.cell)}, route says {tuple(cur.cell)}")
        if abs(result.fuel - cur.fuel) > FUEL_TOLERANCE:
            problems.append(f"{where}: fuel {result.fuel} by the model, route says {cur.fuel}")
        if abs(result.outcome.burn - cur.burn) > FUEL_TOLERANCE:
            problems.append(f"{where}: burn {result.outcome.burn} by the model, route says {cur.burn}")
        if cur.wind is not None and tuple(cur.wind) != tuple(result.outcome.wind):
            problems.append(f"{where}: wind {result.outcome.wind} by the model, route says {cur.wind}")
        if cur.fuel < 0:
            problems.append(f"{where}: fuel below zero ({cur.fuel})")
        if reservations is not None:
            if not reservations.is_free(cur.cell, cur.step):
                problems.append(f"{where}: cell {tuple(cur.cell)} is reserved")
            if (prev.step, cur.cell, prev.cell) in reservations.swaps:
                problems.append(f"{where}: swaps {tuple(prev.cell)} <-> {tuple(cur.cell)} with a reservation")
    last = route.steps[-1]
    if goal is not None and tuple(last.cell) != tuple(goal):
        problems.append(f"ends in {tuple(last.cell)} at step {last.step}, not at the goal {tuple(goal)}")
    if goal is None and len(route.steps) > 1 and not world.is_pad(last.cell):
        problems.append(f"parked route ends off a pad in {tuple(last.cell)}")
    if horizon_step is not None and last.step > horizon_step:
        problems.append(f"ends at step {last.step}, after the horizon step {horizon_step}")
    return problems


def _chebyshev(a: Cell, b: Cell) -> int:
    return max(abs(a[0] - b[0]), abs(a[1] - b[1]), abs(a[2] - b[2]))


def validate_fleet(world: World, routes: Mapping[str, Route], goals: Mapping[str, Cell], *,
                   reservations: Reservations | None = None, in_flight: Collection[str] = ()) -> list[str]:
    """Check a set of routes: each one on its own, then collisions, swaps and (separation 1) near-misses.

    A drone whose name is missing from ``goals`` is a parked route (it may end on any pad). Each route's own
    first entry gives its start cell, step and fuel (the fuel must lie in [0, capacity]); it is a take-off
    unless the drone is named in ``in_flight``.

    Args:
        world: the world the plan must be legal in (``world.separation`` 1 forbids adjacency).
        routes: drone name -> route.
        goals: drone name -> goal cell.
        reservations: traffic reservations every route must also respect.
        in_flight: drones whose route starts from a state in flight (a replan's future), not a take-off.

    Returns:
        One line per problem found, prefixed by the drone names concerned.
    """
    problems: list[str] = []
    for name, route in routes.items():
        if not route.steps:
            problems.append(f"{name}: route has no steps")
            continue
        first = route.steps[0]
        for found in validate_route(world, route, start=first.cell, goal=goals.get(name),
                                    start_step=first.step, start_fuel=first.fuel, reservations=reservations,
                                    takeoff=name not in in_flight):
            problems.append(f"{name}: {found}")
    live = {name: r for name, r in routes.items() if r.steps}
    if not live:
        return problems
    parked = {name for name, r in live.items() if goals.get(name) is None or r.end.cell != goals[name]}
    first_step = min(r.start.step for r in live.values())
    last_step = max(r.end.step for r in live.values()) + 1  # one more step covers parked vs parked for good

    def where(name: str, step: int) -> Cell | None:
        route = live[name]
        cell = route.cell_at(step)
        if cell is None and name in parked and step > route.end.step:
            return route.end.cell
        return cell

    names = sorted(live)
    for step in range(first_step, last_step + 1):
        here: dict[Cell, str] = {}
        for name in names:
            cell = where(name, step)
            if cell is None:
                continue
            other = here.get(cell)
            if other is not None:
                problems.append(f"{other}, {name}: collision in {tuple(cell)} at step {step}")
            else:
                here[cell] = name
        if world.separation >= 1:
            occupied = [(name, where(name, step)) for name in names]
            present = [(n, c) for n, c in occupied if c is not None]
            for i, (a, ca) in enumerate(present):
                for b, cb in present[i + 1:]:
                    if ca != cb and _chebyshev(ca, cb) <= world.separation:
                        problems.append(f"{a}, {b}: closer than separation at step {step} "
                                        f"({tuple(ca)}, {tuple(cb)})")
        if step > first_step:
            moves: dict[tuple[Cell, Cell], str] = {}
            for name in names:
                before, after = where(name, step - 1), where(name, step)
                if before is not None and after is not None and before != after:
                    moves[(before, after)] = name
            for (before, after), name in moves.items():
                other = moves.get((after, before))
                if other is not None and name < other:
                    problems.append(f"{name}, {other}: swap {tuple(before)} <-> {tuple(after)} "
                                    f"between steps {step - 1} and {step}")
    return problems
