"""The autopilot's move choice: exact wind compensation, tie-breaks, and holding at obstacles."""

from __future__ import annotations

import numpy as np

from planner.world.autopilot import choose_move
from planner.world.cost import outcome
from planner.world.grid import World, empty_world
from planner.world.types import Cell
from planner.world.wind import WindEpoch, WindSchedule, uniform_field

SIZE = (6, 6, 3)


def blocked_world(size, cells) -> World:
    blocked = np.zeros(size, dtype=bool)
    for c in cells:
        blocked[c] = True
    return World(size=size, blocked=blocked)


def test_calm_moves_straight_to_the_neighbour():
    world = empty_world(SIZE)
    choice = choose_move(world, Cell(2, 2, 1), Cell(3, 2, 1), 0)
    assert choice.outcome is not None and choice.outcome.landing == Cell(3, 2, 1)
    assert choice.outcome.action == (1, 0, 0)


def test_compensates_a_crosswind_to_land_exactly():
    wind = WindSchedule(SIZE, (WindEpoch(0, uniform_field(SIZE, (0, 1, 0))),))
    world = empty_world(SIZE, wind=wind)
    choice = choose_move(world, Cell(2, 2, 1), Cell(3, 2, 1), 0)
    assert choice.outcome is not None
    assert choice.outcome.landing == Cell(3, 2, 1)
    # it must head south-east so the northerly drift puts it on the waypoint
    assert choice.outcome.action == (1, -1, 0)
    assert choice.outcome == outcome(world, Cell(2, 2, 1), (1, -1, 0), 0)


def test_tailwind_two_cells_uses_the_cheapest_move():
    wind = WindSchedule(SIZE, (WindEpoch(0, uniform_field(SIZE, (1, 0, 0))),))
    world = empty_world(SIZE, wind=wind)
    choice = choose_move(world, Cell(1, 2, 1), Cell(3, 2, 1), 0)
    assert choice.outcome is not None and choice.outcome.landing == Cell(3, 2, 1)
    assert choice.outcome.action == (1, 0, 0) and choice.outcome.burn == 0.5


def test_wind_that_cannot_be_beaten_gets_as_near_as_possible():
    wind = WindSchedule(SIZE, (WindEpoch(0, uniform_field(SIZE, (-1, 0, 0))),))
    world = empty_world(SIZE, wind=wind)
    choice = choose_move(world, Cell(2, 2, 1), Cell(4, 2, 1), 0)
    assert choice.outcome is not None
    assert choice.outcome.landing == Cell(2, 2, 1)  # a headwind cancels the move: best it can do


def test_holds_and_names_the_obstacle():
    world = blocked_world(SIZE, [Cell(3, 2, 1)])
    choice = choose_move(world, Cell(2, 2, 1), Cell(4, 2, 1), 0)
    assert choice.outcome is None
    assert choice.blocked_cell == Cell(3, 2, 1)
