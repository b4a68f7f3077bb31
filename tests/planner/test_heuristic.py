"""The heuristic: exact in calm free space, consistent on every transition of random windy worlds."""

from __future__ import annotations

import math

import numpy as np
import pytest

from planner.search.heuristic import world_bounds
from planner.world.cost import outcome
from planner.world.grid import empty_world
from planner.world.types import MOVES, WAIT, Cell
from planner.world.wind import WindEpoch, WindSchedule, uniform_field
from tests.planner.reference import reference_cost
from tests.planner.worlds import random_world


@pytest.mark.parametrize("goal", [Cell(4, 0, 0), Cell(3, 3, 0), Cell(1, 4, 2), Cell(0, 0, 3), Cell(4, 2, 3)])
def test_exact_in_calm_free_space(goal: Cell) -> None:
    world = empty_world((5, 5, 4))
    bounds = world_bounds(world, 0)
    start = Cell(0, 0, 0)
    true = reference_cost(world, start, goal, 0, world.fuel.capacity, 20)
    assert true is not None
    assert bounds.fuel_to_go(goal[0] - start[0], goal[1] - start[1], goal[2] - start[2]) == true[0]
    assert bounds.steps_to_go(goal[0], goal[1], goal[2]) == true[1]


def test_euclidean_is_not_admissible_but_ours_is() -> None:
    size = (9, 1, 1)
    world = empty_world(size, wind=WindSchedule(size, (WindEpoch(0, uniform_field(size, (1, 0, 0))),)))
    true = reference_cost(world, Cell(0, 0, 0), Cell(8, 0, 0), 0, 20.0, 20)
    assert true is not None and true[0] == 2.0
    assert math.dist((0, 0, 0), (8, 0, 0)) > true[0]
    assert world_bounds(world, 0).fuel_to_go(8, 0, 0) <= true[0]


@pytest.mark.parametrize("seed", range(12))
def test_consistent_on_every_transition(seed: int) -> None:
    """h(s) <= burn + h(s') (fuel) and h(s) <= 1 + h(s') (steps) for every legal action, at several steps."""
    world = random_world(seed, epochs=4, period=2)
    rng = np.random.default_rng(seed)
    cells = list(world.cells())
    goals = [cells[int(i)] for i in rng.integers(len(cells), size=3)]
    for step in (0, 1, 2, 3, 5, 9):
        here, there = world_bounds(world, step), world_bounds(world, step + 1)
        for cell in cells:
            if not world.is_open(cell, step):
                continue
            for action in (*MOVES, WAIT):
                result = outcome(world, cell, action, step)
                if isinstance(result, str):
                    continue
                landing = result.landing
                for goal in goals:
                    d0 = (cell[0] - goal[0], cell[1] - goal[1], cell[2] - goal[2])
                    d1 = (landing[0] - goal[0], landing[1] - goal[1], landing[2] - goal[2])
                    assert here.fuel_to_go(*d0) <= result.burn + there.fuel_to_go(*d1) + 1e-9
                    assert here.steps_to_go(*d0) <= 1 + there.steps_to_go(*d1) + 1e-9


def test_later_epochs_only_tighten_the_bound() -> None:
    size = (4, 4, 2)
    windy = WindSchedule(size, (WindEpoch(0, uniform_field(size, (1, 1, 0))),
                                WindEpoch(5, uniform_field(size, (0, 0, 0)))))
    world = empty_world(size, wind=windy)
    early, late = world_bounds(world, 0), world_bounds(world, 5)
    assert early.fuel_to_go(3, 3, 1) < late.fuel_to_go(3, 3, 1) == 4.0
    assert early.step_reach == 2 and late.step_reach == 1


# --- per-goal tables (backward Dijkstra over the relaxed graph) ------------------------------------------

from planner.search.heuristic import goal_table, via_array  # noqa: E402
from planner.world.cost import transition  # noqa: E402


