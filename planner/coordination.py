"""Fleet planning: collision-free routes for many drones by prioritized space-time search (docs/fleet.md)."""

from __future__ import annotations

import random
import time
from collections.abc import Iterable, Iterator, Sequence
from contextlib import contextmanager
from dataclasses import dataclass, field

from planner.astar import plan_route
from planner.errors import InfeasiblePlan
from planner.grid import World
from planner.mission_model import Traffic
from planner.reservations import Reservations, neighbourhood
from planner.route import Infeasible, Route, RouteQuery, RouteStep
from planner.types import Cell, Objective
from planner.validate import validate_fleet, validate_route

TRAFFIC_BUFFER = 1
"""Chebyshev radius blocked around each predicted traffic cell (DESIGN section 3: a one-cell buffer)."""


class FleetTable(Reservations):
    """Reservations with per-owner bookkeeping: ``add_route``/``add_traffic`` hold, ``remove`` releases.

    It is a plain :class:`Reservations` to the search (same ``cells``, ``swaps`` and ``forever`` fields), so
    ``plan_route`` honours it unchanged. Counts per held entry let two owners hold the same cell (radius-1
    neighbourhoods overlap) and either of them release it without freeing the other's hold.
    """

    def __init__(self, radius: int = 0) -> None:
        super().__init__()
        self.radius = radius
        """Chebyshev radius held around every drone cell: the world's separation (0 or 1)."""
        self._cell_count: dict[tuple[int, Cell], int] = {}
        self._swap_count: dict[tuple[int, Cell, Cell], int] = {}
        self._forever_by: dict[Cell, dict[str, int]] = {}
        self._owned: dict[str, tuple[list[tuple[int, Cell]], list[tuple[int, Cell, Cell]], list[Cell]]] = {}

    # --- holding ---------------------------------------------------------------------------------------

    def _hold_cells(
        self,
        owner: str,
        held: list[tuple[int, Cell]],
        swaps: list[tuple[int, Cell, Cell]],
        forever: list[tuple[Cell, int]],
    ) -> None:
        if owner in self._owned:
            raise ValueError(f"{owner!r} already holds reservations; remove them first")
        cells, counts = self.cells, self._cell_count
        for key in held:
            n = counts.get(key, 0)
            counts[key] = n + 1
            if n == 0:
                cells[key[0]].add(key[1])
        for swap in swaps:
            n = self._swap_count.get(swap, 0)
            self._swap_count[swap] = n + 1
            if n == 0:
                self.swaps.add(swap)
        for cell, from_step in forever:
            self._forever_by.setdefault(cell, {})[owner] = from_step
            self.forever[cell] = min(self._forever_by[cell].values())
        self._owned[owner] = (held, swaps, [cell for cell, _ in forever])

    def add_route(
        self, owner: str, route: Route, *, from_step: int | None = None, parked: bool = False
    ) -> None:
        """Hold ``route`` (from ``from_step`` on) for ``owner``; a parked route also holds its end forever.

        Args:
            owner: the drone id (one holding per owner).
            route: its route.
            from_step: hold only entries at or after this step (None: all).
            parked: the drone stays in its last cell for good (it does not land there).
        """
        entries = [(s.step, s.cell) for s in route.steps if from_step is None or s.step >= from_step]
        held = [(step, near) for step, cell in entries for near in neighbourhood(cell, self.radius)]
        swaps = [(a[0], a[1], b[1]) for a, b in zip(entries, entries[1:], strict=False) if a[1] != b[1]]
        forever: list[tuple[Cell, int]] = []
        if parked:
            end = route.end
            forever = [(near, end.step) for near in neighbourhood(end.cell, self.radius)]
        self._hold_cells(owner, held, swaps, forever)

    def add_traffic(self, owner: str, traffic: Traffic, world: World, last_step: int) -> None:
        """Hold the predicted track of ``traffic`` with its buffer, up to ``last_step`` or until it leaves."""
        held: list[tuple[int, Cell]] = []
        for step in range(traffic.from_step, min(traffic.to_step, last_step + 1)):
            cell = traffic.cell_at(step)
            if cell is None or not world.in_bounds(cell):
                break
            held.extend((step, near) for near in neighbourhood(cell, TRAFFIC_BUFFER))
        self._hold_cells(owner, held, [], [])

    def remove(self, owner: str) -> None:
        """Release everything ``owner`` holds (nothing if it holds nothing)."""
        found = self._owned.pop(owner, None)
        if found is None:
            return
        held, swaps, forever = found
        counts = self._cell_count
        for key in held:
            n = counts[key] - 1
            if n:
                counts[key] = n
            else:
                del counts[key]
                self.cells[key[0]].discard(key[1])
        for swap in swaps:
            n = self._swap_count[swap] - 1
            if n:
                self._swap_count[swap] = n
            else:
                del self._swap_count[swap]
                self.swaps.discard(swap)
        for cell in forever:
            holders = self._forever_by[cell]
            del holders[owner]
            if holders:
                self.forever[cell] = min(holders.values())
            else:
                del self._forever_by[cell]
                del self.forever[cell]

    @contextmanager
    def excused(self, cell: Cell, step: int) -> Iterator[None]:
        """Treat ``cell`` as free at ``step`` alone for a while (a drone already there cannot undo that).

        Replanning starts from a drone's present; when a change (traffic, a deviation) puts that present
        inside someone's hold, the search must still start there and leave, not give up at the start.
        """
        held = self.cells.get(step)
        removed = held is not None and cell in held
        if removed:
            held.discard(cell)  # type: ignore[union-attr]
        forever = self.forever.get(cell)
        if forever is not None and forever <= step:
            self.forever[cell] = step + 1
        try:
            yield
        finally:
            # Restore from the counts: the holder may have released the cell meanwhile.
            if self._cell_count.get((step, cell), 0) > 0:
                self.cells[step].add(cell)
            holders = self._forever_by.get(cell)
            if holders:
                self.forever[cell] = min(holders.values())
            elif cell in self.forever and forever is not None and forever <= step:
                del self.forever[cell]

    def owners(self) -> Iterable[str]:
        return self._owned.keys()

    def holds(self, owner: str) -> bool:
        return owner in self._owned

    # --- checking --------------------------------------------------------------------------------------

    def first_conflict(
        self, route: Route, *, from_step: int | None = None, parked: bool = False
    ) -> int | None:
        """The first step at which ``route`` breaks the table, or None when it fits.

        Others are held with the separation radius, so a point check of the route's own cells enforces the
        separation in both directions. A parked route must also find its last cell free for good: nobody
        passes there later and nobody else parks there.

        Args:
            route: the candidate route (not held by this table).
            from_step: check only entries at or after this step (the part that is still to be flown).
            parked: the route's end is held forever.
        """
        steps = route.steps
        previous = None
        for entry in steps:
            if from_step is not None and entry.step < from_step:
                continue
            if not self.is_free(entry.cell, entry.step):
                return entry.step
            if previous is not None and (previous.step, entry.cell, previous.cell) in self.swaps:
                return entry.step
            previous = entry
        if parked:
            end = steps[-1]
            if end.cell in self.forever:
                return max(end.step, self.forever[end.cell])
            for step, held in self.cells.items():
                if step > end.step and end.cell in held:
                    return step
        return None

    def traffic_only(self) -> Reservations:
        """A plain table of the traffic holds alone (what the validator checks routes against)."""
        table = Reservations()
        for owner, (held, _, _) in self._owned.items():
            if owner.startswith(TRAFFIC_PREFIX):
                for step, cell in held:
                    table.hold(cell, step)
        return table


