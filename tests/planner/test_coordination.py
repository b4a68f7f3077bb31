"""Fleet planning on small hand-built worlds: collisions, swaps, separation, traffic, parking, restarts."""

from __future__ import annotations

import random
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

import planner.fleet.priorities as priorities
from planner.fleet.coordination import DroneTask, FleetPlan, FleetTable, check_plan, plan_fleet
from planner.fleet.metrics import compute_metrics, format_table1
from planner.fleet.priorities import initial_order, restart_order
from planner.missionfile.loader import load_mission
from planner.missionfile.model import Traffic
from planner.plandoc.fleet_io import fleet_plan_document, known_traffic, plan_mission_fleet
from planner.search.validate import validate_fleet
from planner.world.grid import World, empty_world
from planner.world.route import INFEASIBLE_REASONS, Route, RouteStep
from planner.world.types import Cell

DATA = Path(__file__).resolve().parent.parent / "data" / "missions"


def C(x: int, y: int, z: int = 0) -> Cell:
    return Cell(x, y, z)


def present(route: Route, step: int) -> Cell | None:
    return route.cell_at(step)


def min_gap(plan: FleetPlan) -> int:
    """The least Chebyshev distance between two present drones at any step (99 if never two at once)."""
    last = max(r.end.step for r in plan.routes.values())
    best = 99
    names = sorted(plan.routes)
    for step in range(last + 1):
        cells = [c for c in (present(plan.routes[n], step) for n in names) if c is not None]
        for i, a in enumerate(cells):
            for b in cells[i + 1 :]:
                best = min(best, max(abs(a[0] - b[0]), abs(a[1] - b[1]), abs(a[2] - b[2])))
    return best


def assert_no_swaps(plan: FleetPlan) -> None:
    routes = list(plan.routes.values())
    last = max(r.end.step for r in routes)
    for step in range(last):
        moves = {
            (r.cell_at(step), r.cell_at(step + 1))
            for r in routes
            if r.cell_at(step) is not None and r.cell_at(step + 1) is not None
        }
        for a, b in moves:
            assert a == b or (b, a) not in moves, f"swap {a} <-> {b} at step {step}"


def test_head_on_drones_are_kept_apart_and_the_plan_validates() -> None:
    world = empty_world((3, 2, 1))
    tasks = [DroneTask("a", C(0, 0), C(2, 0)), DroneTask("b", C(2, 0), C(0, 0))]
    plan = plan_fleet(world, tasks)
    assert set(plan.routes) == {"a", "b"} and not plan.parked and not plan.infeasible
    assert plan.conflicts_resolved >= 1
    assert min_gap(plan) >= 1
    assert_no_swaps(plan)
    assert validate_fleet(world, plan.routes, plan.goals) == []
    assert all(plan.routes[d].end.cell == plan.goals[d] for d in plan.routes)


def test_independent_mode_keeps_the_collision_and_reports_it() -> None:
    world = empty_world((3, 2, 1))
    tasks = [DroneTask("a", C(0, 0), C(2, 0)), DroneTask("b", C(2, 0), C(0, 0))]
    plan = plan_fleet(world, tasks, coordinate=False)
    assert not plan.coordinated and plan.conflicts_resolved == 0
    assert plan.problems and any("collision" in p or "swap" in p for p in plan.problems)


def test_crossing_fleet_is_collision_free_and_every_route_optimal_for_its_priority() -> None:
    world = empty_world((6, 6, 2))
    tasks = [
        DroneTask("a", C(0, 0), C(5, 5)),
        DroneTask("b", C(5, 5), C(0, 0)),
        DroneTask("c", C(0, 5), C(5, 0)),
        DroneTask("d", C(5, 0), C(0, 5)),
    ]
    plan = plan_fleet(world, tasks)
    assert len(plan.routes) == 4
    assert min_gap(plan) >= 1
    assert_no_swaps(plan)
    first = plan.order[0]
    # The first drone never yields: it flies its independent optimum.
    assert plan.routes[first] == plan.independent[first]


