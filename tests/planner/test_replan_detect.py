"""Change detection through the route index equals the exact per-step check on every route; repairs are
valid and within their proven bound of the full search."""

from __future__ import annotations

import numpy as np
import pytest

from planner.fleet.table import FleetTable, hold_traffic
from planner.replan.changes import ClosureChange, read_changes
from planner.replan.detect import RouteIndex, first_touch, touched
from planner.replan.repair import REPAIR_SLACK
from planner.replan.replanner import FleetReplanner
from planner.world.route import Route
from planner.world.types import Cell
from tests.planner.test_fleet_property import fleet_case, random_change
from tests.planner.test_replan import assert_future_valid, lanes


def brute_touched(found, plan, track, now):  # type: ignore[no-untyped-def]
    """The detection before the index: the exact check on every route."""
    hits = []
    for drone, route in plan.routes.items():
        parked = drone in plan.parked
        hit = first_touch(found.world, route, now, found.closures, found.wind_from, track, parked)
        if hit is not None:
            hits.append((drone, *hit))
        elif parked and any(
            route.end.cell in c.cells and (c.to_step is None or c.to_step > route.end.step) for c in found.closures
        ):
            hits.append((drone, max(now, route.end.step), "closure"))
    return hits


@pytest.mark.parametrize("seed", range(40))
def test_indexed_detection_equals_the_exact_check_on_every_route(seed: int) -> None:
    from planner.fleet.coordination import plan_fleet

    world, tasks, horizon = fleet_case(seed, 4, 0)
    plan = plan_fleet(world, tasks, horizon=horizon)
    rng = np.random.default_rng(seed)
    index = RouteIndex(world.size)
    index.update(plan.routes)
    for _ in range(4):
        now = int(rng.integers(0, 4))
        changes = [random_change(world, plan, rng, now) for _ in range(2)]
        found = read_changes(world, changes)
        track = FleetTable(0)
        hold_traffic(track, found.world, found.traffic, now + 3 * horizon)
        assert touched(found, plan, index, track, now) == brute_touched(found, plan, track, now)


def test_index_is_rebuilt_for_a_replaced_route_only() -> None:
    world, plan = lanes()
    index = RouteIndex(world.size)
    index.update(plan.routes)
    kept = index.entry("a", plan.routes["a"])
    shorter = Route(plan.routes["b"].steps[:3])
    index.update({**plan.routes, "b": shorter})
    assert index.entry("a", plan.routes["a"]) is kept
    assert index.entry("b", shorter).cells == {e.cell for e in shorter.steps} | {
        Cell(p.cell[0] + c.action[0], p.cell[1] + c.action[1], p.cell[2] + c.action[2])  # type: ignore[index]
        for p, c in zip(shorter.steps, shorter.steps[1:], strict=False)
    }


def test_a_repair_rejoins_the_old_route_and_costs_what_the_full_search_does() -> None:
    world, plan = lanes()
    wall = frozenset({Cell(5, 0, 0)})
    from planner.world.grid import Closure

    change = [ClosureChange(Closure(4, None, wall, "obstacle"))]
    full = FleetReplanner(world, plan, validation="incremental").apply(change, now_step=2, lead_steps=1)
    fixed = FleetReplanner(world, plan, validation="incremental", repair=True).apply(change, now_step=2, lead_steps=1)
    assert fixed.repaired == ("a",) and full.repaired == ()
    new, old = fixed.plan.routes["a"], plan.routes["a"]
    assert new.end.cell == old.end.cell and new.steps[-1].step == old.steps[-1].step
    assert new.cell_at(old.end.step - 1) == old.cell_at(old.end.step - 1)  # it rejoined the old route
    assert new.fuel_burned <= full.plan.routes["a"].fuel_burned * (1 + REPAIR_SLACK) + 1e-9
    assert_future_valid(fixed.world, fixed.plan, 2)


@pytest.mark.parametrize("seed", range(60))
def test_repairs_on_random_worlds_are_valid_and_within_the_bound(seed: int) -> None:
    from planner.fleet.coordination import plan_fleet
    from planner.fleet.plan import route_cost

    world, tasks, _ = fleet_case(seed, 3, 0)
    horizon = 40  # far beyond these routes: the old deadline never binds the full search
    plan = plan_fleet(world, tasks, horizon=horizon)
    rng = np.random.default_rng(seed + 5)
    free = [Cell(*map(int, c)) for c in np.argwhere(~world.blocked)]
    from planner.world.grid import Closure

    now = int(rng.integers(0, 3))
    cells = frozenset(free[int(i)] for i in rng.choice(len(free), size=min(2, len(free)), replace=False))
    change = [ClosureChange(Closure(now + 1, None, cells))]
    full = FleetReplanner(world, plan, horizon=horizon, validation="incremental").apply(change, now_step=now)
    fixed = FleetReplanner(world, plan, horizon=horizon, validation="incremental", repair=True).apply(
        change, now_step=now
    )  # validates internally (raises InfeasiblePlan on a finding)
    assert_future_valid(fixed.world, fixed.plan, now)
    for drone in fixed.repaired:
        got = route_cost(fixed.plan.routes[drone], "fuel")[0]
        best = route_cost(full.plan.routes[drone], "fuel")[0]
        assert got <= best * (1 + REPAIR_SLACK) + 1e-9, (seed, drone, got, best)


def test_a_drone_whose_search_runs_out_of_budget_is_rescued_by_rejoining_its_route(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    import planner.replan.replanner as replan_module
    from planner.world.grid import Closure

    world, plan = lanes()
    monkeypatch.setattr(replan_module, "REPLAN_BUDGET", 1)  # the search to the goal gives up at once
    change = [ClosureChange(Closure(4, None, frozenset({Cell(5, 0, 0)}), "obstacle"))]
    result = FleetReplanner(world, plan, validation="incremental").apply(change, now_step=2, lead_steps=1)
    assert result.rescued == ("a",) and not result.parked and not result.failed
    new, old = result.plan.routes["a"], plan.routes["a"]
    assert new.end.cell == old.end.cell and new.cell_at(old.end.step - 1) == old.cell_at(old.end.step - 1)
    assert_future_valid(result.world, result.plan, 2)
    off = FleetReplanner(world, plan, validation="incremental", rescue=False).apply(change, now_step=2, lead_steps=1)
    # Without the rescue it has no route at all: lane a has no pad to park on.
    assert off.rescued == () and "a" in off.failed and "a" not in off.plan.routes
