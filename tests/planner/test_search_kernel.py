"""The compiled search kernel: its heap, sets and rounding against Python's, and the search's contracts."""

from __future__ import annotations

import heapq
import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import planner.search.astar as astar
import planner.search.kernel as kernel
import planner.search.primitives as prim
from planner.search.reservations import Reservations
from planner.search.validate import validate_route
from planner.world.cost import FUEL_DIGITS
from planner.world.grid import FuelParams, World, empty_world
from planner.world.route import RouteQuery
from planner.world.types import Cell
from tests.planner.reference import reference_cost


def test_heap_pops_in_heapq_order() -> None:
    """Random pushes and pops (many equal f values) pop exactly what heapq pops for the same tuples."""
    rng = np.random.default_rng(3)
    size = 5000
    records = np.zeros((size, 4), dtype=np.int64)
    floats = records.view(np.float64)
    count = 0
    reference: list[tuple[float, float, int, int]] = []
    for node in range(size):
        f1, f2, nd = float(rng.integers(0, 6)) / 2, float(rng.integers(0, 4)), -int(rng.integers(0, 5))
        prim.heap_push(records, floats, count, f1, f2, nd, node)
        count += 1
        heapq.heappush(reference, (f1, f2, nd, node))
        if rng.random() < 0.4:
            got = prim.heap_pop(records, floats, count)
            count -= 1
            assert got == heapq.heappop(reference)[3]
    while count:
        got = prim.heap_pop(records, floats, count)
        count -= 1
        assert got == heapq.heappop(reference)[3]
    assert not reference


def test_integer_set_matches_a_python_set() -> None:
    """set_update (with tombstones and rebuilds) and set_contains agree with a Python set."""
    rng = np.random.default_rng(4)
    table = np.full(16, -1, dtype=np.int64)
    used = np.zeros(1, dtype=np.int64)
    model: set[int] = set()
    for _ in range(300):
        added = rng.integers(0, 400, size=int(rng.integers(0, 12)))
        removed = rng.choice(sorted(model), size=min(len(model), int(rng.integers(0, 8))), replace=False) \
            if model else np.zeros(0, dtype=np.int64)
        table = prim.set_update(table, used, np.asarray(added, dtype=np.int64), np.asarray(removed, dtype=np.int64))
        model -= set(int(k) for k in removed)
        model |= set(int(k) for k in added)
        for key in rng.integers(0, 420, size=20).tolist():
            assert prim.set_contains(table, key) == (key in model)
    assert sum(1 for k in table if k >= 0) == len(model)


_TRICKY = [0.0, -0.0, 0.5e-9, 1.5e-9, 2.5e-9, -2.5e-9, 0.1 + 0.2, 1.1 * 3, 7.000000000500001, 3.0000000005,
           19.9999999995, 1e6 + 0.1, math.inf, -math.inf]


@pytest.mark.parametrize("value", _TRICKY)
def test_round_fuel_matches_python_on_ties_and_edges(value: float) -> None:
    got = prim.round_fuel(value)
    want = round(value, FUEL_DIGITS)
    assert got == want and math.copysign(1.0, got) == math.copysign(1.0, want)


@settings(max_examples=400, deadline=None)
@given(st.floats(min_value=-1e5, max_value=1e5, allow_nan=False))
def test_round_fuel_matches_python(value: float) -> None:
    assert prim.round_fuel(value) == round(value, FUEL_DIGITS)


def test_round_fuel_matches_python_on_fuel_sums() -> None:
    """The sums the search rounds: fuel minus burns with non-dyadic turbulence factors."""
    rng = np.random.default_rng(5)
    for _ in range(20_000):
        fuel = round(float(rng.uniform(0, 30)), FUEL_DIGITS)
        cost = float(rng.choice([0.5, 1.0, 2.0, 3.0])) * float(rng.choice([1.1, 1.3, 0.7, 1.05, 1.0 / 3.0]))
        assert prim.round_fuel(fuel - cost) == round(fuel - cost, FUEL_DIGITS)
        assert prim.round_fuel(fuel + cost) == round(fuel + cost, FUEL_DIGITS)


def test_flat_reservations_follow_every_edit() -> None:
    """Reservations.flat() tracks holds, releases, direct edits, swaps and forever holds (by the difference)."""
    size = (5, 4, 3)
    count = 60
    table = Reservations()
    rng = np.random.default_rng(6)

    def flat(cell: Cell) -> int:
        return (cell[0] * 4 + cell[1]) * 3 + cell[2]

    def random_cell() -> Cell:
        return Cell(int(rng.integers(0, 6)), int(rng.integers(0, 4)), int(rng.integers(0, 3)))  # x may be off-grid

    for round_ in range(60):
        action = round_ % 5
        if action == 0:
            table.hold(random_cell(), int(rng.integers(0, 12)))
        elif action == 1:
            table.hold_path([(s, random_cell()) for s in range(int(rng.integers(0, 5)), 6)])
        elif action == 2 and table.cells:
            step = sorted(table.cells)[int(rng.integers(len(table.cells)))]
            table.cells[step].clear() if rng.random() < 0.5 else table.cells.pop(step)
        elif action == 3:
            table.hold_forever(random_cell(), int(rng.integers(0, 9)))
        elif table.swaps:
            table.swaps.discard(sorted(table.swaps)[0])
        view = table.flat(size)
        assert view.last_step == table.last_step
        for step in range(13):
            for x in range(5):
                cell = Cell(x, int(rng.integers(0, 4)), int(rng.integers(0, 3)))
                held = cell in table.cells.get(step, set())
                assert prim.set_contains(view.held, step * count + flat(cell)) == held
                forever = table.forever.get(cell)
                assert view.forever[flat(cell)] == (prim.NO_STEP if forever is None else forever)
        for t, a, b in table.swaps:
            if all(0 <= v < n for v, n in zip((*a, *b), (*size, *size), strict=True)):
                assert prim.set_contains(view.swaps, (t * count + flat(a)) * count + flat(b))


