"""Fleet planning: collision-free routes for many drones by prioritized space-time search (docs/fleet.md).

The pieces live in their own modules and are re-exported here (the public API of fleet planning):
planner.fleet.table (the reservation table), planner.fleet.plan (DroneTask, FleetPlan, check_plan),
planner.fleet.parking (the nearest pad) and planner.fleet.priorities (the priority rule and one placement pass).
"""

from __future__ import annotations

import random
import time
from collections.abc import Callable, Sequence

from planner.fleet.collector import collector_paused
from planner.fleet.parallel import plan_routes
from planner.fleet.parking import pads_by_distance, park_route
from planner.fleet.plan import (
    DroneTask,
    FleetPlan,
    check_plan,
    route_cost,
    route_tail,
    task_query,
    validation_goals,
)
from planner.fleet.priorities import Placement, initial_order, new_table, place, restart_order
from planner.fleet.table import TRAFFIC_BUFFER, TRAFFIC_PREFIX, FleetTable, hold_traffic, traffic_owner
from planner.missionfile.model import Traffic
from planner.search.astar import load_kernels, prepare_heuristic
from planner.world.errors import InfeasiblePlan
from planner.world.grid import World
from planner.world.route import Infeasible, Route
from planner.world.types import Cell, Objective

__all__ = [
    "TRAFFIC_BUFFER",
    "TRAFFIC_PREFIX",
    "DroneTask",
    "FleetPlan",
    "FleetTable",
    "check_plan",
    "hold_traffic",
    "pads_by_distance",
    "park_route",
    "plan_fleet",
    "route_cost",
    "route_tail",
    "task_query",
    "traffic_owner",
    "validation_goals",
]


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
    workers: int = 1,
) -> FleetPlan:
    """Plan every drone collision-free (vertex, swap, separation, traffic), as cheap as its priority allows.

    Each drone is first planned alone; the drones are then placed in priority order
    (:func:`planner.fleet.priorities.priority_key`) against a reservation table of the drones placed before them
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
        workers: processes for the independent optima (planner.fleet.parallel; 1: this one). The placement
            after them is sequential: each drone is searched against the routes placed before it.

    Returns:
        The FleetPlan.

    Raises:
        ValueError: duplicate drone ids or a bad query (start or goal outside the grid, ...).
        InfeasiblePlan: the coordinated plan fails validation (a bug, never expected).
    """
    load_kernels()  # numba's compile or cache load, before the clocks start: it is not planning time
    with collector_paused():  # collections between the searches cost fleet100 1.35 s (planner.fleet.collector)
        return _plan_fleet(
            world, tasks, horizon, objective, traffic, now_step, restarts, seed, coordinate, validate, park_blocked,
            workers,
        )


def _plan_fleet(
    world: World,
    tasks: Sequence[DroneTask],
    horizon: int,
    objective: Objective,
    traffic: Sequence[Traffic],
    now_step: int,
    restarts: int,
    seed: int,
    coordinate: bool,
    validate: bool,
    park_blocked: bool,
    workers: int,
) -> FleetPlan:
    """plan_fleet with the collector paused (see there)."""
    began = time.perf_counter()
    by_id = _normalise(tasks, now_step)
    planning_ms = {drone: 0.0 for drone in by_id}
    expansions = {drone: 0 for drone in by_id}
    independent, infeasible = _plan_alone(world, by_id, horizon, objective, planning_ms, expansions, workers)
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
            horizon=horizon,
            objective=objective,
            expansions=expansions,
        )
        if validate:
            plan.problems = check_plan(
                world, plan, new_table(world, traffic, last_step).traffic_only(), horizon
            )
        plan.elapsed_ms = (time.perf_counter() - began) * 1000.0
        return plan

    def run(order: list[str], hold_starts: bool) -> Placement:
        return place(
            world, by_id, independent, order, horizon, objective, traffic, last_step, planning_ms, hold_starts,
            expansions,
        )

    best, passes = _best_placement(
        run, [d for d in initial_order({d: independent.get(d) for d in by_id}) if d in independent], restarts, seed
    )
    routes = dict(best.routes)
    parked: dict[str, Cell] = {}
    for drone in [d for d in best.order if d in best.failed]:
        if not _park(world, best, by_id[drone], horizon, objective, park_blocked, routes, parked, planning_ms,
                 expansions):
            infeasible[drone] = Infeasible(
                "blocked-by-traffic",
                f"no conflict-free route after {passes} restarts "
                f"({best.failed[drone].reason}: {best.failed[drone].detail}) and no reachable pad to park on",
            )
    for drone in [d for d, why in infeasible.items() if why.reason == "search-budget"]:
        # No route found and none proven impossible within the budget: park it rather than leave it be.
        if _park(world, best, by_id[drone], horizon, objective, park_blocked, routes, parked, planning_ms,
                 expansions):
            del infeasible[drone]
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
        horizon=horizon,
        objective=objective,
        expansions=expansions,
    )
    if validate:
        problems = check_plan(world, plan, best.table.traffic_only(), horizon)
        if problems:
            raise InfeasiblePlan(problems)
    plan.elapsed_ms = (time.perf_counter() - began) * 1000.0
    return plan


