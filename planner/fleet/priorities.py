"""Prioritized placement: the priority rule, one placement pass, and the ways out when a drone does not fit.

Builds on planner.fleet.plan and planner.fleet.table (docs/fleet.md); planner.fleet.coordination.plan_fleet runs the
passes.
"""

from __future__ import annotations

import random
import time
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field, replace

from planner.fleet.plan import DroneTask, route_cost, task_query
from planner.fleet.table import FleetTable, hold_traffic
from planner.missionfile.model import Traffic
from planner.search.astar import plan_route
from planner.world.errors import InfeasiblePlan
from planner.world.grid import World
from planner.world.route import Infeasible, Route
from planner.world.types import Cell, Objective

SLACK_BUCKET = 1.0
"""Fuel slack is compared in whole units: differences below a unit are noise, route length decides then."""


def fuel_slack(route: Route) -> float:
    """The least fuel on board anywhere along ``route``: how close the drone comes to running dry."""
    return min(step.fuel for step in route.steps)


def priority_key(drone: str, independent: Route | None) -> tuple[int, float, int, str]:
    """Sort key of the priority rule: smaller keys are planned first.

    The rule, in order: drones with an independent route before those without (those are infeasible
    anyway); least fuel slack first (a tight drone cannot afford the detour of yielding); then the longest
    independent optimum first (it crosses most of the airspace and has most to lose from a detour);
    then the drone id, so the order is deterministic.

    Args:
        drone: the drone id.
        independent: the drone's independent optimum (planned alone), or None.

    Returns:
        The sort key.
    """
    if independent is None:
        return (1, 0.0, 0, drone)
    slack = float(int(fuel_slack(independent) / SLACK_BUCKET))
    return (0, slack, -independent.length, drone)


def initial_order(independent: Mapping[str, Route | None]) -> list[str]:
    """All drones sorted by :func:`priority_key`."""
    return sorted(independent, key=lambda d: priority_key(d, independent[d]))


def restart_order(order: Sequence[str], failed: Sequence[str], attempt: int, rng: random.Random) -> list[str]:
    """The order for restart number ``attempt`` (1-based) after ``failed`` could not be placed.

    The first restart promotes the failed drones to the front and keeps everyone else's relative order
    (priority-based search's usual repair). Later restarts also shuffle the rest with the seeded ``rng``:
    if promotion alone did not help, the clash lies among the others.

    Args:
        order: the order of the pass that failed.
        failed: the drones that pass could not place, in that pass's order.
        attempt: 1 for the first restart, 2 for the second, ...
        rng: the seeded generator used for the shuffles.

    Returns:
        A permutation of ``order``.
    """
    promoted = list(dict.fromkeys(failed))
    rest = [d for d in order if d not in set(promoted)]
    if attempt > 1:
        rng.shuffle(rest)
    return promoted + rest


MAX_LAUNCH_DELAY = 10
"""Steps a drone that has not launched yet may stay on the ground when its start cell is held at take-off."""


def can_launch(world: World, table: FleetTable, cell: Cell, step: int) -> bool:
    """May a drone take off in ``cell`` at ``step``: open in the world (no storm) and held by nobody?"""
    return world.is_open(cell, step) and table.is_free(cell, step)


def delayed_launch(world: World, table: FleetTable, task: DroneTask, limit: int | None = None) -> DroneTask | None:
    """``task`` taking off at the first step it may (:func:`can_launch`); None if it may already, or not soon.

    Before its start step a drone is on the ground, not in the airspace; when another drone or traffic
    holds its start cell at take-off, waiting on the ground a few steps is the cheapest way out. The later
    take-off must obey the rule the mission loader applies at the start step: not into an active storm.
    """
    if can_launch(world, table, task.start, task.start_step):
        return None
    for delay in range(1, (MAX_LAUNCH_DELAY if limit is None else limit) + 1):
        if can_launch(world, table, task.start, task.start_step + delay):
            return replace(task, start_step=task.start_step + delay)
    return None


@dataclass
class Placement:
    """One placement pass in one priority order: the routes placed, the drones left out, the table."""

    order: list[str]
    table: FleetTable
    routes: dict[str, Route] = field(default_factory=dict)
    failed: dict[str, Infeasible] = field(default_factory=dict)
    repaired: int = 0
    cost: float = 0.0

    def score(self) -> tuple[int, float]:
        return (len(self.failed), self.cost)


def new_table(world: World, traffic: Sequence[Traffic], last_step: int) -> FleetTable:
    table = FleetTable(world.separation)
    hold_traffic(table, world, traffic, last_step)
    return table


def place(
    world: World,
    tasks: Mapping[str, DroneTask],
    independent: Mapping[str, Route],
    order: list[str],
    horizon: int,
    objective: Objective,
    traffic: Sequence[Traffic],
    last_step: int,
    planning_ms: dict[str, float],
    hold_starts: bool,
    expansions: dict[str, int] | None = None,
) -> Placement:
    """Place the drones of ``order`` one by one against the table of those placed before them.

    A drone keeps its independent optimum when that fits the table (it is then also optimal against the
    table, which only removes options); otherwise it is searched again against the table. With
    ``hold_starts`` the start cells of drones not yet placed are held too (revised prioritized planning,
    which makes placement complete on the class of cases in docs/fleet.md). ``expansions[drone]`` (when given)
    gains each search's expansions.
    """
    done = Placement(order, new_table(world, traffic, last_step))
    table = done.table
    if hold_starts:
        for drone in order:
            task = tasks[drone]
            table.add_forever(f"start:{drone}", task.start, task.start_step)
    for drone in order:
        began = time.perf_counter()
        task = tasks[drone]
        if hold_starts:
            table.remove(f"start:{drone}")
        route: Route | None = independent[drone]
        if table.first_conflict(route) is not None:  # type: ignore[arg-type]
            task = delayed_launch(world, table, task) or task
            result = plan_route(world, task_query(task, horizon, objective), table)
            route = result.route
            if expansions is not None:
                expansions[drone] = expansions.get(drone, 0) + result.expansions
            if route is None:
                done.failed[drone] = result.infeasible or Infeasible("blocked-by-traffic")
            elif table.first_conflict(route) is not None:
                raise InfeasiblePlan(
                    [
                        f"{drone}: the search returned a route that breaks the reservations "
                        f"at step {table.first_conflict(route)}"
                    ]
                )
            else:
                done.repaired += 1
        if route is not None:
            table.add_route(drone, route)
            done.routes[drone] = route
            done.cost += route_cost(route, objective)[0]
        planning_ms[drone] += (time.perf_counter() - began) * 1000.0
    return done
