"""planner.search.focused: the focused cost-to-go is consistent on every transition, exact where it settles, never
above the exact cost-to-go, and serves queries from other starts."""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest

import planner.search.cost_to_go as ctg
import planner.search.focused as focused
from planner.search.tables import phase_pair, world_tables
from planner.world.cost import transition
from planner.world.grid import Closure, World
from planner.world.types import MOVES, WAIT, Cell
from tests.planner.cost_to_go_checks import check_consistent, effective
from tests.planner.worlds import random_case


@pytest.fixture(autouse=True)
def _fresh() -> None:
    ctg.clear()


def _free(world: World) -> list[Cell]:
    return [c for c in world.cells() if not world.blocked[c]]


@pytest.mark.parametrize("first", range(0, 24, 8))
def test_consistent_on_every_transition(first: int) -> None:
    """On random windy worlds with closures and pads, both objectives, from the query's own start and step."""
    checked = 0
    for seed in range(first, first + 8):
        case = random_case(seed)
        objective = "fuel" if seed % 2 == 0 else "steps"
        table, offset = ctg.focused(case.world, case.start, case.start_step, case.goal, objective)
        assert offset == 0
        checked += check_consistent(case.world, table, case.goal, objective, seed)
    assert checked > 1000


@pytest.mark.parametrize("budget", [1, 7, 40])
def test_consistent_when_stopped_early(budget: int, monkeypatch: pytest.MonkeyPatch) -> None:
    """Any stopping point gives a valid table: K is then the first key not settled."""
    monkeypatch.setattr(focused, "SETTLE_BUDGET", budget)
    for seed in range(30, 36):
        case = random_case(seed)
        objective = "fuel" if seed % 2 == 0 else "steps"
        table, _ = ctg.focused(case.world, case.start, case.start_step, case.goal, objective)
        check_consistent(case.world, table, case.goal, objective, (seed, budget))


@pytest.mark.parametrize("objective", ["fuel", "steps"])
def test_never_above_the_exact_cost_to_go_and_exact_at_the_start(objective: str,
                                                                  monkeypatch: pytest.MonkeyPatch) -> None:
    """Every value is at most the exact h* (the whole-grid table of the exact mode), and the start's successors,
    which the search asks about first, get h* itself whenever they lie on an optimal route."""
    checked = 0
    for seed in range(40, 52):
        case = random_case(seed)
        world = replace(case.world, closures=())
        monkeypatch.setattr(ctg, "EXACT", True)
        ctg.clear()
        exact, _ = ctg.cost_to_go(world, case.start, case.start_step, case.goal, objective)
        monkeypatch.setattr(ctg, "EXACT", False)
        ctg.clear()
        table, _ = ctg.focused(world, case.start, case.start_step, case.goal, objective)
        assert table.lo == exact.lo
        for step in range(table.lo, world.last_change_step + 2):
            for cell in _free(world):
                got = effective(world, table, case.goal, objective, cell, step)
                want = effective(world, exact, case.goal, objective, cell, step)
                assert got <= want, (seed, cell, step, got, want)
        # h*(start) through the start's successors: the focused values there equal the exact ones on the best.
        if case.start != case.goal and case.start_step < world.last_change_step:
            options = []
            for action in (*MOVES, WAIT):
                result = transition(world, case.start, math.inf, case.start_step, action)
                if isinstance(result, str):
                    continue
                cost = result.outcome.burn if objective == "fuel" else 1.0
                step = case.start_step + 1
                options.append((cost + effective(world, exact, case.goal, objective, result.cell, step),
                                cost + effective(world, table, case.goal, objective, result.cell, step)))
            best = min((want for want, _ in options), default=math.inf)
            if best < math.inf:
                assert all(got == want for want, got in options if want == best), (seed, options)
                checked += 1
    assert checked >= 6


def test_a_table_serves_queries_from_other_starts() -> None:
    """The table of one query is consistent and admissible for any start (only tightest for its own): checked
    through ``lookup``, which hands it to a later query to the same goal under the same wind."""
    for seed in range(60, 66):
        case = random_case(seed)
        table, _ = ctg.focused(case.world, case.start, case.start_step, case.goal, "fuel")
        other = _free(case.world)[seed % len(_free(case.world))]
        found = ctg.lookup(case.world, case.start_step, case.goal, "fuel")
        assert found is not None and found[0] is table
        again, _ = ctg.focused(case.world, other, case.start_step, case.goal, "fuel")
        assert again is table
        check_consistent(case.world, table, case.goal, "fuel", seed)


@pytest.mark.parametrize("seed", range(4))
def test_reverse_transitions_are_the_outcome_arrays_turned_around(seed: int) -> None:
    world = random_case(seed).world
    tables = world_tables(world)
    for step in range(world.last_change_step + 1):
        landing, burn = phase_pair(world, tables, step).arrays()
        indptr, origin, cost, least = focused.transposed(world, step)
        pairs = sorted((int(v), int(o // 27), int(o % 27), float(c)) for v in range(landing.shape[0])
                       for o, c in zip(origin[indptr[v]:indptr[v + 1]], cost[indptr[v]:indptr[v + 1]], strict=True))
        expected = sorted((int(landing[u, col]), u, col, float(burn[u, col])) for u in range(landing.shape[0])
                          for col in range(27) if landing[u, col] >= 0)
        assert pairs == expected
        moves = burn[:, :26][landing[:, :26] >= 0]
        assert least == (float(moves.min()) if moves.size else math.inf)
        assert np.all(np.diff(indptr) >= 0)


@pytest.mark.parametrize("focused_tables", [True, False])
def test_a_storm_that_moves_the_last_change_is_served_by_the_plans_tables(focused_tables: bool,
                                                                          monkeypatch: pytest.MonkeyPatch) -> None:
    """A closure that ends after the last change moves it: the plan's table (focused, or the whole-grid one of
    ``prepare``) still serves, its time-invariant row repeated up to the new last change, consistent there; a
    world whose wind differs gets none."""
    monkeypatch.setattr(ctg, "FOCUSED", focused_tables)
    served = 0
    for seed in range(70, 76):
        case = random_case(seed)
        world = replace(case.world, closures=())
        if focused_tables:
            table, _ = ctg.focused(world, case.start, case.start_step, case.goal, "fuel")
        else:
            assert ctg.prepare(world, [(case.start, case.start_step, case.goal, "fuel")]) == 1
            table = ctg.lookup(world, case.start_step, case.goal, "fuel")[0]  # type: ignore[index]
        last = world.last_change_step
        cell = next(c for c in _free(world) if c not in (case.start, case.goal))
        stormy = world.with_closure(Closure(last, last + 4, frozenset({cell})))
        assert stormy.last_change_step == last + 4
        found = ctg.lookup(stormy, case.start_step, case.goal, "fuel")
        if table.lo + table.values.shape[0] != last + 1:
            continue  # a window that ends before the last change means the same in both worlds
        assert found is not None
        extended, offset = found
        assert extended.lo + offset == min(case.start_step + 1, last + 4)
        assert extended.lo + extended.values.shape[0] == last + 5  # rows up to the new last change
        check_consistent(stormy, extended, case.goal, "fuel", seed)
        served += 1
        if world.wind.epochs:
            calm = replace(stormy, wind=type(world.wind)(world.size, ()))
            assert ctg.lookup(calm, case.start_step, case.goal, "fuel") is None
    assert served >= 3
