"""What a replanned drone ends up with: its new route held, a pad, its old route, or nothing (docs/fleet.md)."""

from __future__ import annotations

import time
from dataclasses import dataclass, field

from planner.fleet.parking import park_route
from planner.fleet.plan import DroneTask, FleetPlan
from planner.fleet.table import FleetTable
from planner.replan.changes import ChangeSet
from planner.replan.check import still_good
from planner.replan.detect import Job
from planner.search.astar import search_budget
from planner.world.grid import World
from planner.world.route import Infeasible, Route
from planner.world.types import Cell, Objective

PARK_BUDGET = 3_000
"""Expansions per search for a parking pad while replanning (the pads tried are the nearest ones)."""


@dataclass
class ReplanPass:
    """What one replan builds up while it serves its jobs (the new plan's mutable parts)."""

    routes: dict[str, Route]
    goals: dict[str, Cell]
    parked: dict[str, Cell]
    infeasible: dict[str, Infeasible]
    planning_ms: dict[str, float]
    conflicts: int
    replanned: dict[str, str] = field(default_factory=dict)
    newly_parked: dict[str, Cell] = field(default_factory=dict)
    failed: dict[str, Infeasible] = field(default_factory=dict)
    search_ms: float = 0.0
    """Wall time inside searches so far."""
    found: ChangeSet | None = None
    track: FleetTable | None = None
    """The new traffic's holds alone."""
    repaired: list[str] = field(default_factory=list)
    rescued: list[str] = field(default_factory=list)


def settle(
    world: World,
    table: FleetTable,
    plan: FleetPlan,
    job: Job,
    task: DroneTask,
    route: Route | None,
    why: Infeasible | None,
    state: ReplanPass,
    now_step: int,
    horizon: int,
    objective: Objective,
) -> Route | None:
    """Hold the drone's new route (prefix + ``route``), else park it, else keep its old route if it may.

    Args:
        world: the world after the changes.
        table: the fleet's reservations (the drone released; its new holding is added here).
        plan: the plan before this replan.
        job: the drone's job (its kept prefix).
        task: the drone from its replanning start.
        route: the new route from that start, or None when the search found none.
        why: the search's reason when it found none.
        state: the replan's state (parked, infeasible, failed, goals are updated).
        now_step: the current step.
        horizon: steps allowed to a pad.
        objective: "fuel" or "steps".

    Returns:
        What the drone flies now; None: nothing (reported in ``state.failed``).
    """
    drone = job.drone
    start = job.prefix.end
    if route is not None:
        merged = Route((*job.prefix.steps, *route.steps[1:]))
        table.add_route(drone, merged)
        state.parked.pop(drone, None)
        state.infeasible.pop(drone, None)
        return merged
    searching = time.perf_counter()
    with search_budget(PARK_BUDGET):  # up to six pads are tried: each must be quick
        stay = park_route(world, table, task, horizon, objective)
    state.search_ms += (time.perf_counter() - searching) * 1000.0
    if stay is not None:
        merged = Route((*job.prefix.steps, *stay.steps[1:]))
        table.add_route(drone, merged, parked=True)
        state.parked[drone] = state.newly_parked[drone] = merged.end.cell
        state.infeasible.pop(drone, None)
        return merged
    why = why or Infeasible("blocked-by-traffic")
    if still_good(world, plan, table, drone, now_step, job.reason):
        # A new goal or an operator's replan that cannot be served: fly on as before.
        kept = plan.routes[drone]
        state.goals[drone] = plan.goals[drone]
        table.add_route(drone, kept, parked=drone in state.parked)
        state.failed[drone] = Infeasible(
            why.reason, f"replanning at step {start.step}: {why.detail}; kept its previous route"
        )
        return kept
    state.failed[drone] = state.infeasible[drone] = Infeasible(
        why.reason, f"replanning at step {start.step}: {why.detail}; no reachable pad"
    )
    state.parked.pop(drone, None)
    return None
