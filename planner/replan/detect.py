"""Which routes a change touches, from which step, and the part of each route that is kept (docs/fleet.md)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from planner.fleet.plan import FleetPlan
from planner.fleet.table import FleetTable
from planner.replan.changes import ChangeSet
from planner.world.cost import transition
from planner.world.grid import Closure, World
from planner.world.route import Route, RouteStep
from planner.world.types import WAIT, Cell, Move


@dataclass
class Job:
    """One drone to replan: keep ``prefix`` (its last entry is the replanning start), then search on."""

    drone: str
    reason: str
    prefix: Route
    break_step: int | None = None
    """The step of the first transition the change alters (None: not a broken route, e.g. a new goal)."""


def goal_closed_for_good(world: World, start: Cell, start_step: int, goal: Cell) -> str | None:
    """Why ``goal`` can no longer be reached from ``start`` at ``start_step``, if a look-up shows it.

    A step covers at most two cells (a move plus the wind), so the drone cannot arrive before
    ``start_step + ceil(cheb / 2)``; an open-ended closure of the goal from that step or earlier, or an
    obstacle there, makes it unreachable.
    """
    if world.is_obstacle(goal):
        return f"the goal {tuple(goal)} is an obstacle"
    distance = max(abs(start[0] - goal[0]), abs(start[1] - goal[1]), abs(start[2] - goal[2]))
    earliest = start_step + (distance + 1) // 2
    for closure in world.closures:
        if closure.to_step is None and closure.from_step <= earliest and goal in closure.cells:
            return f"the goal {tuple(goal)} is closed for good from step {closure.from_step}"
    return None


def intended_cell(prev: RouteStep, cur: RouteStep) -> Cell:
    """The cell ``cur``'s action aims at from ``prev`` (before the wind): its own cell for a wait."""
    if cur.action is None or cur.action == WAIT:
        return cur.cell
    move: Move = cur.action
    return Cell(prev.cell[0] + move[0], prev.cell[1] + move[1], prev.cell[2] + move[2])


@dataclass
class _Indexed:
    route: Route
    cells: frozenset[Cell]
    """Every cell the route is in or aims at (the only cells a closure or a track can touch it through)."""
    steps: np.ndarray
    """int64: the step each move is taken at (waits excluded: the wind does not act on them)."""
    aims: np.ndarray
    """int64: the flat index of the cell each move aims at."""
    winds: np.ndarray
    """int8 (n, 3): the wind each move was planned with."""