def test_separation_one_keeps_a_free_cell_between_drones() -> None:
    world = replace(empty_world((7, 7, 1)), separation=1)
    tasks = [
        DroneTask("a", C(0, 3), C(6, 3)),
        DroneTask("b", C(3, 0), C(3, 6)),
        DroneTask("c", C(6, 6), C(0, 0)),
    ]
    plan = plan_fleet(world, tasks)
    assert len(plan.routes) == 3
    assert min_gap(plan) >= 2


def test_traffic_track_and_its_buffer_are_avoided() -> None:
    world = empty_world((7, 7, 1))
    # A hovering-free aircraft crossing the drone's straight line southwards along x = 3.
    traffic = Traffic("N1", 0xA1, C(3, 6), (0, -1, 0), 0, 20)
    tasks = [DroneTask("a", C(0, 3), C(6, 3))]
    alone = plan_fleet(world, tasks)
    plan = plan_fleet(world, tasks, traffic=[traffic])
    route = plan.routes["a"]
    assert alone.routes["a"] != route, "the straight route meets the traffic: it must change"
    for entry in route.steps:
        seen = traffic.cell_at(entry.step)
        if seen is not None:
            assert max(abs(entry.cell[i] - seen[i]) for i in range(3)) >= 2, (entry, seen)


def test_landed_drone_leaves_the_airspace() -> None:
    world = empty_world((4, 1, 1))
    tasks = [DroneTask("a", C(0, 0), C(1, 0)), DroneTask("b", C(3, 0), C(0, 0))]
    plan = plan_fleet(world, tasks)
    # b passes a's goal cell after a has landed there: no conflict, so b keeps its independent route.
    assert plan.routes["b"] == plan.independent["b"]
    assert plan.conflicts_resolved == 0
    assert plan.routes["b"].cell_at(2) == C(1, 0)


def test_a_drone_blocked_beyond_the_horizon_waits_parked_on_its_pad() -> None:
    world = empty_world((5, 1, 1), safe_zones=frozenset({C(0, 0)}))
    wall = Traffic("W", 1, C(2, 0), (0, 0, 0), 0, 60)
    plan = plan_fleet(world, [DroneTask("a", C(0, 0), C(4, 0))], traffic=[wall], horizon=10)
    assert plan.parked == {"a": C(0, 0)}
    assert plan.routes["a"].length == 0 and not plan.infeasible


def test_a_drone_with_nowhere_to_go_is_infeasible_and_the_others_still_fly() -> None:
    blocked = np.zeros((5, 5, 1), dtype=bool)
    for cell in [(3, 3, 0), (3, 4, 0), (4, 3, 0)]:
        blocked[cell] = True  # (4, 4) walled in
    world = World(size=(5, 5, 1), blocked=blocked)
    tasks = [DroneTask("shut", C(0, 0), C(4, 4)), DroneTask("ok", C(0, 4), C(4, 0))]
    plan = plan_fleet(world, tasks)
    assert plan.infeasible["shut"].reason == "unreachable"
    assert plan.infeasible["shut"].reason in INFEASIBLE_REASONS
    assert "ok" in plan.routes and plan.routes["ok"].end.cell == C(4, 0)


def corridor_with_late_starter() -> tuple[World, list[DroneTask]]:
    # A 7x1x2 corridor: the ground floor is open, the upper floor only over x = 1..3 (a costly bypass).
    blocked = np.zeros((7, 1, 2), dtype=bool)
    blocked[[0, 4, 5, 6], 0, 1] = True
    world = World(size=(7, 1, 2), blocked=blocked)
    # a (longest, least slack: first by the rule) passes (2, 0, 0) at step 2 exactly where b takes off.
    return world, [DroneTask("a", C(0, 0), C(6, 0)), DroneTask("b", C(2, 0), C(3, 0, 1), start_step=2)]


