"""The batch outcome arrays are the same physics as planner.world.cost.outcome, on every cell and action."""

from __future__ import annotations

import numpy as np
import pytest

from planner.world.cost import BATCH_ACTIONS, outcome, outcome_arrays
from planner.world.grid import Closure, World, empty_world
from planner.world.types import WAIT, Cell
from planner.world.wind import WindEpoch, WindSchedule, uniform_field
from tests.planner.worlds import random_world


def _compare(world: World, step: int) -> int:
    """Assert the arrays equal outcome() everywhere at ``step``; return how many legal actions there were."""
    landing, burned = outcome_arrays(world, step)
    _, ny, nz = world.size
    legal = 0
    for cell in world.cells():
        idx = (cell[0] * ny + cell[1]) * nz + cell[2]
        for column, action in enumerate(BATCH_ACTIONS):
            expected = outcome(world, cell, action, step)
            where = f"step {step} cell {tuple(cell)} action {action}"
            if isinstance(expected, str):
                assert landing[idx, column] == -1, f"{where}: outcome says {expected}, table lands"
                continue
            legal += 1
            lx = expected.landing
            assert landing[idx, column] == (lx[0] * ny + lx[1]) * nz + lx[2], where
            assert burned[idx, column] == expected.burn, where  # bit-identical: same arithmetic
    return legal


@pytest.mark.parametrize("seed", range(40))
def test_matches_outcome_on_random_worlds(seed: int) -> None:
    """Obstacles, pads, turbulence, full 3D wind (also at the edges, so clipping), closures, several epochs."""
    world = random_world(seed, epochs=3, period=2, closures=2)
    legal = sum(_compare(world, step) for step in range(world.last_change_step + 2))
    assert legal > 0


def test_edge_wind_clips_and_pads_wait() -> None:
    """Wind pushing off every face clips to the grid; waits only on open pads; a closed landing is illegal."""
    size = (3, 3, 3)
    schedule = WindSchedule(size, (WindEpoch(0, uniform_field(size, (1, -1, 1))),
                                   WindEpoch(2, uniform_field(size, (-1, 1, -1)))))
    alpha = np.ones(size)
    alpha[2, 0, 2] = 1.5
    world = empty_world(size, wind=schedule, alpha=alpha, stations=frozenset({Cell(1, 1, 1)}),
                        safe_zones=frozenset({Cell(0, 0, 0)}),
                        closures=(Closure(1, 3, frozenset({Cell(0, 0, 0), Cell(2, 2, 0)})),))
    world.blocked[1, 2, 1] = True
    for step in range(5):
        _compare(world, step)
    landing, burned = outcome_arrays(world, 0)
    wait = BATCH_ACTIONS.index(WAIT)
    assert landing[0, wait] == -1  # the safe zone (0,0,0) is closed at step 1
    assert landing[13, wait] == 13  # the station (1,1,1) is open
    up = BATCH_ACTIONS.index((1, 0, 1))
    # From (1,1,1) c' = (2,1,2); wind (1,-1,1) clips to (2,0,2), alpha 1.5, with the wind: (2 - 0.5) * 1.5.
    assert landing[13, up] == (2 * 3 + 0) * 3 + 2 and burned[13, up] == 2.25
