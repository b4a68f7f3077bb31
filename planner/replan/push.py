"""Making room while replanning: lower-priority drones yield to a drone that finds none (docs/fleet.md)."""

from __future__ import annotations

from planner.fleet.plan import DroneTask, FleetPlan, task_query
from planner.fleet.table import FleetTable
from planner.replan.detect import Job, kept_prefix
from planner.search.astar import plan_route
from planner.world.grid import World
from planner.world.route import Route
from planner.world.types import Objective


def push(
    world: World,
    table: FleetTable,
    plan: FleetPlan,
    task: DroneTask,
    routes: dict[str, Route],
    jobs: dict[str, Job],
    rank: dict[str, int],
    now_step: int,
    horizon: int,
    objective: Objective,
) -> tuple[Route | None, list[str]]:
    """Lower-priority drones yield: plan ``task`` ignoring them, then replan those it now clashes with.

    Args:
        world: the world after the changes.
        table: the fleet's reservations (``task``'s drone released); pushed drones keep only their prefix.
        plan: the plan before this replan (who is parked).
        task: the drone that found no room, from its replanning start.
        routes: every drone's current route.
        jobs: the drones being replanned; pushed drones are added.
        rank: priority rank per drone (smaller first).
        now_step: the current step.
        horizon: steps allowed to the goal.
        objective: "fuel" or "steps".

    Returns:
        The route (None if even that fails) and the drones pushed to replan, as few as the route needs:
        only those whose remaining route actually conflicts with it.
    """
    mine = rank.get(task.id, len(rank))
    lower = [
        d
        for d in table.owners()
        if d in routes
        and d not in jobs
        and rank.get(d, len(rank)) > mine
        and (routes[d].end.step >= task.start_step or d in plan.parked)
    ]
    lifted = {d: routes[d] for d in lower}
    for drone in lower:
        table.remove(drone)
    result = plan_route(world, task_query(task, horizon, objective), table)
    for drone, route in lifted.items():
        table.add_route(drone, route, parked=drone in plan.parked)
    if result.route is None:
        return None, []
    mine_table = FleetTable(table.radius)
    mine_table.add_route(task.id, result.route)
    pushed: list[str] = []
    for drone in lower:
        parked = drone in plan.parked
        if mine_table.first_conflict(routes[drone], from_step=task.start_step, parked=parked) is not None:
            keep = max(task.start_step, now_step)
            prefix = kept_prefix(world, routes[drone], parked, now_step, keep, None)
            if prefix is None or mine_table.first_conflict(prefix, from_step=task.start_step) is not None:
                # It would have to leave its route inside the step it is already committed to.
                continue
            jobs[drone] = Job(drone, "conflict", prefix)
            table.remove(drone)
            table.add_route(drone, prefix)
            pushed.append(drone)
    if any(
        mine_table.first_conflict(routes[d], from_step=task.start_step, parked=d in plan.parked) is not None
        for d in lower
        if d not in pushed
    ):
        return None, pushed
    return result.route, pushed
