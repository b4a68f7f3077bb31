"""The transition function: DESIGN section 2, step by step, on a tiny hand-built world."""

from __future__ import annotations

import numpy as np
import pytest

from planner.world.cost import Outcome, burn, fuel_after, outcome, transition
from planner.world.grid import Closure, FuelParams, World
from planner.world.types import WAIT, Cell
from planner.world.wind import WindEpoch, WindSchedule, field_from_cells


@pytest.mark.parametrize(("move", "wind", "alpha", "expected"), [
    ((1, 0, 0), (0, 0, 0), 1.0, 1.0),
    ((1, 0, 1), (0, 0, 0), 1.0, 2.0),
    ((1, 0, 0), (1, 0, 0), 1.0, 0.5),
    ((1, 0, 0), (-1, 0, 0), 1.0, 2.0),
    ((0, 0, 1), (0, 0, -1), 1.5, 4.5),
    ((1, 1, 0), (1, -1, 0), 1.5, 1.5),
])
def test_burn(move: tuple[int, int, int], wind: tuple[int, int, int], alpha: float, expected: float) -> None:
    assert burn(move, wind, alpha) == expected


SIZE = (4, 3, 2)


def _world() -> World:
    field = field_from_cells(SIZE, [(1, 0, 0, 1, 0, 0), (2, 1, 0, 0, 0, 1), (3, 2, 0, 1, 0, 0), (2, 0, 1, 1, 0, -1)])
    blocked = np.zeros(SIZE, dtype=bool)
    blocked[3, 0, 0] = True
    alpha = np.ones(SIZE)
    alpha[2, 1, 1] = 1.5
    return World(size=SIZE, blocked=blocked, stations=frozenset({Cell(0, 2, 0)}),
                 safe_zones=frozenset({Cell(0, 1, 1)}), alpha=alpha,
                 closures=(Closure(3, 5, frozenset({Cell(1, 1, 0)})),),
                 wind=WindSchedule(SIZE, (WindEpoch(0, field),)), fuel=FuelParams(5.0, 2.0))


def test_wind_blows_into_an_obstacle() -> None:
    assert outcome(_world(), Cell(1, 0, 1), (1, 0, 0), 0) == "blown-into-obstacle"
    tail = outcome(_world(), Cell(0, 0, 0), (1, 0, 0), 0)
    assert isinstance(tail, Outcome) and tail.landing == Cell(2, 0, 0) and tail.burn == 0.5


def test_wind_lifts_and_turbulence_scales_the_burn() -> None:
    result = outcome(_world(), Cell(1, 1, 0), (1, 0, 0), 0)
    assert isinstance(result, Outcome)
    assert result.intended == Cell(2, 1, 0) and result.landing == Cell(2, 1, 1)
    assert result.wind == (0, 0, 1) and result.burn == 1.5  # u.w = 0, alpha 1.5 at the landing cell


def test_wind_is_clipped_at_the_grid_edge() -> None:
    result = outcome(_world(), Cell(2, 2, 0), (1, 0, 0), 0)
    assert isinstance(result, Outcome) and result.landing == Cell(3, 2, 0) and result.burn == 0.5


def test_illegal_actions() -> None:
    world = _world()
    assert outcome(world, Cell(0, 0, 0), (-1, 0, 0), 0) == "out-of-grid"
    assert outcome(world, Cell(2, 0, 0), (1, 0, 0), 0) == "blocked"
    assert outcome(world, Cell(0, 0, 0), WAIT, 0) == "wait-off-pad"
    assert outcome(world, Cell(0, 1, 0), (1, 0, 0), 2) == "blocked"  # (1,1,0) closed at step 3
    assert isinstance(outcome(world, Cell(0, 1, 0), (1, 0, 0), 1), Outcome)


def test_station_refuels_on_arrival_and_wait_but_not_above_capacity() -> None:
    world = _world()
    arrive = transition(world, Cell(0, 1, 0), 1.0, 0, (0, 1, 0))
    assert not isinstance(arrive, str) and arrive.fuel == 2.0  # 1 - 1 + 2
    wait = transition(world, Cell(0, 2, 0), 4.0, 0, WAIT)
    assert not isinstance(wait, str) and wait.fuel == 5.0
    safe = transition(world, Cell(0, 1, 1), 3.0, 0, WAIT)
    assert not isinstance(safe, str) and safe.fuel == 3.0 and safe.outcome.burn == 0.0


def test_never_runs_dry_in_the_air() -> None:
    world = _world()
    assert transition(world, Cell(0, 0, 0), 1.5, 0, (0, 0, 1)) == "out-of-fuel"
    result = outcome(world, Cell(0, 0, 0), (0, 0, 1), 0)
    assert not isinstance(result, str)
    assert fuel_after(world, 2.0, result) == 0.0
