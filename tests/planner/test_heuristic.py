"""The heuristic: exact in calm free space, consistent on every transition of random windy worlds."""

from __future__ import annotations

import math

import numpy as np
import pytest

from planner.cost import outcome
from planner.grid import empty_world
from planner.heuristic import world_bounds
from planner.types import MOVES, WAIT, Cell
from planner.wind import WindEpoch, WindSchedule, uniform_field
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
    windy = WindSchedule(size, (WindEpoch(0, uniform_field(size, (1, 1, 0))), WindEpoch(5, uniform_field(size, (0, 0, 0)))))
    world = empty_world(size, wind=windy)
    early, late = world_bounds(world, 0), world_bounds(world, 5)
    assert early.fuel_to_go(3, 3, 1) < late.fuel_to_go(3, 3, 1) == 4.0
    assert early.step_reach == 2 and late.step_reach == 1
