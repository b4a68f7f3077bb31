"""Route repair: rejoin the old route just past a change instead of searching to the goal (docs/fleet.md).

When the old route is an optimum whose options the change only removed (a closure or traffic, never a wind
change), its remaining cost from the replanning start is a lower bound on any new route from there. A short
search to a cell of the old route a few steps past the break, rejoining it at the very step the old route
is there, plus the old route's unchanged rest, is then accepted when its whole-route cost is within
``REPAIR_SLACK`` of that bound, hence of the optimum; otherwise the caller runs the full search.
"""

from __future__ import annotations

from dataclasses import dataclass

from planner.fleet.plan import DroneTask, FleetPlan, route_cost
from planner.fleet.table import FleetTable
from planner.replan.changes import ChangeSet
from planner.replan.detect import Job, first_touch
from planner.search.astar import plan_route
from planner.world.cost import transition
from planner.world.grid import World
from planner.world.route import Route, RouteQuery, RouteStep
from planner.world.types import Cell, Objective

REPAIR_SLACK = 0.02
"""A repaired route is kept when its whole-route cost (objective's first component) is at most this much
above the lower bound (relative): the same bound as the fleet's optimality target."""

REJOIN_AFTER = (2, 3)
"""Steps past the broken transition's step at which rejoining the old route is tried, in order."""

RESCUE_REJOIN_AFTER = (2, 3, 4, 6)
"""The same for a rescue (the search found no route): more tries, since the alternative is no route."""


@dataclass(frozen=True)
class Repair:
    """A repaired continuation and how it compares with the lower bound."""

    route: Route
    """From the replanning start (first entry) to the goal."""
    cost: float
    """Whole-route cost (kept prefix included) in the objective's first component."""
    bound: float
    """The lower bound on any whole route with the same prefix."""


def repairable(plan: FleetPlan, drone: str, old: Route, reason: str, break_step: int | None) -> bool:
    """Whether ``old`` bounds ``drone``'s new routes from below, so a repair can be proven near-optimal.

    True for a drone flying its independent optimum (the optimum alone in the plan's world: a lower bound
    under any reservations), not parked, whose route a closure or traffic broke at a known step. The caller
    also checks that every change since the plan only removed options.
    """
    return (
        reason in ("closure", "traffic")
        and break_step is not None
        and drone not in plan.parked
        and old == plan.independent.get(drone)
    )


def repair(
    world: World,
    table: FleetTable,
    old: Route,
    prefix: Route,
    goal: Cell,
    break_step: int,
    found: ChangeSet,
    track: FleetTable,
    now_step: int,
    objective: Objective,
    slack: float | None = REPAIR_SLACK,
) -> Repair | None:
    """The old route with a short detour that rejoins it, if provably within ``slack`` of the optimum.

    With ``slack`` None (a rescue, when the search to the goal found no route) any legal rejoin is taken,
    with no bound, and more rejoin steps are tried (RESCUE_REJOIN_AFTER).

    For a bound the caller vouches that ``old`` is optimal from its start in a world and against reservations that offer
    at least every option the present ones do (see FleetReplanner: a drone flying its independent optimum
    after closures and traffic only). Then by optimality of subpaths the old remaining cost from the
    replanning start is a lower bound on every route from there arriving by the old route's deadline.

    Args:
        world: the world after the changes.
        table: everyone else's reservations (the drone's own released; its start excused by the caller).
        old: the drone's route before the change.
        prefix: the part kept (a prefix of ``old``); its last entry is the replanning start.
        goal: the drone's goal (the end of ``old``).
        break_step: the step of the first transition of ``old`` the change alters.
        found: the changes.
        track: the new traffic's holds alone.
        now_step: the current step.
        objective: "fuel" or "steps".
        slack: the relative gap to the bound accepted (None: any).

    Returns:
        The repair, or None (no rejoin found, or not provably good enough): then search in full.
    """
    start = prefix.end
    first = start.step - old.start.step
    if not 0 <= first < len(old.steps) - 1 or old.steps[first] != start or old.end.cell != goal:
        return None
    kept = route_cost(Route(prefix.steps), objective)[0]
    # The old rest from the start on; the start entry's own burn (arriving there) is in ``kept`` already.
    rest_start = RouteStep(start.step, start.cell, start.fuel)
    bound = kept + route_cost(Route((rest_start, *old.steps[first + 1 :])), objective)[0]
    for after in REJOIN_AFTER if slack is not None else RESCUE_REJOIN_AFTER:
        join = break_step + after - old.start.step
        if join >= len(old.steps) - 1:
            return None  # rejoining at the goal is the full search
        target = old.steps[join]
        rest = Route(old.steps[join:])
        if first_touch(world, rest, now_step, found.closures, found.wind_from, track, False) is not None:
            continue
        if table.first_conflict(rest) is not None:
            continue
        query = RouteQuery(start.cell, target.cell, start.step, start.fuel, target.step - start.step, objective)
        detour = plan_route(world, query, table).route
        if detour is None or detour.end.step != target.step or detour.end.fuel < target.fuel:
            continue  # early (it cannot wait there), late, or with less fuel than the old route had there
        if any(entry.cell == goal for entry in detour.steps):
            continue  # it would land at the goal on the way
        steps = _replay(world, detour, old.steps[join + 1 :])
        if steps is None:
            continue
        candidate = Route(steps)
        cost = kept + route_cost(candidate, objective)[0]
        if slack is None or cost <= bound * (1.0 + slack) + 1e-9:
            return Repair(candidate, cost, bound)
    return None


def rejoin(
    world: World,
    table: FleetTable,
    old: Route,
    job: Job,
    task: DroneTask,
    found: ChangeSet | None,
    track: FleetTable | None,
    now_step: int,
    objective: Objective,
    slack: float | None = REPAIR_SLACK,
) -> Route | None:
    """:func:`repair` for a replanner's job: the repaired route from the job's start, or None.

    None also when the job does not continue ``old`` (no break step known, or a delayed launch moved its
    start).
    """
    if job.break_step is None or found is None or track is None or task.start_step != job.prefix.end.step:
        return None
    fixed = repair(
        world, table, old, job.prefix, task.goal, job.break_step, found, track, now_step, objective, slack
    )
    return None if fixed is None else fixed.route


def _replay(world: World, head: Route, tail: tuple[RouteStep, ...]) -> tuple[RouteStep, ...] | None:
    """``head`` continued by ``tail``'s actions from ``head``'s end, by the one transition function.

    ``head`` ends where and when ``tail`` starts, with at least the fuel the old route had there, so every
    transition stays legal; the fuel figures are recomputed (more fuel on board changes them).
    """
    steps = list(head.steps)
    for entry in tail:
        last = steps[-1]
        moved = transition(world, last.cell, last.fuel, last.step, entry.action)  # type: ignore[arg-type]
        if isinstance(moved, str) or moved.cell != entry.cell:
            return None
        steps.append(RouteStep(moved.step, moved.cell, moved.fuel, entry.action, moved.outcome.wind,
                               moved.outcome.burn))
    return tuple(steps)
