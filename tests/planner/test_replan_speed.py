"""What makes replans fast keeps the physics and the optimum: patched outcome tables, closure-free relaxed
keys, goal tables skipped for changed wind epochs, and the search's expansion budget."""

from __future__ import annotations

import numpy as np
import pytest

import planner.search.astar as astar
import planner.search.heuristic as heuristic
from planner.fleet.coordination import DroneTask, plan_fleet
from planner.search.astar import plan_route
from planner.world.cost import batch_outcomes, batch_outcomes_rows, open_mask, outcome_arrays, pad_masks, wind_field
from planner.world.grid import Closure, World
from planner.world.route import INFEASIBLE_REASONS, RouteQuery
from planner.world.types import Cell
from planner.world.wind import WindEpoch
from tests.planner.reference import reference_cost
from tests.planner.worlds import random_case, random_world


@pytest.mark.parametrize("seed", range(12))
def test_rows_equal_the_full_batch(seed: int) -> None:
    """batch_outcomes_rows on a random subset of cells equals those rows of batch_outcomes, bit for bit."""
    world = random_world(seed, epochs=3, period=2, closures=2)
    rng = np.random.default_rng(seed)
    count = world.size[0] * world.size[1] * world.size[2]
    for step in range(world.last_change_step + 1):
        args = (open_mask(world, step + 1), wind_field(world, step), world.alpha, pad_masks(world)[1])
        landing, burned = batch_outcomes(*args)
        origins = rng.choice(count, size=max(1, count // 3), replace=False)
        sub_landing, sub_burned = batch_outcomes_rows(*args, origins)
        assert np.array_equal(sub_landing, landing[origins])
        assert np.array_equal(sub_burned, burned[origins])


def _changed(world: World, rng: np.random.Generator, kind: str) -> World:
    """``world`` with one more closure of a few cells, or with the wind of a few cells changed in one epoch."""
    free = [Cell(*map(int, c)) for c in np.argwhere(~world.blocked)]
    if kind == "closure" or not world.wind.epochs:
        cells = frozenset(free[int(i)] for i in rng.choice(len(free), size=min(2, len(free)), replace=False))
        to = None if rng.random() < 0.5 else int(rng.integers(3, 7))
        return world.with_closure(Closure(int(rng.integers(0, 3)), to, cells))
    index = int(rng.integers(len(world.wind.epochs)))
    epoch = world.wind.epochs[index]
    field = epoch.field.copy()
    for _ in range(2):
        field[free[int(rng.integers(len(free)))]] = rng.integers(-1, 2, size=3)
    schedule = world.wind.with_epoch(WindEpoch(epoch.from_step, field))
    for later in world.wind.epochs[index + 1:]:
        schedule = schedule.with_epoch(later)
    return world.with_wind(schedule)


@pytest.mark.parametrize("seed", range(16))
def test_patched_tables_equal_fresh_ones(seed: int) -> None:
    """After a change the search's (possibly patched) arrays and rows equal the batch outcomes of the new
    world, on every step, over a chain of changes (patches of patches)."""
    world = random_world(seed, epochs=3, period=2, closures=1)
    rng = np.random.default_rng(seed + 7)
    astar.warm(world, rows=True)
    for round_ in range(3):
        world = _changed(world, rng, "closure" if (seed + round_) % 2 else "wind")
        tables = astar.world_tables(world)
        for step in range(world.last_change_step + 2):
            pair = astar.phase_pair(world, tables, step)
            landing, burned = outcome_arrays(world, step)
            for idx in range(len(tables.cells)):
                row = pair.rows[idx] if pair.rows[idx] is not None else astar.action_row(tables, pair, idx)
                expected = [(int(lidx), float(burned[idx, col]), col) for col, lidx in enumerate(landing[idx])
                            if lidx >= 0]
                assert [(r[0], r[2], r[4]) for r in row] == expected, (seed, round_, step, idx)
            full_landing, full_burned = pair.arrays()
            assert np.array_equal(full_landing, landing) and np.array_equal(full_burned, burned)


@pytest.mark.parametrize("first", range(0, 80, 40))
def test_replans_keep_the_optimum(first: int, monkeypatch: pytest.MonkeyPatch) -> None:
    """With warm caches from the world before a change (closure or wind), the search on the changed world
    still finds the reference optimum (or no route when there is none)."""
    monkeypatch.setattr(heuristic, "TABLE_MIN_CELLS", 0)
    for seed in range(first, first + 40):
        case = random_case(seed)
        objective = "fuel" if seed % 2 == 0 else "steps"
        query = RouteQuery(case.start, case.goal, case.start_step, None, case.horizon, objective)  # type: ignore[arg-type]
        plan_route(case.world, query)  # warms the relaxed graphs, goal tables and outcome tables
        world = _changed(case.world, np.random.default_rng(seed), "wind" if seed % 3 else "closure")
        with astar.lazy_tables():  # as the fleet replanner searches: tables of changed epochs skipped
            result = plan_route(world, query)
        expected = reference_cost(world, case.start, case.goal, case.start_step, world.fuel.capacity,
                                  case.start_step + case.horizon, objective)
        if expected is None:
            assert result.route is None and result.infeasible is not None, f"seed {seed}"
            continue
        assert result.route is not None, f"seed {seed}: planner says {result.infeasible}, reference {expected}"
        burned, steps = round(result.route.fuel_burned, 6), result.route.length
        got = (burned, steps) if objective == "fuel" else (steps, burned)
        assert got == expected, f"seed {seed} ({objective}): planner {got}, reference {expected}"


def _walled_world() -> tuple[World, Cell, Cell]:
    """A 12x12x3 world whose goal is walled in: proving it unreachable takes many expansions."""
    size = (12, 12, 3)
    blocked = np.zeros(size, dtype=bool)
    blocked[9:12, 9:12, :] = True
    blocked[10, 10, 1] = False  # the goal, sealed on every side
    return World(size=size, blocked=blocked, stations=frozenset({Cell(0, 0, 0)})), Cell(0, 0, 0), Cell(10, 10, 1)


def test_search_budget_is_reported_and_the_fleet_parks(monkeypatch: pytest.MonkeyPatch) -> None:
    """Past the expansion budget the answer is "search-budget" (a known reason) with a detail; without the
    budget the same query is proven unreachable; plan_fleet parks a drone over budget on a pad."""
    world, start, goal = _walled_world()
    query = RouteQuery(start, goal, 0, None, 40)
    proven = plan_route(world, query)
    assert proven.infeasible is not None and proven.infeasible.reason == "unreachable"
    monkeypatch.setattr(astar, "SEARCH_BUDGET", 50)
    bounded = plan_route(world, query)
    assert bounded.route is None and bounded.infeasible is not None
    assert bounded.infeasible.reason == "search-budget" and "50 expansions" in bounded.infeasible.detail
    assert bounded.infeasible.reason in INFEASIBLE_REASONS
    plan = plan_fleet(world, [DroneTask("d", start, goal)], horizon=40)
    assert plan.parked == {"d": start} and "d" not in plan.infeasible


def test_lazy_tables_skip_only_the_changed_suffixes(monkeypatch: pytest.MonkeyPatch) -> None:
    """Inside lazy_tables a replan after a wind change builds no relaxed graph for the changed suffixes (the
    later ones are reused); outside it, and on a first query, they are built; both give the same cost.
    (The relaxed goal tables guide the search where the cost-to-go does not: inexact fuel arithmetic.)"""
    monkeypatch.setattr(astar, "USE_COST_TO_GO", False)
    size = (16, 16, 16)
    rng = np.random.default_rng(5)
    fields = [rng.integers(-1, 2, size=(*size, 3)).astype(np.int8) for _ in range(3)]
    for f in fields:
        f[rng.random(size) < 0.6] = 0
    from planner.world.wind import WindSchedule
    world = World(size=size, blocked=np.zeros(size, dtype=bool),
                  wind=WindSchedule(size, tuple(WindEpoch(4 * i, f) for i, f in enumerate(fields))))
    query = RouteQuery(Cell(1, 1, 1), Cell(13, 12, 9), 0, None, 60)
    with astar.lazy_tables():
        first = plan_route(world, query)  # nothing cached: builds every suffix
    assert heuristic.has_relaxed_graph(world, 1) and heuristic.has_relaxed_graph(world, 8)
    field = fields[0].copy()
    field[5, 5, 5] = (1, 1, 0) if tuple(field[5, 5, 5]) != (1, 1, 0) else (-1, 0, 0)
    changed = world.with_wind(world.wind.with_epoch(WindEpoch(0, field)).with_epoch(world.wind.epochs[1])
                              .with_epoch(world.wind.epochs[2]))
    with astar.lazy_tables():
        lazy = plan_route(changed, query)
    assert not heuristic.has_relaxed_graph(changed, 1) and heuristic.has_relaxed_graph(changed, 4)
    full = plan_route(changed, query)
    assert heuristic.has_relaxed_graph(changed, 1)
    assert first.route is not None and lazy.route is not None and full.route is not None
    assert (lazy.route.fuel_burned, lazy.route.length) == (full.route.fuel_burned, full.route.length)