TRAFFIC_PREFIX = "traffic:"
"""Owner names of traffic holds (drone ids may not start with it)."""


def traffic_owner(traffic: Traffic) -> str:
    return f"{TRAFFIC_PREFIX}{traffic.ident}:{traffic.icao}:{traffic.from_step}"


def hold_traffic(table: FleetTable, world: World, traffic: Sequence[Traffic], last_step: int) -> None:
    """Hold every traffic track (duplicates, same ident and start, are held once)."""
    for item in traffic:
        owner = traffic_owner(item)
        if not table.holds(owner):  # a re-announced track is not a new aircraft
            table.add_traffic(owner, item, world, last_step)


# --- the fleet plan -----------------------------------------------------------------------------------------


@dataclass(frozen=True)
class DroneTask:
    """One drone to place: from ``start`` at ``start_step`` (with ``fuel``, None: full) to ``goal``."""

    id: str
    start: Cell
    goal: Cell
    start_step: int = 0
    fuel: float | None = None


@dataclass
class FleetPlan:
    """A fleet plan: every drone's route, or why it has none."""

    routes: dict[str, Route]
    """Every placed drone (goal routes and parked routes)."""
    goals: dict[str, Cell]
    """The goal each drone is tasked with (for a parked drone: the goal it could not reach)."""
    parked: dict[str, Cell]
    """Drones routed to a pad instead of their goal (the route ends there and the drone stays)."""
    infeasible: dict[str, Infeasible]
    """Drones with no route at all."""
    conflicts_resolved: int
    """How many times a drone's independent route clashed and was repaired."""
    planning_ms: dict[str, float]
    """Search and check time spent on each drone (over all passes)."""
    order: list[str]
    """The final priority order (placed drones, then parked, then infeasible)."""
    independent: dict[str, Route] = field(default_factory=dict)
    """Each drone's independent optimum (alone in the world, no traffic): the optimality baseline."""
    elapsed_ms: float = 0.0
    """Wall time of the whole plan, validation included."""
    restarts: int = 0
    """Placement passes run after the first (priority restarts)."""
    problems: list[str] = field(default_factory=list)
    """The validator's findings (empty for a coordinated plan: a finding raises InfeasiblePlan)."""
    tasks: dict[str, DroneTask] = field(default_factory=dict)
    """The tasks as planned (start steps clamped to ``now_step``)."""
    coordinated: bool = True
    """False for independent per-drone plans (``coordinate=False``): collisions are then possible."""

    def is_parked(self, drone: str) -> bool:
        return drone in self.parked


