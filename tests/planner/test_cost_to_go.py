"""planner.search.cost_to_go: the time-dependent cost-to-go is consistent, exact when asked, and keeps the optimum."""

from __future__ import annotations

import itertools
import math
from dataclasses import replace

import numpy as np
import pytest

import planner.search.astar as astar
import planner.search.cost_to_go as ctg
import planner.search.heuristic as heuristic
from planner.search.astar import plan_route
from planner.search.reservations import Reservations
from planner.search.validate import validate_route
from planner.world.grid import FuelParams
from planner.world.route import RouteQuery
from planner.world.types import Cell
from tests.planner.cost_to_go_checks import check_consistent, effective
from tests.planner.reference import reference_cost
from tests.planner.worlds import random_case


@pytest.fixture(autouse=True)
def _fresh() -> None:
    ctg.clear()


@pytest.mark.parametrize("margin", [0, 1, None])
@pytest.mark.parametrize("first", range(0, 18, 6))
def test_consistent_on_every_transition(first: int, margin: int | None, monkeypatch: pytest.MonkeyPatch) -> None:
    """h(c, t) <= cost + h(c', t + 1) for every cell, every action and every step past the last change, with
    small boxes and short windows (so that the closed-form bound takes over at their edges), h(goal) = 0;
    margin None: the whole-grid tables of ``prepare``, several goals in one pass."""
    monkeypatch.setattr(ctg, "BOX_MARGIN", margin or 0)
    monkeypatch.setattr(ctg, "WINDOW_PER_CELL", (margin or 0) % 2)
    monkeypatch.setattr(ctg, "WINDOW_EXTRA", (margin or 2) + 1)
    monkeypatch.setattr(ctg, "GOALS_PER_PASS", 3)
    monkeypatch.setattr(ctg, "FOCUSED", False)  # prepare builds the whole-grid tables only without focused ones
    for seed in range(first, first + 6):
        case = random_case(seed)
        world = case.world
        objective = "fuel" if seed % 2 == 0 else "steps"
        if margin is None:
            free = [c for c in world.cells() if not world.blocked[c]]
            others = [free[i] for i in np.random.default_rng(seed).integers(len(free), size=4)]
            assert ctg.prepare(world, [(case.start, case.start_step, goal, objective)
                                       for goal in (*others, case.goal)]) >= 1
            found = ctg.lookup(world, case.start_step, case.goal, objective)
            assert found is not None and found[0].box == (0, 0, 0, *world.size)
        table, _ = ctg.cost_to_go(world, case.start, case.start_step, case.goal, objective)
        check_consistent(world, table, case.goal, objective, seed, tolerance=1e-9)


@pytest.mark.parametrize("objective", ["fuel", "steps"])
def test_exact_mode_is_the_optimum_without_fuel(objective: str, monkeypatch: pytest.MonkeyPatch) -> None:
    """With the whole grid, the window up to the last change and sweeps to convergence, the table is h*: the
    reference's optimum with an unlimited tank, no horizon and no closures, from every free cell."""
    monkeypatch.setattr(ctg, "EXACT", True)
    checked = 0
    # Worlds of at most 100 cells: the exhaustive reference's time grows steeply with the grid (one 6x6x4 world
    # takes it 18 s), and the first six small ones hold obstacles, wind epochs, turbulence and pads as well.
    cases = ((seed, random_case(seed)) for seed in range(100))
    for seed, case in itertools.islice(((s, c) for s, c in cases if math.prod(c.world.size) <= 100), 6):
        world = replace(case.world, closures=(), fuel=FuelParams(math.inf, case.world.fuel.refuel))
        table, _ = ctg.cost_to_go(world, case.start, case.start_step, case.goal, objective)
        last = world.last_change_step
        free = [c for c in world.cells() if not world.blocked[c]]
        for step in sorted({table.lo, last, last + 1}):
            for cell in [free[i] for i in np.random.default_rng(seed).integers(len(free), size=5)]:
                expected = reference_cost(world, cell, case.goal, step, math.inf, step + 2 * sum(world.size) + last,
                                          objective)
                got = effective(world, table, case.goal, objective, cell, step)
                if expected is None:
                    assert got > 0 or cell == case.goal
                    continue
                assert got == pytest.approx(expected[0]), (seed, cell, step, got, expected)
                checked += 1
    assert checked > 36


