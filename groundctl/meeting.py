"""Meetings no upload can prevent: where drones really fly in the next few steps (pure: no I/O, no clock).

A replan changes a route from its lead step on; until a new mission is on board the vehicle flies its old one.
The fleet plan is collision-free, but a drone pushed off its route flies that old mission late (its autopilot
flies to the waypoints, not to their times), and an aircraft seen on ADS-B may cross where a drone already
flies. groundctl.guard checks, every step, the flights predicted from where each drone was last seen against
each other and against the traffic tracks, and holds a drone (LOITER) when they meet sooner than any upload.
"""

from __future__ import annotations

from collections import defaultdict
from dataclasses import dataclass

from groundctl.tracking import predict_flight, remaining_waypoints
from planner.missionfile.model import Traffic
from planner.world.grid import World
from planner.world.route import Route, RouteStep
from planner.world.types import WAIT, Cell


@dataclass(frozen=True)
class Meeting:
    """``drone``'s flight meets ``other`` (a drone id or an aircraft's ident) in ``cell`` at ``step``."""

    drone: str
    other: str
    step: int
    cell: Cell
    traffic: bool


def expected_flight(world: World, route: Route, seen: RouteStep, seq: int | None, until: int) -> list[RouteStep]:
    """Where a vehicle flying ``route`` (on board) is from ``seen`` (its last observed state) to ``until``.

    On its route: the route's own entries. Off it: its autopilot's flight to the remaining waypoints from
    item ``seq`` (groundctl.tracking.predict_flight), hovering where it is blocked; after its last waypoint
    it has landed. ``seen`` first.
    """
    if route.cell_at(seen.step) == seen.cell:
        return [seen, *(s for s in route.steps if seen.step < s.step <= until)]
    waypoints = remaining_waypoints(route, seq, seen.step)
    predicted, reached = predict_flight(world, seen, waypoints, until)
    flight = [seen, *predicted]
    if reached < len(waypoints):  # blocked (or short of fuel) on the way: it hovers there
        while flight[-1].step < until:
            last = flight[-1]
            flight.append(RouteStep(last.step + 1, last.cell, last.fuel, WAIT))
    return flight


def meetings(flights: dict[str, list[RouteStep]], traffic: list[Traffic], from_step: int, buffer_cells: int = 0,
             size: tuple[int, int, int] | None = None) -> list[Meeting]:
    """Every first meeting after ``from_step``: two flights in one cell (or swapping), a flight in an aircraft's cell.

    ``buffer_cells``: a flight meets an aircraft within this Chebyshev distance of its cell at the same step (the
    planner's traffic buffer, planner.fleet.table.TRAFFIC_BUFFER) at each step it moves into a cell: a flight
    predicted one cell from an aircraft is one step of misprediction (a wind nobody reported, a report a step
    late) from its cell. At a step it hovers (the cell of the step before: a hold, a wait) there is nothing to
    mispredict (a held drone hovers throughout), and it meets an aircraft only in its cell. ``size``: the grid;
    an aircraft outside it (gone past the edge) meets nobody.

    Each pair of drones is reported once (under the first id in ``flights`` order, with that drone's cell);
    each drone's first meeting with each aircraft once. Drones' meetings come first by drone, then by other
    drone, each drone's aircraft after them.
    """
    cells = {d: {s.step: s.cell for s in f if s.step >= from_step} for d, f in flights.items()}
    rank = {d: i for i, d in enumerate(flights)}
    # Who is where (and who moves from where to where) at each step: every step is looked at once, not once
    # per pair of drones (the guard runs this every step for the whole fleet).
    occupants: dict[tuple[int, Cell], list[str]] = defaultdict(list)
    moves: dict[tuple[int, Cell, Cell], list[str]] = defaultdict(list)
    for drone, seen in cells.items():
        for step, cell in seen.items():
            if step <= from_step:
                continue
            occupants[(step, cell)].append(drone)
            before = seen.get(step - 1)
            if before is not None and before != cell:
                moves[(step, before, cell)].append(drone)
    first: dict[tuple[str, str], int] = {}

    def meet(a: str, b: str, step: int) -> None:
        pair = (a, b) if rank[a] < rank[b] else (b, a)
        if step < first.get(pair, step + 1):
            first[pair] = step

    for (step, _), here in occupants.items():
        for i, a in enumerate(here):
            for b in here[i + 1:]:
                meet(a, b, step)
    for (step, before, cell), movers in moves.items():
        for a in movers:
            for b in moves.get((step, cell, before), ()):
                meet(a, b, step)
    by_drone: dict[str, list[Meeting]] = defaultdict(list)
    for (a, b), step in sorted(first.items(), key=lambda item: (rank[item[0][0]], rank[item[0][1]])):
        by_drone[a].append(Meeting(a, b, step, cells[a][step], False))
    found: list[Meeting] = []
    for drone, mine in cells.items():
        found.extend(by_drone.get(drone, ()))
        steps = sorted(mine)
        for aircraft in traffic:
            for step in steps:
                if step <= from_step:
                    continue
                radius = 0 if mine.get(step - 1) == mine[step] else buffer_cells
                there, before = _inside(aircraft.cell_at(step), size), _inside(aircraft.cell_at(step - 1), size)
                if (there is not None and _chebyshev(there, mine[step]) <= radius) \
                        or (before is not None and before == mine[step] and there == mine.get(step - 1)):
                    found.append(Meeting(drone, aircraft.ident, step, mine[step], True))
                    break
    return found


def _inside(cell: Cell | None, size: tuple[int, int, int] | None) -> Cell | None:
    if cell is None or size is None or all(0 <= c < n for c, n in zip(cell, size, strict=True)):
        return cell
    return None


def _chebyshev(a: Cell, b: Cell) -> int:
    return max(abs(a[0] - b[0]), abs(a[1] - b[1]), abs(a[2] - b[2]))


def hold_is_clear(cell: Cell, from_step: int, until: int, drone: str, flights: dict[str, list[RouteStep]],
                  traffic: list[Traffic]) -> bool:
    """Whether nobody else's flight and no aircraft enters ``cell`` in ``from_step .. until`` (a safe hold)."""
    for other, flight in flights.items():
        if other != drone and any(s.cell == cell and from_step <= s.step <= until for s in flight):
            return False
    return not any(a.cell_at(step) == cell for a in traffic for step in range(from_step, until + 1))