def route_cost(route: Route, objective: Objective) -> tuple[float, int]:
    """The objective as a comparable pair: (burn, steps) for "fuel", (steps, burn) for "steps"."""
    if objective == "steps":
        return (float(route.length), round(route.fuel_burned, 6))  # type: ignore[return-value]
    return (round(route.fuel_burned, 6), route.length)


def task_query(task: DroneTask, horizon: int, objective: Objective, goal: Cell | None = None) -> RouteQuery:
    return RouteQuery(
        task.start, task.goal if goal is None else goal, task.start_step, task.fuel, horizon, objective
    )


def validation_goals(plan: FleetPlan) -> dict[str, Cell]:
    """Goals as the validator reads them: parked drones have none (they stay in their last cell)."""
    return {d: g for d, g in plan.goals.items() if d in plan.routes and d not in plan.parked}


def pads_by_distance(world: World, cell: Cell) -> list[Cell]:
    """Every pad, nearest (Chebyshev) first, ties by cell order."""
    return sorted(
        world.stations | world.safe_zones,
        key=lambda p: (max(abs(p[0] - cell[0]), abs(p[1] - cell[1]), abs(p[2] - cell[2])), p),
    )


def park_route(
    world: World, table: FleetTable, task: DroneTask, horizon: int, objective: Objective, max_pads: int = 6
) -> Route | None:
    """A route to the nearest pad the drone can reach and stay on for good, or None.

    Pads are tried nearest first (straight-line Chebyshev distance), at most ``max_pads`` of them, so a
    drone that is blocked everywhere costs a bounded number of searches. A drone already on a free pad
    simply stays (a one-entry route).
    """
    for pad in pads_by_distance(world, task.start)[:max_pads]:
        if pad == task.start:
            fuel = world.fuel.capacity if task.fuel is None else task.fuel
            route: Route | None = Route((RouteStep(task.start_step, task.start, fuel),))
        else:
            route = plan_route(world, task_query(task, horizon, objective, goal=pad), table).route
        if route is not None and table.first_conflict(route, parked=True) is None:
            return route
    return None