@pytest.mark.parametrize("first", range(0, 200, 50))
def test_same_costs_as_the_old_heuristic(first: int, monkeypatch: pytest.MonkeyPatch) -> None:
    """Differential: on random windy worlds (tables forced on), both objectives, some queries against another
    drone's reservations, the search guided by the cost-to-go and the search guided by the relaxed goal tables
    and station bound return the same cost pair and verdict, and both routes pass the validator."""
    monkeypatch.setattr(heuristic, "TABLE_MIN_CELLS", 0)
    totals = [0, 0]
    for seed in range(first, first + 50):
        case = random_case(seed, max_size=(7, 7, 4), epochs=4)
        objective = "fuel" if seed % 2 == 0 else "steps"
        held = None
        if seed % 3 == 0:
            rng = np.random.default_rng(seed)
            free = [c for c in case.world.cells() if not case.world.blocked[c]]
            held = Reservations()
            held.hold_path([(case.start_step + k, free[int(i)]) for k, i in enumerate(rng.integers(len(free), size=6))])
        query = RouteQuery(case.start, case.goal, case.start_step, None, case.horizon, objective)  # type: ignore[arg-type]
        answers = []
        for on in (False, True):
            monkeypatch.setattr(astar, "USE_COST_TO_GO", on)
            result = plan_route(case.world, query, held)
            if result.route is not None:
                assert validate_route(case.world, result.route, start=query.start, goal=query.goal,
                                      start_step=query.start_step, reservations=held,
                                      horizon_step=query.start_step + query.horizon) == []
                burned, steps = round(result.route.fuel_burned, 6), result.route.length
                answers.append(((burned, steps) if objective == "fuel" else (steps, burned), result.expansions))
            else:
                assert result.infeasible is not None
                answers.append((result.infeasible.reason, result.expansions))
        (old, old_expansions), (new, new_expansions) = answers
        assert old == new, f"seed {seed} ({objective}): old heuristic {old}, cost-to-go {new}"
        totals[0] += old_expansions
        totals[1] += new_expansions
    assert totals[1] < totals[0], totals  # the tighter bound expands fewer states in all



@pytest.mark.parametrize("seed", range(8))
def test_station_burn_is_a_lower_bound_of_every_route_to_a_station(seed: int) -> None:
    from planner.search.astar import plan_route
    from planner.search.cost_to_go import station_burn
    from planner.world.route import RouteQuery
    from tests.planner.worlds import random_world

    world = random_world(seed, capacity_range=(40, 40), closures=0)
    bound = station_burn(world)
    _, ny, nz = world.size
    flat = [(c[0] * ny + c[1]) * nz + c[2] for c in world.stations]
    assert all(bound[i] == 0.0 for i in flat) and bound.max() > 0
    rng = np.random.default_rng(seed)
    free = np.argwhere(~world.blocked)
    for row in free[rng.choice(len(free), size=min(6, len(free)), replace=False)]:
        cell = Cell(*(int(v) for v in row))
        for station in world.stations:
            found = plan_route(world, RouteQuery(cell, station, horizon=60)).route
            if found is not None:
                assert bound[(cell[0] * ny + cell[1]) * nz + cell[2]] <= found.fuel_burned


def test_station_burn_without_stations_is_inf() -> None:
    from planner.search.cost_to_go import station_burn
    from planner.world.grid import empty_world

    assert np.isinf(station_burn(empty_world((3, 3, 2)))).all()