def _normalise(tasks: Sequence[DroneTask], now_step: int) -> dict[str, DroneTask]:
    """Tasks by id, checked for duplicates and reserved prefixes, started no earlier than ``now_step``."""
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


def _plan_alone(
    world: World,
    by_id: dict[str, DroneTask],
    horizon: int,
    objective: Objective,
    planning_ms: dict[str, float],
    expansions: dict[str, int],
    workers: int,
) -> tuple[dict[str, Route], dict[str, Infeasible]]:
    """Every drone's independent optimum (alone in the world, no traffic), or why it has none, on ``workers``
    processes (planner.fleet.parallel)."""
    independent: dict[str, Route] = {}
    infeasible: dict[str, Infeasible] = {}
    prepare_heuristic(world, [task_query(task, horizon, objective) for task in by_id.values()])
    # The search takes its start state as given; taking off into a closure is refused here (the mission loader
    # refuses it too, but a task may come from elsewhere or be moved to now_step).
    closed = {d for d, task in by_id.items() if not world.is_open(task.start, task.start_step)}
    searched = [d for d in by_id if d not in closed]
    results = dict(zip(searched, plan_routes(world, [task_query(by_id[d], horizon, objective) for d in searched],
                                             workers), strict=True))
    for drone, task in by_id.items():
        if drone in closed:
            infeasible[drone] = Infeasible(
                "unreachable", f"start {tuple(task.start)} is closed at its start step {task.start_step}"
            )
            continue
        result, ms = results[drone]
        expansions[drone] += result.expansions
        if result.route is not None:
            independent[drone] = result.route
        else:
            infeasible[drone] = result.infeasible or Infeasible("unreachable")
        planning_ms[drone] += ms
    return independent, infeasible


def _best_placement(
    run: Callable[[list[str], bool], Placement], order: list[str], restarts: int, seed: int
) -> tuple[Placement, int]:
    """The best of the placement passes (fewest failures, then least cost) and the passes run after the first.

    ``run(order, hold_starts)`` runs one pass. Restarts promote the failed drones (then shuffle the rest)
    while some fail, up to ``restarts`` times; if the best pass still leaves drones out, one last pass holds
    every unplaced start (revised prioritized planning).
    """
    rng = random.Random(seed)
    best = run(order, False)
    passes = 0
    current = best
    while current.failed and passes < restarts:
        passes += 1
        current = run(restart_order(current.order, list(current.failed), passes, rng), False)
        if current.score() < best.score():
            best = current
    if best.failed:
        passes += 1
        current = run(restart_order(best.order, list(best.failed), 1, rng), True)
        if current.score() < best.score():
            best = current
    return best, passes


def _park(
    world: World,
    best: Placement,
    task: DroneTask,
    horizon: int,
    objective: Objective,
    park_blocked: bool,
    routes: dict[str, Route],
    parked: dict[str, Cell],
    planning_ms: dict[str, float],
    expansions: dict[str, int],
) -> bool:
    """Park ``task``'s drone on the nearest pad it can stay on (holding it in ``best.table``); False if none."""
    start = time.perf_counter()
    route = park_route(world, best.table, task, horizon, objective, expansions=expansions) if park_blocked else None
    if route is not None:
        best.table.add_route(task.id, route, parked=True)
        routes[task.id] = route
        parked[task.id] = route.end.cell
    planning_ms[task.id] += (time.perf_counter() - start) * 1000.0
    return route is not None