def plan_fleet(
    world: World,
    tasks: Sequence[DroneTask],
    *,
    horizon: int = 200,
    objective: Objective = "fuel",
    traffic: Sequence[Traffic] = (),
    now_step: int = 0,
    restarts: int = 3,
    seed: int = 0,
    coordinate: bool = True,
    validate: bool = True,
    park_blocked: bool = True,
) -> FleetPlan:
    """Plan every drone collision-free (vertex, swap, separation, traffic), as cheap as its priority allows.

    Each drone is first planned alone; the drones are then placed in priority order
    (:func:`planner.priorities.priority_key`) against a reservation table of the drones placed before them
    and the traffic. When some drones cannot be placed the placement restarts with them promoted (then
    with seeded shuffles), up to ``restarts`` times, then once more holding every unplaced drone's start;
    the best pass (fewest failures, then least cost) is kept. A drone still not placed is sent to the
    nearest pad it can reach and stay on (``parked``), else reported ``infeasible``.

    Args:
        world: the world as known at planning time.
        tasks: the drones; ids must be unique.
        horizon: every route arrives within this many steps of its start.
        objective: "fuel" or "steps".
        traffic: predicted traffic tracks, blocked with a one-cell buffer.
        now_step: planning happens at this step: tasks starting earlier start here.
        restarts: priority restarts tried when a drone cannot be placed.
        seed: seeds the restart shuffles.
        coordinate: False gives the independent per-drone plans (collisions possible, listed in
            ``problems``).
        validate: run the validator on the result (raise InfeasiblePlan on any finding when coordinated).
        park_blocked: park a drone that cannot be placed (else it is reported infeasible).

    Returns:
        The FleetPlan.

    Raises:
        ValueError: duplicate drone ids or a bad query (start or goal outside the grid, ...).
        InfeasiblePlan: the coordinated plan fails validation (a bug, never expected).
    """
    # Placement lives in planner.priorities, which builds on the types of this module.
    from planner.priorities import initial_order, new_table, place, restart_order

    began = time.perf_counter()
    by_id = _normalise(tasks, now_step)
    planning_ms = {drone: 0.0 for drone in by_id}
    independent: dict[str, Route] = {}
    infeasible: dict[str, Infeasible] = {}
    for drone, task in by_id.items():
        start = time.perf_counter()
        result = plan_route(world, task_query(task, horizon, objective))
        if result.route is not None:
            independent[drone] = result.route
        else:
            infeasible[drone] = result.infeasible or Infeasible("unreachable")
        planning_ms[drone] += (time.perf_counter() - start) * 1000.0
    last_step = max((t.start_step for t in by_id.values()), default=now_step) + horizon
    goals = {drone: task.goal for drone, task in by_id.items()}
    if not coordinate:
        plan = FleetPlan(
            dict(independent),
            goals,
            {},
            infeasible,
            0,
            planning_ms,
            initial_order({d: independent.get(d) for d in by_id}),
            dict(independent),
            tasks=by_id,
            coordinated=False,
        )
        if validate:
            plan.problems = check_plan(
                world, plan, new_table(world, traffic, last_step).traffic_only(), horizon
            )
        plan.elapsed_ms = (time.perf_counter() - began) * 1000.0
        return plan
    order = [d for d in initial_order({d: independent.get(d) for d in by_id}) if d in independent]
    rng = random.Random(seed)
    best = place(world, by_id, independent, order, horizon, objective, traffic, last_step, planning_ms, False)
    passes = 0
    current = best
    while current.failed and passes < restarts:
        passes += 1
        current = place(
            world,
            by_id,
            independent,
            restart_order(current.order, list(current.failed), passes, rng),
            horizon,
            objective,
            traffic,
            last_step,
            planning_ms,
            False,
        )
        if current.score() < best.score():
            best = current
    if best.failed:
        passes += 1
        current = place(
            world,
            by_id,
            independent,
            restart_order(best.order, list(best.failed), 1, rng),
            horizon,
            objective,
            traffic,
            last_step,
            planning_ms,
            True,
        )
        if current.score() < best.score():
            best = current
    parked: dict[str, Cell] = {}
    routes = dict(best.routes)
    for drone in [d for d in best.order if d in best.failed]:
        start = time.perf_counter()
        route = park_route(world, best.table, by_id[drone], horizon, objective) if park_blocked else None
        if route is not None:
            best.table.add_route(drone, route, parked=True)
            routes[drone] = route
            parked[drone] = route.end.cell
        else:
            infeasible[drone] = Infeasible(
                "blocked-by-traffic",
                f"no conflict-free route after {passes} restarts "
                f"({best.failed[drone].reason}: {best.failed[drone].detail}) and no reachable pad to park on",
            )
        planning_ms[drone] += (time.perf_counter() - start) * 1000.0
    for drone in [d for d, why in infeasible.items() if why.reason == "search-budget"]:
        # No route found and none proven impossible within the budget: park it rather than leave it be.
        start = time.perf_counter()
        route = park_route(world, best.table, by_id[drone], horizon, objective) if park_blocked else None
        if route is not None:
            best.table.add_route(drone, route, parked=True)
            routes[drone] = route
            parked[drone] = route.end.cell
            del infeasible[drone]
        planning_ms[drone] += (time.perf_counter() - start) * 1000.0
    final_order = [d for d in best.order if d in routes and d not in parked] + list(parked) + list(infeasible)
    plan = FleetPlan(
        routes,
        goals,
        parked,
        infeasible,
        best.repaired,
        planning_ms,
        final_order,
        independent,
        restarts=passes,
        tasks=by_id,
    )
    if validate:
        problems = check_plan(world, plan, best.table.traffic_only(), horizon)
        if problems:
            raise InfeasiblePlan(problems)
    plan.elapsed_ms = (time.perf_counter() - began) * 1000.0
    return plan


