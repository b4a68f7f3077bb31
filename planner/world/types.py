"""Coordinate and action types shared by the whole planner (declared once, imported everywhere)."""

from __future__ import annotations

from itertools import product
from typing import Literal, NamedTuple


class Cell(NamedTuple):
    """A grid cell: x east, y north, z up (all zero-based cell indices)."""

    x: int
    y: int
    z: int


Move = tuple[int, int, int]
"""A move (dx, dy, dz), each component in {-1, 0, 1}, not all zero."""

Wind = tuple[int, int, int]
"""A wind displacement (wx, wy, wz), each component in {-1, 0, 1}."""

WAIT: Literal["wait"] = "wait"
"""The wait action: allowed only on a pad (station or safe zone)."""

Action = Move | Literal["wait"]

MOVES: tuple[Move, ...] = tuple((dx, dy, dz) for dx, dy, dz in product((-1, 0, 1), repeat=3)
                               if (dx, dy, dz) != (0, 0, 0))
"""The 26 moves, in a fixed order (the search's successor order, so results are deterministic)."""

NO_WIND: Wind = (0, 0, 0)

Objective = Literal["fuel", "steps"]
