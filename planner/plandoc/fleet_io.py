"""Fleet planning for a loaded mission, and its results as a plan document (for ``groundctl plan``)."""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

from planner.fleet.coordination import DroneTask, FleetPlan, plan_fleet
from planner.missionfile.model import Mission, Traffic
from planner.plandoc.document import plan_document
from planner.world.route import Route, RouteResult


def mission_tasks(mission: Mission) -> list[DroneTask]:
    """One task per drone of the mission (full tank at its start step)."""
    return [DroneTask(d.id, d.start, d.goal, d.start_step) for d in mission.drones]


def known_traffic(mission: Mission, step: int = 0) -> list[Traffic]:
    """Traffic the ground station knows of at ``step``: announced traffic events whose notice has come."""
    return [
        e.traffic
        for e in mission.events
        if e.kind == "traffic" and e.traffic is not None and e.announced and e.known_step <= step
    ]


def plan_mission_fleet(mission: Mission, independent: bool = False, **options: Any) -> FleetPlan:
    """Plan the mission's fleet before flight: collision-free by default, per drone with ``independent``.

    The world is the mission's world before any event; announced traffic known at step 0 is avoided; the
    horizon, objective and seed come from the mission's run options. Other timed events are the flight
    controller's business (it feeds them to :class:`planner.replan.replanner.FleetReplanner` when they become known).

    Args:
        mission: the loaded mission.
        independent: plan each drone alone (the core issue's plans; collisions are listed in ``problems``).
        options: passed on to :func:`planner.fleet.coordination.plan_fleet` (``restarts``, ``validate``, ...).

    Returns:
        The FleetPlan.
    """
    run = mission.options
    settings: dict[str, Any] = {
        "horizon": run.horizon,
        "objective": run.objective,
        "seed": run.seed,
        "traffic": known_traffic(mission),
        "coordinate": not independent,
    }
    settings.update(options)
    return plan_fleet(mission.world, mission_tasks(mission), **settings)


def fleet_results(mission: Mission, plan: FleetPlan) -> list[RouteResult | Route | None]:
    """Per mission drone (same order) its route, or the RouteResult saying why it has none."""
    results: list[RouteResult | Route | None] = []
    for drone in mission.drones:
        route = plan.routes.get(drone.id)
        if route is not None:
            results.append(route)
        elif drone.id in plan.infeasible:
            results.append(RouteResult(None, plan.infeasible[drone.id]))
        else:
            results.append(None)
    return results


def fleet_plan_document(
    mission: Mission, plan: FleetPlan, traffic: Sequence[Traffic] | None = None
) -> dict[str, Any]:
    """The plan document of ``plan``; parked drones are marked ``"parked": true`` with ``"parked_at"``.

    A parked route is still ``"status": "planned"`` (readers fly it as is: it ends on the pad). The objective
    and horizon are the plan's (the mission's run options unless the plan was made with others); ``traffic``
    is what the plan avoided (None: the announced traffic known at step 0, as :func:`plan_mission_fleet`).
    """
    doc = plan_document(
        mission,
        mission.drones,
        fleet_results(mission, plan),
        objective=plan.objective,
        horizon=plan.horizon,
        traffic=known_traffic(mission) if traffic is None else traffic,
    )
    for entry in doc["drones"]:
        pad = plan.parked.get(entry["id"])
        if pad is not None:
            entry["parked"] = True
            entry["parked_at"] = [int(v) for v in pad]
    doc["fleet"] = {
        "coordinated": plan.coordinated,
        "conflicts_resolved": plan.conflicts_resolved,
        "restarts": plan.restarts,
        "order": list(plan.order),
        "problems": list(plan.problems),
    }
    return doc
