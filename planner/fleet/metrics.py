"""The paper's Table 1 metrics of a fleet plan, and the report ``groundctl plan`` prints."""

from __future__ import annotations

from dataclasses import dataclass

from planner.fleet.coordination import FleetPlan, route_cost
from planner.world.types import Objective


@dataclass(frozen=True)
class FleetMetrics:
    """Table 1 of the paper, plus what a collision-free fleet plan adds (all over placed drones)."""

    drones: int
    """Drones in the mission."""
    total_planning_s: float
    """Wall time of the whole fleet plan (independent searches, placement, restarts, validation)."""
    average_planning_s: float
    """total_planning_s / drones."""
    average_path_length: float
    """Mean number of actions of the routes flown to a goal."""
    average_optimal_length: float
    """Mean number of actions of the same drones' independent optima (each alone in the world)."""
    optimality_ratio: float
    """Sum of fleet route costs / sum of independent optimum costs (objective units), goal routes only."""
    average_fuel_burned: float
    """Mean fuel burned per placed drone (goal and parked routes)."""
    total_refuels: int
    """Steps on which some tank gained fuel, summed over the fleet."""
    reached_goal: int
    parked: int
    infeasible: int
    conflicts_resolved: int
    restarts: int
    valid: bool
    """The validator's verdict on the whole plan."""
    problems: tuple[str, ...] = ()
    objective: Objective = "fuel"


def compute_metrics(
    plan: FleetPlan, objective: Objective = "fuel", problems: list[str] | None = None
) -> FleetMetrics:
    """Table 1 metrics of ``plan``.

    Args:
        plan: a fleet plan (coordinated or independent).
        objective: the objective the costs are measured in ("fuel": burn, "steps": actions).
        problems: the validator's findings; None takes ``plan.problems``.

    Returns:
        The metrics; averages over an empty set are 0.
    """
    found = list(plan.problems if problems is None else problems)
    goal_routes = {d: r for d, r in plan.routes.items() if d not in plan.parked}
    compared = [d for d in goal_routes if d in plan.independent]
    fleet_cost = sum(route_cost(goal_routes[d], objective)[0] for d in compared)
    alone_cost = sum(route_cost(plan.independent[d], objective)[0] for d in compared)
    drones = len(plan.tasks) or len(plan.routes) + len(plan.infeasible)
    total_s = plan.elapsed_ms / 1000.0

    def mean(values: list[float]) -> float:
        return sum(values) / len(values) if values else 0.0

    return FleetMetrics(
        drones=drones,
        total_planning_s=total_s,
        average_planning_s=total_s / drones if drones else 0.0,
        average_path_length=mean([float(r.length) for r in goal_routes.values()]),
        average_optimal_length=mean([float(plan.independent[d].length) for d in compared]),
        optimality_ratio=fleet_cost / alone_cost if alone_cost else 1.0,
        average_fuel_burned=mean([r.fuel_burned for r in plan.routes.values()]),
        total_refuels=sum(r.refuels for r in plan.routes.values()),
        reached_goal=len(goal_routes),
        parked=len(plan.parked),
        infeasible=len(plan.infeasible),
        conflicts_resolved=plan.conflicts_resolved,
        restarts=plan.restarts,
        valid=not found,
        problems=tuple(found),
        objective=objective,
    )


def format_table1(metrics: FleetMetrics) -> str:
    """The metrics as the paper's two-column table (plain text, one metric per line)."""
    unit = "fuel" if metrics.objective == "fuel" else "steps"
    rows = [
        ("Drones", f"{metrics.drones}"),
        ("Total path planning time", f"{metrics.total_planning_s:.3f} s"),
        ("Average path planning time", f"{metrics.average_planning_s:.4f} s"),
        ("Average path length", f"{metrics.average_path_length:.2f} steps"),
        ("Average optimal length", f"{metrics.average_optimal_length:.2f} steps"),
        (f"Optimality ratio ({unit})", f"{metrics.optimality_ratio:.4f}"),
        ("Average fuel burned", f"{metrics.average_fuel_burned:.2f} units"),
        ("Total number of refuels", f"{metrics.total_refuels}"),
        (
            "Reached goal / parked / infeasible",
            f"{metrics.reached_goal} / {metrics.parked} / {metrics.infeasible}",
        ),
        ("Conflicts resolved", f"{metrics.conflicts_resolved}"),
        ("Priority restarts", f"{metrics.restarts}"),
        ("Validator", "valid" if metrics.valid else f"INVALID ({len(metrics.problems)} problems)"),
    ]
    width = max(len(name) for name, _ in rows)
    lines = [f"{'Metric':<{width}}  Value", f"{'-' * width}  {'-' * 12}"]
    lines += [f"{name:<{width}}  {value}" for name, value in rows]
    lines += [f"  {p}" for p in metrics.problems[:10]]
    return "\n".join(lines)
