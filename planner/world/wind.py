"""Wind fields that change by epoch: explicit schedules and seeded generators."""

from __future__ import annotations

from bisect import bisect_right
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from planner.world.types import Cell, Wind


@dataclass(frozen=True, eq=False)
class WindEpoch:
    """One wind field, in force from ``from_step`` until the next epoch starts."""

    from_step: int
    field: np.ndarray
    """int8 array of shape (X, Y, Z, 3): the displacement (wx, wy, wz) of each cell, components in {-1, 0, 1}."""


@dataclass(frozen=True, eq=False)
class WindSchedule:
    """A piecewise-constant wind field: the field in force at step t is the last epoch with from_step <= t.

    Steps before the first epoch have no wind.
    """

    size: tuple[int, int, int]
    epochs: tuple[WindEpoch, ...] = ()

    def __post_init__(self) -> None:
        starts = [e.from_step for e in self.epochs]
        if starts != sorted(set(starts)):
            raise ValueError("wind epochs must have strictly increasing from_step")
        for epoch in self.epochs:
            if epoch.field.shape != (*self.size, 3):
                raise ValueError(f"wind field shape {epoch.field.shape} does not match grid {self.size}")
        object.__setattr__(self, "_starts", starts)

    def epoch_index(self, step: int) -> int:
        """Index of the epoch in force at ``step``, or -1 before the first epoch (calm)."""
        return bisect_right(self._starts, step) - 1  # type: ignore[attr-defined]

    def at(self, cell: Cell, step: int) -> Wind:
        """The wind displacement at ``cell`` in force at ``step``."""
        index = self.epoch_index(step)
        if index < 0:
            return (0, 0, 0)
        wx, wy, wz = self.epochs[index].field[cell]
        return (int(wx), int(wy), int(wz))

    @property
    def change_steps(self) -> list[int]:
        """The steps at which the field changes."""
        return list(self._starts)  # type: ignore[attr-defined]

    def is_calm(self) -> bool:
        """True when no epoch has any non-zero wind."""
        return all(not e.field.any() for e in self.epochs)

    def with_epoch(self, epoch: WindEpoch) -> WindSchedule:
        """A schedule where ``epoch`` replaces everything from its from_step on (a new forecast or report)."""
        kept = tuple(e for e in self.epochs if e.from_step < epoch.from_step)
        return WindSchedule(self.size, (*kept, epoch))


def calm(size: tuple[int, int, int]) -> WindSchedule:
    """A schedule with no wind at all."""
    return WindSchedule(size, ())


def uniform_field(size: tuple[int, int, int], wind: Wind) -> np.ndarray:
    """A field with the same displacement in every cell."""
    field = np.zeros((*size, 3), dtype=np.int8)
    field[...] = np.asarray(wind, dtype=np.int8)
    return field


def field_from_cells(size: tuple[int, int, int], cells: Sequence[tuple[int, int, int, int, int, int]],
                     prevailing: Wind = (0, 0, 0)) -> np.ndarray:
    """A field that is ``prevailing`` everywhere except the listed ``(x, y, z, wx, wy, wz)`` cells."""
    field = uniform_field(size, prevailing)
    for x, y, z, wx, wy, wz in cells:
        field[x, y, z] = (wx, wy, wz)
    return field


def banded_field(size: tuple[int, int, int], band_winds: Sequence[Wind], variation: float,
                 rng: np.random.Generator) -> np.ndarray:
    """Prevailing wind per altitude band plus local variation.

    The z range is cut into ``len(band_winds)`` equal bands, each with its prevailing displacement; then a
    fraction ``variation`` of the cells gets an independent random displacement (gusts, eddies).
    """
    if not band_winds:
        raise ValueError("banded_field needs at least one band")
    nx, ny, nz = size
    field = np.zeros((*size, 3), dtype=np.int8)
    bands = len(band_winds)
    for z in range(nz):
        field[:, :, z] = np.asarray(band_winds[min(z * bands // nz, bands - 1)], dtype=np.int8)
    if variation > 0:
        gusty = rng.random(size) < variation
        field[gusty] = rng.integers(-1, 2, size=(int(gusty.sum()), 3), dtype=np.int8)
    return field


def seeded_schedule(size: tuple[int, int, int], *, seed: int, period: int, epochs: int, bands: int = 3,
                    variation: float = 0.1, calm_probability: float = 0.3,
                    vertical: bool = False) -> WindSchedule:
    """A seeded schedule of ``epochs`` fields, a new one every ``period`` steps from step 0.

    Each epoch draws a prevailing horizontal displacement per altitude band (calm with ``calm_probability``),
    plus local variation. Vertical components appear only in the variation, and only when ``vertical``.
    """
    if period < 1 or epochs < 1:
        raise ValueError("seeded wind needs period >= 1 and epochs >= 1")
    rng = np.random.default_rng(seed)
    result = []
    for index in range(epochs):
        band_winds: list[Wind] = []
        for _ in range(bands):
            if rng.random() < calm_probability:
                band_winds.append((0, 0, 0))
            else:
                wx, wy = 0, 0
                while wx == 0 and wy == 0:
                    wx, wy = (int(v) for v in rng.integers(-1, 2, size=2))
                band_winds.append((wx, wy, 0))
        field = banded_field(size, band_winds, variation, rng)
        if not vertical:
            field[..., 2] = 0
        result.append(WindEpoch(index * period, field))
    return WindSchedule(size, tuple(result))
