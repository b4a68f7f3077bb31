"""The world and its frame: cells, pads, closures, phases, and cell <-> geo round trips."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from planner.world.grid import Closure, Frame, World, empty_world
from planner.world.types import Cell
from planner.world.wind import WindEpoch, WindSchedule, uniform_field

FRAME = Frame(origin_lat_deg=47.3977, origin_lon_deg=8.5456, origin_alt_m=488.0, cell_m=10.0, cell_up_m=5.0)


@given(st.integers(-50, 80), st.integers(-50, 80), st.integers(-5, 40))
def test_cell_geo_cell_round_trip(x: int, y: int, z: int) -> None:
    cell = Cell(x, y, z)
    assert FRAME.geo_to_cell(*FRAME.cell_to_geo(cell)) == cell


def test_cell_centre_geometry() -> None:
    lat, lon, alt = FRAME.cell_to_geo(Cell(0, 0, 0))
    assert alt == pytest.approx(488.0 + 2.5)
    east, north, up = FRAME.geo_to_local_m(lat, lon, alt)
    assert (east, north, up) == pytest.approx((5.0, 5.0, 2.5))
    lat2, _, _ = FRAME.cell_to_geo(Cell(0, 100, 0))
    assert (lat2 - lat) * 111_319.5 == pytest.approx(1000.0, rel=1e-3)  # 100 cells of 10 m north
    assert FRAME.offset_from_centre_m(Cell(1, 1, 1), 15.0, 15.0, 10.0) == pytest.approx(2.5)


def test_cells_pads_and_bounds() -> None:
    world = empty_world((3, 3, 2), stations=frozenset({Cell(0, 0, 0)}), safe_zones=frozenset({Cell(1, 1, 1)}))
    world.blocked[2, 2, 1] = True
    assert world.is_obstacle(Cell(2, 2, 1)) and world.is_obstacle(Cell(3, 0, 0))
    assert not world.is_open(Cell(-1, 0, 0), 0)
    assert world.is_pad(Cell(0, 0, 0)) and world.is_station(Cell(0, 0, 0)) and world.is_pad(Cell(1, 1, 1))
    assert not world.is_pad(Cell(1, 0, 0)) and len(list(world.cells())) == 18


def test_closures_phases_and_last_change() -> None:
    size = (3, 3, 2)
    wind = WindSchedule(size, (WindEpoch(0, uniform_field(size, (1, 0, 0))),
                               WindEpoch(6, uniform_field(size, (0, 0, 0)))))
    world = empty_world(size, wind=wind).with_closure(Closure(2, 4, frozenset({Cell(1, 1, 0)})))
    assert world.is_open(Cell(1, 1, 0), 1) and not world.is_open(Cell(1, 1, 0), 2)
    assert not world.is_open(Cell(1, 1, 0), 3) and world.is_open(Cell(1, 1, 0), 4)
    assert world.last_change_step == 6
    phases = [world.phase(s) for s in range(9)]
    assert phases[0] == phases[1] and phases[2] == phases[3] and len(set(phases)) == 4
    assert phases[6] == phases[7] == phases[8]
    forever = world.with_closure(Closure(5, None, frozenset({Cell(0, 0, 0)})))
    assert not forever.is_open(Cell(0, 0, 0), 1000) and world.is_open(Cell(0, 0, 0), 1000)


def test_mismatched_arrays_are_refused() -> None:
    with pytest.raises(ValueError):
        World(size=(2, 2, 2), blocked=np.zeros((2, 2, 3), dtype=bool))
    with pytest.raises(ValueError):
        World(size=(2, 2, 2), blocked=np.zeros((2, 2, 2), dtype=bool), alpha=np.ones((3, 2, 2)))