class RouteIndex:
    """Look-up arrays of the fleet's routes, so that detection filters every route at once.

    Routes are immutable, so an entry is built once per route object and rebuilt only when a drone's route
    is replaced. The filters are conservative (a drone they name may turn out untouched); the exact per-step
    check (:func:`first_touch`) then runs on the drones they name only.
    """

    def __init__(self, size: tuple[int, int, int]) -> None:
        self._size = size
        self._by_drone: dict[str, _Indexed] = {}
        self._stacked: tuple[tuple[tuple[str, Route], ...], list[str], np.ndarray, np.ndarray,
                             np.ndarray, np.ndarray] | None = None

    def entry(self, drone: str, route: Route) -> _Indexed:
        """The arrays of ``route`` (built on first sight of this route object)."""
        found = self._by_drone.get(drone)
        if found is not None and found.route is route:
            return found
        _, ny, nz = self._size
        cells: set[Cell] = {route.start.cell}
        steps: list[int] = []
        aims: list[int] = []
        winds: list[tuple[int, int, int]] = []
        for prev, cur in zip(route.steps, route.steps[1:], strict=False):
            aim = intended_cell(prev, cur)
            cells.add(cur.cell)
            cells.add(aim)
            if cur.action is not None and cur.action != WAIT:
                steps.append(prev.step)
                aims.append((aim[0] * ny + aim[1]) * nz + aim[2])
                winds.append(tuple(cur.wind or (0, 0, 0)))  # type: ignore[arg-type]
        found = _Indexed(
            route,
            frozenset(cells),
            np.asarray(steps, dtype=np.int64),
            np.asarray(aims, dtype=np.int64),
            np.asarray(winds, dtype=np.int8).reshape(-1, 3),
        )
        self._by_drone[drone] = found
        return found

    def update(self, routes: dict[str, Route]) -> None:
        """Index every route of ``routes`` (only new route objects cost anything) and forget dropped drones."""
        for drone, route in routes.items():
            self.entry(drone, route)
        for drone in [d for d in self._by_drone if d not in routes]:
            del self._by_drone[drone]

    def touching_cells(self, routes: dict[str, Route], cells: frozenset[Cell] | set[Cell]) -> set[str]:
        """Drones whose route is in or aims at one of ``cells``."""
        return {d for d, r in routes.items() if not self.entry(d, r).cells.isdisjoint(cells)}

    def wind_suspects(self, world: World, routes: dict[str, Route], from_step: int) -> set[str]:
        """Drones with a move taken at ``from_step`` or later whose wind in ``world`` differs from the plan's."""
        names, owner, steps, aims, winds = self._stack(routes)
        chosen = steps >= from_step
        if not chosen.any():
            return set()
        owner, steps, aims, winds = owner[chosen], steps[chosen], aims[chosen], winds[chosen]
        schedule = world.wind
        starts = np.asarray(schedule.change_steps, dtype=np.int64)
        epoch = np.searchsorted(starts, steps, side="right") - 1
        now = np.zeros_like(winds)
        for index in np.unique(epoch[epoch >= 0]).tolist():
            here = epoch == index
            now[here] = schedule.epochs[index].field.reshape(-1, 3)[aims[here]]
        differs = np.any(now != winds, axis=1)
        return {names[i] for i in np.unique(owner[differs]).tolist()}

    def _stack(self, routes: dict[str, Route]) -> tuple[list[str], np.ndarray, np.ndarray, np.ndarray,
                                                        np.ndarray]:
        """The arrays of every route, concatenated (kept while every drone keeps the same route object)."""
        stacked = self._stacked
        if (
            stacked is None
            or len(stacked[0]) != len(routes)
            or any(d != sd or r is not sr for (d, r), (sd, sr) in zip(routes.items(), stacked[0], strict=True))
        ):
            names = list(routes)
            entries = [self.entry(d, routes[d]) for d in names]
            owner = np.concatenate([np.full(e.steps.size, i, dtype=np.int64) for i, e in enumerate(entries)]
                                   or [np.zeros(0, dtype=np.int64)])
            steps = np.concatenate([e.steps for e in entries] or [np.zeros(0, dtype=np.int64)])
            aims = np.concatenate([e.aims for e in entries] or [np.zeros(0, dtype=np.int64)])
            winds = np.concatenate([e.winds for e in entries] or [np.zeros((0, 3), dtype=np.int8)])
            stacked = self._stacked = (tuple(routes.items()), names, owner, steps, aims, winds)
        return stacked[1:]


def touched(
    found: ChangeSet, plan: FleetPlan, index: RouteIndex, track: FleetTable, now_step: int
) -> list[tuple[str, int, str]]:
    """(drone, first step whose transition changes, reason) for every route a change breaks or alters.

    Only what a change can affect is looked at: a closure matters where a route enters one of its cells
    (intended or landing) while it is active; a wind epoch matters where the wind vector at a cell a route
    steers into differs from the one planned with; traffic matters where a route meets its buffered track.
    Anything else leaves the transition exactly as planned. The route index names the drones worth the exact
    check (:func:`first_touch`); the others cannot be touched.

    Args:
        found: the changes, read.
        plan: the plan before the changes.
        index: the look-up arrays of ``plan.routes``.
        track: the new traffic's holds alone.
        now_step: the current step.
    """
    routes = plan.routes
    suspects: set[str] = set()
    for closure in found.closures:
        suspects |= index.touching_cells(routes, closure.cells)
    if found.wind_from is not None:
        suspects |= index.wind_suspects(found.world, routes, max(now_step, found.wind_from))
    if track.cells:
        held: set[Cell] = set().union(*track.cells.values())
        suspects |= index.touching_cells(routes, held)
    hits: list[tuple[str, int, str]] = []
    for drone, route in routes.items():
        if drone not in suspects:
            continue
        parked = drone in plan.parked
        hit = first_touch(found.world, route, now_step, found.closures, found.wind_from, track, parked)
        if hit is not None:
            hits.append((drone, *hit))
        elif parked and any(
            route.end.cell in c.cells and (c.to_step is None or c.to_step > route.end.step) for c in found.closures
        ):
            hits.append((drone, max(now_step, route.end.step), "closure"))
    return hits