def _corridor() -> tuple[World, Cell, Cell]:
    """A flat 5x3x1 world: the straight route from (0, 1) to (4, 1) takes 4 steps of 1 fuel."""
    return empty_world((5, 3, 1)), Cell(0, 1, 0), Cell(4, 1, 0)


@pytest.mark.parametrize("kind", ["held", "swap", "forever"])
def test_reservations_are_honoured(kind: str) -> None:
    world, start, goal = _corridor()
    query = RouteQuery(start, goal, 0, None, 20)
    free = astar.plan_route(world, query)
    assert free.route is not None and free.route.length == 4
    table = Reservations()
    if kind == "held":
        for y in range(3):
            table.hold(Cell(2, y, 0), 2)  # the whole column at step 2: the drone must be elsewhere then
    elif kind == "swap":
        # Another drone moves (1, 1) -> (0, 1) between steps 0 and 1: ours may not move (0, 1) -> (1, 1) then.
        table.swaps.add((0, Cell(1, 1, 0), Cell(0, 1, 0)))
    else:
        for y in range(2):
            table.hold_forever(Cell(2, y, 0), 0)
    result = astar.plan_route(world, query, table)
    assert result.route is not None
    steps = result.route.steps
    assert validate_route(world, result.route, start=start, goal=goal, start_step=0, reservations=table) == []
    if kind == "swap":
        assert steps[1].cell != Cell(1, 1, 0)
    elif kind == "forever":
        assert all(s.cell not in (Cell(2, 0, 0), Cell(2, 1, 0)) for s in steps)
        assert any(s.cell == Cell(2, 2, 0) for s in steps)
    else:
        assert all(not (s.step == 2 and s.cell[0] == 2) for s in steps)
        assert (result.route.fuel_burned, result.route.length) == (5.0, 5)  # one step lost on the way


def _walled() -> tuple[World, Cell, Cell]:
    size = (12, 12, 3)
    blocked = np.zeros(size, dtype=bool)
    blocked[9:12, 9:12, :] = True
    blocked[10, 10, 1] = False  # the goal, sealed on every side
    return World(size=size, blocked=blocked, stations=frozenset({Cell(0, 0, 0)})), Cell(0, 0, 0), Cell(10, 10, 1)


def test_reachability_pause_gives_unreachable_at_the_checkpoint(monkeypatch: pytest.MonkeyPatch) -> None:
    """The kernel pauses at CHECK_REACH_AFTER expansions; Python's reachability check ends the search there."""
    monkeypatch.setattr(astar, "CHECK_REACH_AFTER", 50)
    world, start, goal = _walled()
    result = astar.plan_route(world, RouteQuery(start, goal, 0, None, 40))
    assert result.infeasible is not None and result.infeasible.reason == "unreachable"
    assert result.expansions == 50


def test_reachability_pause_resumes_when_reachable(monkeypatch: pytest.MonkeyPatch) -> None:
    """A search paused at the checkpoint that can reach the goal resumes and returns the optimum."""
    world = empty_world((8, 8, 3), fuel=FuelParams(6.0, 2.0), stations=frozenset({Cell(4, 4, 0)}))
    query = RouteQuery(Cell(0, 0, 0), Cell(7, 7, 2), 0, None, 30)
    unpaused = astar.plan_route(world, query)
    monkeypatch.setattr(astar, "CHECK_REACH_AFTER", 3)
    paused = astar.plan_route(world, query)
    assert unpaused.route is not None and paused.route is not None
    assert paused.route.steps == unpaused.route.steps and paused.expansions == unpaused.expansions


