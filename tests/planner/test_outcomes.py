"""The compiled outcome arrays equal planner.world.cost's numpy ones, bit for bit, on random worlds."""

from __future__ import annotations

import numpy as np
import pytest

from planner.search.outcomes import outcome_arrays as compiled
from planner.world.cost import outcome_arrays as reference
from planner.world.grid import empty_world
from tests.planner.worlds import random_world


@pytest.mark.parametrize("seed", range(40))
def test_compiled_outcomes_equal_the_numpy_ones(seed: int) -> None:
    world = random_world(seed, max_size=(7, 6, 5))
    for step in range(world.last_change_step + 2):  # calm steps before the first epoch, closures, the final pair
        landing, burned = compiled(world, step)
        want_landing, want_burned = reference(world, step)
        assert landing.dtype == want_landing.dtype and burned.dtype == want_burned.dtype
        assert np.array_equal(landing, want_landing) and np.array_equal(burned, want_burned)


def test_a_calm_world_without_turbulence() -> None:
    world = empty_world((3, 4, 2))
    landing, burned = compiled(world, 0)
    want_landing, want_burned = reference(world, 0)
    assert np.array_equal(landing, want_landing) and np.array_equal(burned, want_burned)