def test_late_starter_in_the_way_waits_on_the_ground() -> None:
    world, tasks = corridor_with_late_starter()
    plan = plan_fleet(world, tasks)
    assert plan.independent["a"].cell_at(2) == C(2, 0)
    assert plan.routes["a"] == plan.independent["a"] and plan.restarts == 0
    assert plan.routes["b"].start.step == 3 and plan.routes["b"].start.cell == C(2, 0)


def test_late_starter_that_may_not_wait_is_placed_by_a_priority_restart(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    monkeypatch.setattr(priorities, "MAX_LAUNCH_DELAY", 0)
    world, tasks = corridor_with_late_starter()
    plan = plan_fleet(world, tasks)
    assert plan.restarts >= 1
    assert set(plan.routes) == {"a", "b"} and not plan.parked
    assert plan.order[0] == "b" and plan.routes["b"].start.step == 2
    assert plan.routes["a"].fuel_burned > plan.independent["a"].fuel_burned


def test_duplicate_ids_are_rejected() -> None:
    world = empty_world((3, 3, 1))
    with pytest.raises(ValueError, match="duplicate"):
        plan_fleet(world, [DroneTask("a", C(0, 0), C(2, 2)), DroneTask("a", C(0, 2), C(2, 0))])


def test_fleet_table_releases_one_owner_without_freeing_an_overlapping_hold() -> None:
    table = FleetTable(radius=1)
    one = Route((RouteStep(0, C(1, 1), 5.0), RouteStep(1, C(2, 1), 4.0, (1, 0, 0))))
    two = Route((RouteStep(0, C(3, 1), 5.0), RouteStep(1, C(3, 2), 4.0, (0, 1, 0))))
    table.add_route("one", one)
    table.add_route("two", two, parked=True)
    assert not table.is_free(C(2, 1), 0)  # both neighbourhoods
    table.remove("two")
    assert not table.is_free(C(2, 1), 0)  # still one's
    assert table.is_free(C(4, 1), 0) and not table.forever
    table.remove("one")
    assert all(not held for held in table.cells.values()) and not table.swaps


def test_parked_route_conflicts_with_anyone_passing_its_pad_later() -> None:
    table = FleetTable()
    table.add_route("later", Route((RouteStep(5, C(0, 0), 5.0),)))
    stay = Route((RouteStep(2, C(0, 0), 5.0),))
    assert table.first_conflict(stay) is None
    assert table.first_conflict(stay, parked=True) == 5


def test_restart_order_promotes_the_failed_then_shuffles_the_rest() -> None:
    rng = random.Random(0)
    order = ["a", "b", "c", "d", "e"]
    assert restart_order(order, ["d"], 1, rng) == ["d", "a", "b", "c", "e"]
    second = restart_order(order, ["d"], 2, rng)
    assert second[0] == "d" and sorted(second) == sorted(order)
    assert initial_order({"x": None, "y": Route((RouteStep(0, C(0, 0), 5.0),))}) == ["y", "x"]


def test_metrics_and_table1_on_a_small_fleet() -> None:
    world = empty_world((3, 2, 1))
    plan = plan_fleet(world, [DroneTask("a", C(0, 0), C(2, 0)), DroneTask("b", C(2, 0), C(0, 0))])
    metrics = compute_metrics(plan)
    fleet = sum(r.fuel_burned for r in plan.routes.values())
    alone = sum(r.fuel_burned for r in plan.independent.values())
    assert metrics.optimality_ratio == pytest.approx(fleet / alone)
    assert metrics.optimality_ratio >= 1.0
    assert metrics.average_optimal_length == pytest.approx(2.0)
    assert (
        metrics.valid and metrics.reached_goal == 2 and metrics.conflicts_resolved == plan.conflicts_resolved
    )
    text = format_table1(metrics)
    assert "Optimality ratio" in text and "valid" in text


def test_mission_fleet_plan_and_document(tmp_path: Path) -> None:
    mission = load_mission(DATA / "tiny.yaml")
    plan = plan_mission_fleet(mission)
    assert set(plan.routes) | set(plan.infeasible) == {d.id for d in mission.drones}
    assert check_plan(mission.world, plan, None, mission.options.horizon) == []
    doc = fleet_plan_document(mission, plan)
    assert [e["id"] for e in doc["drones"]] == [d.id for d in mission.drones]
    assert doc["fleet"]["coordinated"] is True
    alone = plan_mission_fleet(mission, independent=True)
    assert alone.routes == alone.independent and not alone.coordinated


def test_mission_with_separation_storms_and_announced_traffic() -> None:
    mission = load_mission(DATA / "small.yaml")
    assert mission.world.separation == 1
    traffic = known_traffic(mission, step=1)
    assert [t.ident for t in traffic] == ["N123AB"] and known_traffic(mission, step=0) == []
    plan = plan_mission_fleet(mission, traffic=traffic)
    assert min_gap(plan) >= 2
    for route in plan.routes.values():
        for entry in route.steps:
            seen = traffic[0].cell_at(entry.step)
            if seen is not None and mission.world.in_bounds(seen):
                assert max(abs(entry.cell[i] - seen[i]) for i in range(3)) >= 2


def test_check_plan_reports_task_fuel_horizon_and_each_illegal_move_once() -> None:
    world = empty_world((4, 1, 1))
    route = Route(
        (
            RouteStep(0, C(0, 0), 15.0),
            RouteStep(1, C(1, 0), 14.0, (1, 0, 0), (0, 0, 0), 1.0),
            RouteStep(2, C(3, 0), 13.0, (1, 0, 0), (0, 0, 0), 1.0),  # one move cannot cover two cells
        )
    )
    task = DroneTask("a", C(0, 0), C(3, 0))  # a full tank (20) expected at take-off
    plan = FleetPlan({"a": route}, {"a": C(3, 0)}, {}, {}, 0, {"a": 0.0}, ["a"], tasks={"a": task})
    problems = check_plan(world, plan, None, horizon=1)
    assert any("starts with fuel 15.0, expected 20.0" in p for p in problems)
    assert any("after the horizon step 1" in p for p in problems)
    assert len([p for p in problems if "lands in" in p]) == 1
    future = check_plan(world, plan, None, horizon=1, from_step=1)  # the tail from step 1: no task checks
    assert len(future) == 1 and "step 2" in future[0] and "lands in (2, 0, 0)" in future[0]


def test_the_plan_counts_each_drones_expansions() -> None:
    from planner.search.astar import plan_route
    from planner.world.route import RouteQuery

    world = empty_world((6, 6, 2))
    tasks = [DroneTask("a", C(0, 0), C(5, 5)), DroneTask("b", C(5, 5), C(0, 0))]
    alone = plan_fleet(world, tasks, coordinate=False)
    for task in tasks:
        assert alone.expansions[task.id] == plan_route(world, RouteQuery(task.start, task.goal, horizon=200)).expansions
    coordinated = plan_fleet(world, tasks)
    # The drone that yields is searched again against the table: its count grows by that search.
    assert sum(coordinated.expansions.values()) > sum(alone.expansions.values())


def test_the_independent_searches_on_two_processes_give_the_same_plan() -> None:
    from benchmarks.fleet import scale_case

    world, tasks = scale_case(12, (14, 14, 8), 5, False, (4, 8))
    one = plan_fleet(world, tasks, horizon=80)
    two = plan_fleet(world, tasks, horizon=80, workers=2)
    assert two.independent == one.independent and two.infeasible == one.infeasible
    assert two.expansions == one.expansions
    assert {d: r.fuel_burned for d, r in two.routes.items()} == {d: r.fuel_burned for d, r in one.routes.items()}
    assert check_plan(world, two, None, 80) == []
