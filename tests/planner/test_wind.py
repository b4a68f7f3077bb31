"""Wind schedules: epochs, fields, seeded generators."""

from __future__ import annotations

import numpy as np
import pytest

from planner.world.types import Cell
from planner.world.wind import (
    WindEpoch,
    WindSchedule,
    banded_field,
    calm,
    field_from_cells,
    seeded_schedule,
    uniform_field,
)

SIZE = (3, 3, 3)


def test_epoch_in_force_and_calm_before_the_first() -> None:
    schedule = WindSchedule(SIZE, (WindEpoch(2, uniform_field(SIZE, (1, 0, 0))),
                                   WindEpoch(5, uniform_field(SIZE, (0, -1, 0)))))
    assert schedule.at(Cell(1, 1, 1), 0) == (0, 0, 0) and schedule.epoch_index(1) == -1
    assert schedule.at(Cell(1, 1, 1), 2) == (1, 0, 0) and schedule.at(Cell(0, 0, 0), 4) == (1, 0, 0)
    assert schedule.at(Cell(2, 2, 2), 5) == (0, -1, 0) and schedule.at(Cell(2, 2, 2), 99) == (0, -1, 0)
    assert schedule.change_steps == [2, 5] and not schedule.is_calm() and calm(SIZE).is_calm()


def test_with_epoch_replaces_the_future() -> None:
    schedule = WindSchedule(SIZE, (WindEpoch(0, uniform_field(SIZE, (1, 0, 0))),
                                   WindEpoch(5, uniform_field(SIZE, (0, -1, 0)))))
    updated = schedule.with_epoch(WindEpoch(3, uniform_field(SIZE, (0, 0, 1))))
    assert updated.change_steps == [0, 3] and updated.at(Cell(0, 0, 0), 7) == (0, 0, 1)


def test_bad_schedules_are_refused() -> None:
    with pytest.raises(ValueError):
        WindSchedule(SIZE, (WindEpoch(3, uniform_field(SIZE, (1, 0, 0))), WindEpoch(3, uniform_field(SIZE, (1, 0, 0)))))
    with pytest.raises(ValueError):
        WindSchedule(SIZE, (WindEpoch(0, uniform_field((2, 2, 2), (1, 0, 0))),))
    with pytest.raises(ValueError):
        seeded_schedule(SIZE, seed=1, period=0, epochs=1)


def test_field_from_cells_overrides_the_prevailing_wind() -> None:
    field = field_from_cells(SIZE, [(1, 2, 0, -1, 0, 1)], prevailing=(1, 1, 0))
    assert tuple(field[1, 2, 0]) == (-1, 0, 1) and tuple(field[0, 0, 0]) == (1, 1, 0)


def test_banded_field_has_one_prevailing_wind_per_band() -> None:
    field = banded_field((2, 2, 6), [(1, 0, 0), (0, 1, 0), (-1, 0, 0)], 0.0, np.random.default_rng(0))
    assert tuple(field[0, 0, 0]) == (1, 0, 0) and tuple(field[1, 1, 3]) == (0, 1, 0)
    assert tuple(field[0, 1, 5]) == (-1, 0, 0)


def test_seeded_schedule_is_reproducible_and_horizontal_by_default() -> None:
    a = seeded_schedule((6, 6, 6), seed=4, period=5, epochs=3)
    b = seeded_schedule((6, 6, 6), seed=4, period=5, epochs=3)
    assert a.change_steps == [0, 5, 10]
    assert all(np.array_equal(x.field, y.field) for x, y in zip(a.epochs, b.epochs, strict=True))
    assert all(not e.field[..., 2].any() for e in a.epochs)
    assert set(np.unique(np.concatenate([e.field.ravel() for e in a.epochs]))) <= {-1, 0, 1}