def _normalise(tasks: Sequence[DroneTask], now_step: int) -> dict[str, DroneTask]:
    by_id: dict[str, DroneTask] = {}
    for task in tasks:
        if task.id in by_id:
            raise ValueError(f"duplicate drone id {task.id!r}")
        if task.id.startswith(TRAFFIC_PREFIX) or task.id.startswith("start:"):
            raise ValueError(f"drone id {task.id!r} uses a reserved prefix")
        if task.start_step < now_step:
            task = DroneTask(task.id, task.start, task.goal, now_step, task.fuel)
        by_id[task.id] = task
    return by_id


def check_plan(
    world: World, plan: FleetPlan, traffic: Reservations | None, horizon: int, from_step: int | None = None
) -> list[str]:
    """The validator's findings for ``plan``: each route against its task, then the fleet as a whole.

    Args:
        world: the world the plan must be legal in.
        plan: the plan.
        traffic: traffic holds every route must respect (None: none).
        horizon: steps allowed from each route's start.
        from_step: check only the part of each route from this step on (a replan's future).
    """
    routes: dict[str, Route] = {}
    for drone, full in plan.routes.items():
        tail = route_tail(full, from_step, drone in plan.parked)
        if tail is not None:
            routes[drone] = tail
    problems: list[str] = []
    for drone, route in routes.items():
        task = plan.tasks.get(drone)
        first = route.start
        goal = None if drone in plan.parked else plan.goals.get(drone)
        fuel = first.fuel
        if task is not None and first.step == task.start_step and first.cell == task.start:
            fuel = world.fuel.capacity if task.fuel is None else task.fuel
        problems += [
            f"{drone}: {p}"
            for p in validate_route(
                world,
                route,
                start=first.cell,
                goal=goal,
                start_step=first.step,
                start_fuel=fuel,
                reservations=traffic,
                horizon_step=first.step + horizon if from_step is None else None,
            )
        ]
    problems += validate_fleet(
        world, routes, {d: g for d, g in validation_goals(plan).items() if d in routes}, reservations=traffic
    )
    return problems


def route_tail(route: Route, from_step: int | None, parked: bool = False) -> Route | None:
    """``route`` from ``from_step`` on; None if it landed before; a parked drone's last entry if it parked."""
    if from_step is None or route.start.step >= from_step:
        return route
    index = from_step - route.start.step
    if index >= len(route.steps):
        if not parked:
            return None
        end = route.end
        return Route((RouteStep(from_step, end.cell, end.fuel),))
    first = route.steps[index]
    return Route((RouteStep(first.step, first.cell, first.fuel), *route.steps[index + 1 :]))