def first_touch(
    world: World,
    route: Route,
    now_step: int,
    closures: list[Closure],
    wind_from: int | None,
    track: FleetTable,
    parked: bool,
) -> tuple[int, str] | None:
    """The step from which ``route`` must change, and why, or None when the changes leave it as it is.

    The entry at ``now_step`` is the drone's present: if a new closure or traffic buffer covers it, the
    drone must leave at once (the replan starts there). A parked drone also stays on its pad for good,
    so traffic passing over the pad later moves it.
    """
    steps = route.steps
    if track.cells or closures:
        here = route.cell_at(now_step)
        if here is None and parked and now_step > route.end.step:
            here = route.end.cell
        if here is not None and (
            not track.is_free(here, now_step) or any(c.active(now_step) and here in c.cells for c in closures)
        ):
            return now_step, "traffic" if not track.is_free(here, now_step) else "closure"
    first = steps[0]
    if first.step > now_step and (
        not track.is_free(first.cell, first.step)
        or any(c.active(first.step) and first.cell in c.cells for c in closures)
    ):
        # Not launched yet and its take-off cell is now held: it must launch differently or later.
        return first.step, "traffic" if not track.is_free(first.cell, first.step) else "closure"
    for prev, cur in zip(steps, steps[1:], strict=False):
        if prev.step < now_step:
            continue
        intended = intended_cell(prev, cur)
        for closure in closures:
            if closure.active(cur.step) and (intended in closure.cells or cur.cell in closure.cells):
                return prev.step, "closure"
        if (
            wind_from is not None
            and prev.step >= wind_from
            and cur.action != WAIT
            and tuple(world.wind_at(intended, prev.step)) != tuple(cur.wind or (0, 0, 0))
        ):
            return prev.step, "wind"
        if track.cells and not track.is_free(cur.cell, cur.step):
            return prev.step, "traffic"
    if parked and track.cells:
        end = steps[-1]
        for step, held in track.cells.items():
            if step > end.step and step >= now_step and end.cell in held:
                return max(now_step, end.step), "traffic"
    return None


def kept_prefix(
    world: World, route: Route, parked: bool, now_step: int, keep_step: int, break_step: int | None
) -> Route | None:
    """The part of ``route`` kept: up to ``keep_step``, or ``break_step`` if the change breaks it sooner.

    A route that ends before the keep step is extended by waiting on its pad when it is parked there;
    a route that already landed has nothing left to replan (None).
    """
    end = route.end
    if end.step <= now_step and not parked:
        return None
    stop = keep_step if break_step is None else max(now_step, min(keep_step, break_step))
    stop = max(stop, route.start.step)
    if stop <= end.step:
        return Route(route.steps[: stop - route.start.step + 1])
    if not parked:
        # It arrives within the lead: the whole route is kept and the new part starts at its end.
        return route
    # A parked drone waits on its pad until the replanning start (refuelling on a station).
    steps = list(route.steps)
    while steps[-1].step < stop:
        last = steps[-1]
        moved = transition(world, last.cell, last.fuel, last.step, WAIT)
        if isinstance(moved, str):
            break
        steps.append(RouteStep(moved.step, last.cell, moved.fuel, WAIT, (0, 0, 0), 0.0))
    return Route(tuple(steps))