def test_budget_exhaustion(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setattr(astar, "SEARCH_BUDGET", 30)
    world, start, goal = _walled()
    result = astar.plan_route(world, RouteQuery(start, goal, 0, None, 40))
    assert result.infeasible is not None and result.infeasible.reason == "search-budget"
    assert result.expansions == 31  # the budget is checked after counting the expansion that exceeds it


def test_infinite_fuel() -> None:
    """Unlimited fuel (the relaxed searches' mode) keeps inf on board and finds the reference optimum."""
    rng = np.random.default_rng(8)
    blocked = rng.random((10, 10, 5)) < 0.25
    blocked[0, 0, 0] = blocked[9, 9, 4] = False
    world = World(size=(10, 10, 5), blocked=blocked, fuel=FuelParams(math.inf, 0.0))
    start, goal = Cell(0, 0, 0), Cell(9, 9, 4)
    result = astar.plan_route(world, RouteQuery(start, goal, 0, None, 25, "steps"))
    expected = reference_cost(world, start, goal, 0, math.inf, 25, "steps")
    assert expected is not None
    assert result.route is not None and all(s.fuel == math.inf for s in result.route.steps)
    assert (result.route.length, round(result.route.fuel_burned, 6)) == expected


@pytest.mark.parametrize("dense_keys", [kernel.DENSE_KEYS, 0])
def test_tables_grow_past_their_initial_size(monkeypatch: pytest.MonkeyPatch, dense_keys: int) -> None:
    """A walled goal in a larger grid takes CHECK_REACH_AFTER expansions (far past the initial 1024 nodes)
    before the verdict: the pool, heap and tables grow (NEED_ROOM, with the closed table dense or hashed) and the
    count is exact."""
    monkeypatch.setattr(astar, "CHECK_REACH_AFTER", 5000)
    monkeypatch.setattr(astar, "_SCRATCH", [])  # fresh tables of the first size
    monkeypatch.setattr(kernel, "DENSE_KEYS", dense_keys)
    size = (50, 50, 3)  # unlimited fuel in calm air: one expansion per cell at most, 7500 > 5000
    blocked = np.zeros(size, dtype=bool)
    blocked[44:47, 44:47, :] = True
    blocked[45, 45, 1] = False
    world = World(size=size, blocked=blocked, fuel=FuelParams(math.inf, 0.0))
    result = astar.plan_route(world, RouteQuery(Cell(0, 0, 0), Cell(45, 45, 1), 0, None, 200))
    assert result.infeasible is not None and result.infeasible.reason == "unreachable"
    assert result.expansions == 5000
    assert astar._SCRATCH[0].pool.shape[0] > 1024


def _random_queries(seed: int, count: int) -> tuple[World, list[tuple[RouteQuery, Reservations | None]]]:
    """A small windy world with stations and fuel limits, and queries with and without random reservations."""
    from planner.world.wind import seeded_schedule

    rng = np.random.default_rng(seed)
    size = (8, 8, 4)
    blocked = rng.random(size) < 0.2
    free = [Cell(*map(int, c)) for c in np.argwhere(~blocked)]
    stations = frozenset(free[int(i)] for i in rng.choice(len(free), size=4, replace=False))
    world = World(size=size, blocked=blocked, stations=stations, fuel=FuelParams(9.0, 3.0),
                  wind=seeded_schedule(size, seed=seed, period=4, epochs=3))
    queries: list[tuple[RouteQuery, Reservations | None]] = []
    for k in range(count):
        a, b = (free[int(i)] for i in rng.choice(len(free), size=2, replace=False))
        table = None
        if k % 2:
            table = Reservations()
            for _ in range(6):
                table.hold(free[int(rng.integers(len(free)))], int(rng.integers(1, 12)))
        queries.append((RouteQuery(a, b, int(rng.integers(0, 3)), None, 30, ("fuel", "steps")[k % 3 == 2]), table))
    return world, queries


def _answers(world: World, queries: list[tuple[RouteQuery, Reservations | None]]) -> list[object]:
    out: list[object] = []
    for query, table in queries:
        result = astar.plan_route(world, query, table)
        reason = None if result.infeasible is None else result.infeasible.reason
        out.append((None if result.route is None else result.route.steps, reason, result.expansions))
    return out


@pytest.mark.parametrize("seed", [3, 11])
def test_kept_tables_and_hashed_closed_table_change_nothing(monkeypatch: pytest.MonkeyPatch, seed: int) -> None:
    """Routes, verdicts and expansion counts are the same with tables fresh for every search, with tables kept from
    earlier searches (stale generations, grown sizes), and with the closed table hashed instead of dense."""
    world, queries = _random_queries(seed, 24)
    monkeypatch.setattr(astar, "_SCRATCH", [])
    kept = _answers(world, queries)
    assert any(answer[0] is not None for answer in kept)
    fresh = []
    for query in queries:
        astar._SCRATCH.clear()
        fresh.extend(_answers(world, [query]))
    assert fresh == kept
    monkeypatch.setattr(kernel, "DENSE_KEYS", 0)
    assert _answers(world, queries) == kept


def test_fresh_tables_grow_before_any_search() -> None:
    """Growing the tables of a scratch that has run no search (generation 0) doubles them and keeps nothing."""
    scratch = kernel.Scratch(64)
    for which in (kernel.ROOM_POOL, kernel.ROOM_LABELS, kernel.ROOM_CLOSED, kernel.ROOM_BEST):
        scratch.grow(which)
    assert (scratch.pool.shape[0], scratch.labels.shape[0], scratch.closed.shape[0], scratch.best.shape[0]) == (
        128, 128, 256, 256)
    assert not scratch.closed.any() and not scratch.best.any()
