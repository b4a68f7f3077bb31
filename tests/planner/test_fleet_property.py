"""Property tests: every fleet plan and every replan on random small multi-drone worlds is valid."""

from __future__ import annotations

import numpy as np
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from planner.fleet.coordination import DroneTask, FleetPlan, check_plan, plan_fleet, route_cost, validation_goals
from planner.fleet.table import FleetTable
from planner.missionfile.model import Traffic
from planner.replan.replanner import (
    Change,
    ClosureChange,
    FleetReplanner,
    GoalChange,
    StateChange,
    TrafficChange,
    WindChange,
)
from planner.search.validate import validate_fleet
from planner.world.grid import Closure, World
from planner.world.route import INFEASIBLE_REASONS, Route, RouteStep
from planner.world.types import MOVES, Cell
from planner.world.wind import WindEpoch
from tests.planner.worlds import random_world

SETTINGS = settings(
    max_examples=100, deadline=None, derandomize=True, suppress_health_check=[HealthCheck.too_slow]
)


def fleet_case(seed: int, drones: int, separation: int) -> tuple[World, list[DroneTask], int]:
    world = random_world(seed, min_size=(4, 4, 2), max_size=(6, 6, 3), capacity_range=(4, 9))
    if separation:
        from dataclasses import replace

        world = replace(world, separation=1)
    rng = np.random.default_rng(seed + 31)
    free = [Cell(*map(int, c)) for c in np.argwhere(~world.blocked)]
    picks = [free[int(i)] for i in rng.choice(len(free), size=min(len(free), 2 * drones), replace=False)]
    count = len(picks) // 2
    tasks = [DroneTask(f"d{i}", picks[i], picks[count + i], int(rng.integers(0, 3))) for i in range(count)]
    return world, tasks, int(rng.integers(8, 20))


def assert_plan_sound(world: World, tasks: list[DroneTask], plan: FleetPlan) -> None:
    ids = {t.id for t in tasks}
    assert set(plan.routes) | set(plan.infeasible) == ids
    assert not set(plan.routes) & set(plan.infeasible)
    assert validate_fleet(world, plan.routes, validation_goals(plan)) == []
    for drone, pad in plan.parked.items():
        assert plan.routes[drone].end.cell == pad and world.is_pad(pad)
    for drone, route in plan.routes.items():
        if drone not in plan.parked:
            assert route.end.cell == plan.goals[drone]
    for why in plan.infeasible.values():
        assert why.reason in INFEASIBLE_REASONS


@SETTINGS
@given(seed=st.integers(0, 10_000), drones=st.integers(2, 5), separation=st.sampled_from([0, 0, 1]))
def test_fleet_plans_on_random_worlds_are_valid(seed: int, drones: int, separation: int) -> None:
    world, tasks, horizon = fleet_case(seed, drones, separation)
    plan = plan_fleet(world, tasks, horizon=horizon)
    assert_plan_sound(world, tasks, plan)
    placed = [d for d in plan.order if d in plan.routes and d not in plan.parked]
    if placed and placed[0] == plan.order[0] and plan.restarts == 0:
        # The top-priority drone of a plain pass yields to nobody: it flies an optimum. (The last resort
        # pass holds every unplaced start, which can cost even the first drone a detour.)
        first = placed[0]
        assert route_cost(plan.routes[first], "fuel") == route_cost(plan.independent[first], "fuel")


def random_change(world: World, plan: FleetPlan, rng: np.random.Generator, now: int) -> Change:
    free = [Cell(*map(int, c)) for c in np.argwhere(~world.blocked)]
    kind = int(rng.integers(0, 5))
    drones = sorted(plan.routes) or ["d0"]
    if kind == 0:
        cells = frozenset(free[int(i)] for i in rng.choice(len(free), size=min(3, len(free)), replace=False))
        return ClosureChange(Closure(now + 1 + int(rng.integers(0, 3)), None, cells))
    if kind == 1:
        field = rng.integers(-1, 2, size=(*world.size, 3)).astype(np.int8)
        field[rng.random(world.size) < 0.6] = 0
        return WindChange(WindEpoch(now + int(rng.integers(0, 3)), field))
    if kind == 2:
        start = free[int(rng.integers(len(free)))]
        velocity = tuple(int(v) for v in rng.integers(-1, 2, size=3))
        return TrafficChange(Traffic("T", 7, start, velocity, now, now + 12))  # type: ignore[arg-type]
    drone = drones[int(rng.integers(len(drones)))]
    if kind == 3:
        return GoalChange(drone, free[int(rng.integers(len(free)))])
    route = plan.routes.get(drone)
    step = now if route is None else max(now, route.start.step)
    return StateChange(drone, free[int(rng.integers(len(free)))], float(rng.integers(1, 5)), step)