@pytest.mark.parametrize("seed", range(8))
def test_goal_tables_consistent_on_every_transition(seed: int) -> None:
    """For every legal transition at step t (every fuel level of a grid): h_t(s) <= cost + h_{t+1}(s').

    h is the search's full bound: fuel table (with the must-refuel station bound when fuel is short), steps
    table; both nondecreasing in t and zero at the goal.
    """
    world = random_world(seed, epochs=4, period=2, closures=2)
    rng = np.random.default_rng(seed + 77)
    cells = list(world.cells())
    _, ny, nz = world.size
    flat = {cell: (cell[0] * ny + cell[1]) * nz + cell[2] for cell in cells}
    levels = sorted({0.0, 0.5, 1.0, 1.5, 2.5, world.fuel.capacity / 2, world.fuel.capacity})
    checked = 0
    for goal in (cells[int(i)] for i in rng.integers(len(cells), size=3)):
        steps = range(0, world.last_change_step + 2)
        fuel_t = {t: goal_table(world, goal, "fuel", t) for t in (*steps, steps[-1] + 1)}
        steps_t = {t: goal_table(world, goal, "steps", t) for t in fuel_t}
        via_t = {t: via_array(world, goal, t) for t in fuel_t}

        def h(cell: Cell, fuel: float, t: int, fuel_t: dict = fuel_t, via_t: dict = via_t) -> float:  # type: ignore[type-arg]
            d = fuel_t[t][flat[cell]]
            return max(d, via_t[t][flat[cell]]) if fuel < d else d

        for t in steps:
            assert fuel_t[t][flat[goal]] == 0.0 and steps_t[t][flat[goal]] == 0.0  # type: ignore[index]
            assert np.all(fuel_t[t] <= fuel_t[t + 1]) and np.all(steps_t[t] <= steps_t[t + 1])  # type: ignore[operator]
            for cell in cells:
                if cell == goal:
                    continue  # the goal is terminal: the search never expands it
                for action in (*MOVES, WAIT):
                    for fuel in levels:
                        result = transition(world, cell, fuel, t, action)
                        if isinstance(result, str):
                            continue
                        checked += 1
                        nxt = result.cell
                        assert h(cell, fuel, t) <= result.outcome.burn + h(nxt, result.fuel, t + 1), (cell, action)
                        assert steps_t[t][flat[cell]] <= 1 + steps_t[t + 1][flat[nxt]], (cell, action)  # type: ignore[index]
    assert checked > 1000


@pytest.mark.parametrize("seed", range(0, 40, 4))
def test_goal_tables_are_admissible(seed: int) -> None:
    """The fuel table never exceeds the exhaustive reference's optimal burn (also infinite only when unreachable)."""
    world = random_world(seed, epochs=3, period=3)
    rng = np.random.default_rng(seed)
    cells = [c for c in world.cells() if not world.blocked[c]]
    _, ny, nz = world.size
    for _ in range(4):
        start, goal = (cells[int(i)] for i in rng.integers(len(cells), size=2))
        table = goal_table(world, goal, "fuel", 1)
        assert table is not None
        true = reference_cost(world, start, goal, 1, world.fuel.capacity, 14)
        value = table[(start[0] * ny + start[1]) * nz + start[2]]
        if true is None:
            continue
        assert value <= true[0] + 1e-9


def test_goal_table_sees_obstacles_and_wind_the_closed_form_cannot() -> None:
    """A wall forces a detour: the table is exact there (calm air), the closed-form bound is not."""
    size = (7, 7, 1)
    world = empty_world(size)
    world.blocked[3, 0:6, 0] = True
    table = goal_table(world, Cell(6, 0, 0), "fuel", 0)
    assert table is not None
    true = reference_cost(world, Cell(0, 0, 0), Cell(6, 0, 0), 0, math.inf, 40)
    assert true is not None
    assert table[0] == true[0] > world_bounds(world, 0).fuel_to_go(-6, 0, 0)
