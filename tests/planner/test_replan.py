"""Incremental replanning: each kind of change, the kept prefix, untouched routes, parking, pushes."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

import planner.replan.replanner as replan_module
from planner.fleet.coordination import DroneTask, FleetPlan, check_plan, plan_fleet
from planner.missionfile.model import Traffic
from planner.replan.replanner import (
    ClosureChange,
    FleetReplanner,
    GoalChange,
    ReplanAll,
    StateChange,
    TrafficChange,
    WindChange,
    goal_closed_for_good,
)
from planner.world.cost import transition
from planner.world.grid import Closure, World, empty_world
from planner.world.route import Route, RouteStep
from planner.world.types import Cell
from planner.world.wind import WindEpoch, field_from_cells


def C(x: int, y: int, z: int = 0) -> Cell:
    return Cell(x, y, z)


def lanes() -> tuple[World, FleetPlan]:
    """Three drones on walled east-bound lanes (y 0-1, 3-4, 6-7) of a 10x8x2 world, a safe pad in lane b."""
    blocked = np.zeros((10, 8, 2), dtype=bool)
    blocked[:, [2, 5], :] = True
    world = World(size=(10, 8, 2), blocked=blocked, safe_zones=frozenset({C(0, 4)}))
    tasks = [
        DroneTask("a", C(0, 0), C(9, 0)),
        DroneTask("b", C(0, 3), C(9, 3)),
        DroneTask("c", C(0, 6), C(9, 6)),
    ]
    plan = plan_fleet(world, tasks)
    assert plan.conflicts_resolved == 0
    return world, plan


def kept(old: Route, new: Route, upto: int) -> bool:
    return all(old.cell_at(s) == new.cell_at(s) for s in range(old.start.step, upto + 1))


def assert_future_valid(result_world: World, plan: FleetPlan, now: int) -> None:
    assert check_plan(result_world, plan, None, 200, from_step=now) == []


@pytest.mark.parametrize("validation", ["full", "incremental"])
def test_closure_replans_only_the_drone_it_blocks_and_keeps_the_lead(validation: str) -> None:
    world, plan = lanes()
    replanner = FleetReplanner(world, plan, validation=validation)
    wall = Closure(4, None, frozenset({C(6, 0, 0), C(6, 0, 1), C(6, 1, 0)}), "obstacle")
    result = replanner.apply([ClosureChange(wall)], now_step=2, lead_steps=2)
    assert result.replanned == {"a": "closure"}
    assert result.plan.routes["b"] is plan.routes["b"] and result.plan.routes["c"] is plan.routes["c"]
    new = result.plan.routes["a"]
    assert kept(plan.routes["a"], new, 4)
    assert all(entry.cell not in wall.cells for entry in new.steps if entry.step >= 4)
    assert new.end.cell == C(9, 0)
    assert_future_valid(result.world, result.plan, 2)
    assert replanner.plan is result.plan and replanner.world is result.world


def test_wind_change_replans_the_routes_whose_transitions_change() -> None:
    world, plan = lanes()
    size = world.size
    # A headwind over the middle of lane b only, from step 3 on.
    field = field_from_cells(
        size, [(x, y, z, -1, 0, 0) for x in range(3, 8) for y in (3, 4) for z in range(2)]
    )
    result = FleetReplanner(world, plan).apply([WindChange(WindEpoch(3, field))], now_step=1, lead_steps=2)
    assert result.replanned == {"b": "wind"}
    assert result.plan.routes["a"] is plan.routes["a"]
    assert kept(plan.routes["b"], result.plan.routes["b"], 3)
    assert result.world.wind_at(C(4, 3), 5) == (-1, 0, 0)
    assert_future_valid(result.world, result.plan, 1)


def test_traffic_pushes_the_crossed_drone_off_the_track() -> None:
    world, plan = lanes()
    crossing = Traffic("N9", 0x99, C(5, 7, 0), (0, -1, 0), 0, 30)
    result = FleetReplanner(world, plan).apply([TrafficChange(crossing)], now_step=0, lead_steps=1)
    assert "b" in result.replanned and result.replanned["b"] == "traffic"
    for drone, route in result.plan.routes.items():
        for entry in route.steps:
            seen = crossing.cell_at(entry.step)
            if seen is not None and world.in_bounds(seen):  # off the grid it has left the airspace
                assert max(abs(entry.cell[i] - seen[i]) for i in range(3)) >= 2, (drone, entry, seen)


def test_goal_change_reroutes_from_the_lead_step() -> None:
    world, plan = lanes()
    result = FleetReplanner(world, plan).apply([GoalChange("c", C(5, 7, 1))], now_step=2, lead_steps=2)
    assert result.replanned == {"c": "goal"}
    route = result.plan.routes["c"]
    assert route.end.cell == C(5, 7, 1) and result.plan.goals["c"] == C(5, 7, 1)
    assert kept(plan.routes["c"], route, 4)
    assert_future_valid(result.world, result.plan, 2)


def test_observed_deviation_replans_from_the_observed_state() -> None:
    world, plan = lanes()
    seen = StateChange("a", C(3, 1, 1), 15.0, 3)
    result = FleetReplanner(world, plan).apply([seen], now_step=3)
    assert result.replanned == {"a": "deviation"}
    route = result.plan.routes["a"]
    assert (route.start.step, route.start.cell, route.start.fuel) == (3, C(3, 1, 1), 15.0)
    assert route.end.cell == C(9, 0)
    assert_future_valid(result.world, result.plan, 3)


def test_unreachable_goal_sends_the_drone_to_the_nearest_pad() -> None:
    world, plan = lanes()
    around = frozenset({C(8, 3, 0), C(8, 3, 1), C(8, 4, 0), C(8, 4, 1), C(9, 4, 0), C(9, 4, 1), C(9, 3, 1)})
    result = FleetReplanner(world, plan).apply([ClosureChange(Closure(3, None, around))], now_step=1)
    assert result.parked == {"b": C(0, 4)}
    assert result.plan.parked["b"] == C(0, 4) and result.plan.routes["b"].end.cell == C(0, 4)
    assert not result.failed
    assert_future_valid(result.world, result.plan, 1)


def test_replan_all_keeps_the_fleet_valid_and_changes_nothing_in_a_calm_world() -> None:
    world, plan = lanes()
    result = FleetReplanner(world, plan).apply([ReplanAll()], now_step=3)
    assert set(result.replanned) == {"a", "b", "c"}
    for drone in "abc":
        assert result.plan.routes[drone].cell_at(9) == plan.routes[drone].cell_at(9)


def straight(world: World, start: Cell, move: tuple[int, int, int], count: int) -> Route:
    """A route of ``count`` equal moves from ``start`` at step 0, entries computed by planner.world.cost."""
    steps = [RouteStep(0, start, world.fuel.capacity)]
    for _ in range(count):
        last = steps[-1]
        moved = transition(world, last.cell, last.fuel, last.step, move)
        assert not isinstance(moved, str)
        steps.append(
            RouteStep(moved.step, moved.cell, moved.fuel, move, moved.outcome.wind, moved.outcome.burn)
        )
    return Route(tuple(steps))


def test_drone_that_cannot_find_room_pushes_a_lower_priority_drone() -> None:
    # Two lanes of a 6x2x1 world flown side by side; a closure takes a's lane at x = 3, and the tight
    # horizon leaves a one way round: through (3, 1) at step 3, where b is planned. b has slack to yield.
    world = empty_world((6, 2, 1))
    routes = {"a": straight(world, C(0, 0), (1, 0, 0), 5), "b": straight(world, C(0, 1), (1, 0, 0), 4)}
    goals = {"a": C(5, 0), "b": C(4, 1)}
    tasks = {d: DroneTask(d, routes[d].start.cell, goals[d]) for d in routes}
    plan = FleetPlan(routes, goals, {}, {}, 0, {"a": 0.0, "b": 0.0}, ["a", "b"], dict(routes), tasks=tasks)
    replanner = FleetReplanner(world, plan, horizon=3)
    result = replanner.apply(
        [ClosureChange(Closure(3, None, frozenset({C(3, 0)})))], now_step=2, lead_steps=0
    )
    assert result.replanned == {"a": "closure", "b": "conflict"}
    assert result.plan.routes["a"].cell_at(3) == C(3, 1)
    assert result.plan.routes["b"].end.cell == C(4, 1) and result.plan.routes["b"].end.step <= 5
    assert result.plan.conflicts_resolved == 1
    assert_future_valid(result.world, result.plan, 2)


def test_landed_drone_cannot_take_a_new_goal() -> None:
    world, plan = lanes()
    late = max(r.end.step for r in plan.routes.values()) + 1
    result = FleetReplanner(world, plan).apply([GoalChange("a", C(1, 1))], now_step=late)
    assert "a" in result.failed and result.plan.routes["a"] is plan.routes["a"]


def test_unknown_validation_mode_is_rejected() -> None:
    world, plan = lanes()
    with pytest.raises(ValueError):
        FleetReplanner(world, plan, validation="none")


def test_the_replanner_accepts_a_numpy_field_epoch_in_the_past_of_the_plan() -> None:
    world, plan = lanes()
    field = np.zeros((*world.size, 3), dtype=np.int8)
    field[:, 6:8, :, 0] = -1  # a headwind over all of lane c
    result = FleetReplanner(world, plan).apply([WindChange(WindEpoch(0, field))], now_step=2)
    assert "c" in result.replanned and result.plan.routes["a"] is plan.routes["a"]
    assert_future_valid(result.world, result.plan, 2)


def test_goal_closed_for_good_is_parked_without_a_search(monkeypatch: pytest.MonkeyPatch) -> None:
    world, plan = lanes()
    calls: list[object] = []
    real = replan_module.plan_route

    def counting(*args: object, **kwargs: object) -> object:
        calls.append(args[1])
        return real(*args, **kwargs)  # type: ignore[arg-type]

    monkeypatch.setattr(replan_module, "plan_route", counting)
    result = FleetReplanner(world, plan).apply(
        [ClosureChange(Closure(4, None, frozenset({C(9, 3)})))], now_step=1
    )
    assert result.parked == {"b": C(0, 4)}
    assert all(getattr(q, "goal", None) != C(9, 3) for q in calls), "no search towards a goal closed for good"
    assert goal_closed_for_good(result.world, C(8, 3), 20, C(9, 3)) is not None
    assert goal_closed_for_good(result.world, C(6, 3), 0, C(9, 3)) is None  # it could land before step 4


def crossing() -> tuple[World, FleetPlan]:
    """a flies east along y=5, b north along x=5 of a flat 10x10x1 world (they cross at (5, 5))."""
    world = empty_world((10, 10, 1))
    plan = plan_fleet(world, [DroneTask("a", C(0, 5), C(9, 5)), DroneTask("b", C(5, 0), C(5, 9))])
    return world, plan


def hover(cell: Cell, steps: range, fuel: float) -> tuple[RouteStep, ...]:
    return tuple(RouteStep(s, cell, fuel) for s in steps)


def test_a_deviating_drones_flight_is_held_and_whoever_meets_it_is_replanned_before_the_meeting() -> None:
    world, plan = crossing()
    b = plan.routes["b"]
    met = b.cell_at(4)
    assert met is not None
    # a hovers (off any pad) in the cell b is planned through at step 4, from step 2 until its replan starts.
    flight = hover(met, range(2, 7), 12.0)
    replanner = FleetReplanner(world, plan, validation="incremental")
    result = replanner.apply([StateChange("a", met, 12.0, 6, flown=flight)], now_step=2, lead_steps=4)
    assert result.replanned == {"a": "deviation", "b": "conflict"}
    new_b = result.plan.routes["b"]
    assert kept(b, new_b, 3)  # changed from the step before the meeting, not from the lead
    assert all(new_b.cell_at(s) != met for s in range(3, 7))
    assert new_b.end.cell == C(5, 9)
    assert result.plan.routes["a"].start == RouteStep(6, met, 12.0)
    assert_future_valid(result.world, result.plan, 2)
    # The flight stays held: a later replan of b does not route it through the hover either.
    again = replanner.apply([GoalChange("b", C(6, 9))], now_step=3, lead_steps=0)
    assert again.replanned == {"b": "goal"}
    assert all(again.plan.routes["b"].cell_at(s) != met for s in range(3, 7))


def test_a_flight_nobody_can_move_out_of_the_way_is_reported() -> None:
    world, plan = crossing()
    replanner = FleetReplanner(world, plan, validation="incremental")  # as groundctl flies it
    tfc = Traffic("T1", 0x1, C(0, 8), (1, 0, 0), 0, 20)  # east along y=8; its buffer covers y 7-9
    replanner.apply([TrafficChange(tfc)], now_step=0, lead_steps=1)
    flight = hover(C(3, 7), range(1, 4), 12.0)  # a, pushed north, hovers inside the buffer at step 3
    result = replanner.apply([StateChange("a", C(3, 7), 12.0, 3, flown=flight)], now_step=1, lead_steps=2)
    assert any(n.startswith("a: its flight until step 3 enters traffic's buffer at (3, 7, 0)") for n in result.notes)


def test_a_drone_whose_route_was_dropped_is_replanned_from_its_state() -> None:
    world, plan = lanes()
    # As after a replan that found no safe route for a: its route is dropped, the drone is still in the air.
    dropped = replace(plan, routes={d: r for d, r in plan.routes.items() if d != "a"})
    result = FleetReplanner(world, dropped).apply([StateChange("a", C(3, 1, 1), 15.0, 3)], now_step=3)
    assert result.replanned == {"a": "deviation"}
    route = result.plan.routes["a"]
    assert (route.start.step, route.start.cell) == (3, C(3, 1, 1)) and route.end.cell == C(9, 0)
    assert_future_valid(result.world, result.plan, 3)
