"""The fleet plan's types (DroneTask, FleetPlan), its cost measure and its check by the validator."""

from __future__ import annotations

from collections.abc import Collection
from dataclasses import dataclass, field

from planner.search.reservations import Reservations
from planner.search.validate import FUEL_TOLERANCE, validate_fleet
from planner.world.grid import World
from planner.world.route import Infeasible, Route, RouteQuery, RouteStep
from planner.world.types import Cell, Objective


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
    horizon: int | None = None
    """Steps each route had from its first entry to arrive (None: not recorded)."""
    objective: Objective | None = None
    """What the routes minimise (None: not recorded)."""
    expansions: dict[str, int] = field(default_factory=dict)
    """Search expansions spent on each drone (over all passes, parking included; empty: not recorded)."""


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


def check_plan(
    world: World,
    plan: FleetPlan,
    traffic: Reservations | None,
    horizon: int,
    from_step: int | None = None,
    airborne: Collection[str] = (),
) -> list[str]:
    """The validator's findings for ``plan``: each route against its task, then the fleet as a whole.

    Every transition is checked once, by :func:`planner.search.validate.validate_fleet` (each route against the world
    and the traffic, then collisions, swaps and separation); the task adds its start fuel and the horizon.

    Args:
        world: the world the plan must be legal in.
        plan: the plan.
        traffic: traffic holds every route must respect (None: none).
        horizon: steps allowed from each route's start.
        from_step: check only the part of each route from this step on (a replan's future); a route that
            starts at or before it is in flight, so its first entry is not checked as a take-off.
        airborne: drones in flight whose route starts later (replanned from a predicted state off their route).
    """
    routes: dict[str, Route] = {}
    in_flight: set[str] = set()  # a replan's present cannot change: a take-off at from_step is not checked again
    for drone, full in plan.routes.items():
        tail = route_tail(full, from_step, drone in plan.parked)
        if tail is not None:
            routes[drone] = tail
            if drone in airborne or (from_step is not None and full.start.step <= from_step):
                in_flight.add(drone)
    problems: list[str] = []
    for drone, route in routes.items():
        # What only the task knows (validate_fleet reads each route's start from its own first entry): the
        # fuel it took off with, and the horizon. Everything else is validate_fleet's, once per route. A launch
        # delayed on the ground takes off later with the same fuel.
        task = plan.tasks.get(drone)
        first = route.start
        if task is not None and drone not in in_flight and first.step >= task.start_step and first.cell == task.start:
            fuel = world.fuel.capacity if task.fuel is None else task.fuel
            if abs(first.fuel - fuel) > FUEL_TOLERANCE and not first.fuel == fuel:
                problems.append(f"{drone}: starts with fuel {first.fuel}, expected {fuel}")
        if from_step is None and route.end.step > first.step + horizon:
            problems.append(f"{drone}: ends at step {route.end.step}, after the horizon step {first.step + horizon}")
    problems += validate_fleet(
        world,
        routes,
        {d: g for d, g in validation_goals(plan).items() if d in routes},
        reservations=traffic,
        in_flight=in_flight,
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