@SETTINGS
@given(
    seed=st.integers(0, 10_000),
    drones=st.integers(2, 4),
    lead=st.integers(0, 3),
    validation=st.sampled_from(["full", "incremental"]),
)
def test_replans_on_random_worlds_stay_valid_and_touch_only_what_changed(
    seed: int, drones: int, lead: int, validation: str
) -> None:
    world, tasks, horizon = fleet_case(seed, drones, 0)
    plan = plan_fleet(world, tasks, horizon=horizon)
    rng = np.random.default_rng(seed + 99)
    now = int(rng.integers(0, 4))
    replanner = FleetReplanner(world, plan, horizon=horizon, validation=validation)
    change = random_change(world, plan, rng, now)
    result = replanner.apply([change], now_step=now, lead_steps=lead)  # validates internally, raises if not
    new = result.plan
    for drone, route in plan.routes.items():
        if drone not in result.replanned:
            assert new.routes[drone] is route
        elif drone in new.routes and result.replanned[drone] != "deviation":
            # The already-flown part (up to now) is never rewritten.
            assert all(
                new.routes[drone].cell_at(s) == route.cell_at(s) for s in range(route.start.step, now + 1)
            )
    for drone in result.failed:
        # A drone that could not be replanned either keeps its old route (still valid) or loses it.
        assert drone not in new.routes or new.routes[drone] is plan.routes[drone]
    for drone, pad in result.parked.items():
        assert new.routes[drone].end.cell == pad and result.world.is_pad(pad)


@settings(max_examples=60, deadline=None, derandomize=True, suppress_health_check=[HealthCheck.too_slow])
@given(seed=st.integers(0, 10_000), drones=st.integers(2, 4), lead=st.integers(0, 3))
def test_replans_with_route_repair_stay_valid(seed: int, drones: int, lead: int) -> None:
    world, tasks, horizon = fleet_case(seed, drones, 0)
    plan = plan_fleet(world, tasks, horizon=horizon)
    rng = np.random.default_rng(seed + 7)
    replanner = FleetReplanner(world, plan, horizon=horizon, validation="incremental", repair=True)
    for now in (0, 2):  # two changes in a row: the second sees the first's routes
        result = replanner.apply([random_change(replanner.world, replanner.plan, rng, now)], now, lead)
        assert set(result.repaired) <= set(result.replanned) and set(result.rescued) <= set(result.replanned)
        for drone in result.repaired:
            assert result.plan.routes[drone].end.cell == result.plan.goals[drone]
    # The future after the present (a deviation may put a drone next to another at step 2: a note, not a plan).
    assert check_plan(replanner.world, replanner.plan, None, horizon, from_step=3) == []


def random_flight(world: World, rng: np.random.Generator, now: int, steps: int) -> tuple[RouteStep, ...]:
    """A vehicle's flight from now: a random walk (hovering or one move a step) through free cells."""
    free = [Cell(*map(int, c)) for c in np.argwhere(~world.blocked)]
    cell = free[int(rng.integers(len(free)))]
    fuel = world.fuel.capacity
    flight = [RouteStep(now, cell, fuel)]
    for step in range(now + 1, now + steps + 1):
        move = MOVES[int(rng.integers(len(MOVES)))]
        nxt = Cell(cell[0] + move[0], cell[1] + move[1], cell[2] + move[2])
        if rng.random() < 0.7 and world.in_bounds(nxt) and not world.is_obstacle(nxt):
            cell = nxt
        flight.append(RouteStep(step, cell, fuel))
    return tuple(flight)


@SETTINGS
@given(seed=st.integers(0, 10_000), drones=st.integers(2, 4), lead=st.integers(1, 4))
def test_nobody_is_routed_through_a_deviating_drones_flight(seed: int, drones: int, lead: int) -> None:
    world, tasks, horizon = fleet_case(seed, drones, 0)
    plan = plan_fleet(world, tasks, horizon=horizon)
    rng = np.random.default_rng(seed + 5)
    now = int(rng.integers(0, 3))
    deviating = sorted(plan.routes)[int(rng.integers(len(plan.routes)))] if plan.routes else "d0"
    flight = random_flight(world, rng, now, lead)
    end = flight[-1]
    replanner = FleetReplanner(world, plan, horizon=horizon, validation="incremental")
    result = replanner.apply([StateChange(deviating, end.cell, end.fuel, end.step, flown=flight)], now, lead)
    held = FleetTable(world.separation)
    held.add_route("flown", Route(flight))
    for drone, route in result.plan.routes.items():
        if drone != deviating:
            assert held.first_conflict(route, from_step=now + 1) is None, (drone, flight, route)
        if drone not in result.replanned:
            assert route is plan.routes[drone]
