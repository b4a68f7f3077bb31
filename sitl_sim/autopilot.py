"""Wind-compensating move choice: which of the 26 moves lands the vehicle on its next waypoint."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from planner.cost import Outcome, outcome
from planner.grid import World
from planner.types import MOVES, Cell, Move


@dataclass(frozen=True, slots=True)
class Choice:
    """The autopilot's decision for one step: a legal move, or a hold because the way is blocked."""

    outcome: Outcome | None
    """The planner's outcome of the chosen move; None when holding."""
    blocked_cell: Cell | None = None
    """When holding: the cell that stopped the move (the obstacle the vehicle reports)."""


def neighbourhood(
    field: np.ndarray | None, cell: Cell
) -> tuple[list[list[list[list[int]]]] | None, int, int, int]:
    """The wind of the 3x3x3 cells around ``cell`` as nested lists, and the index offset of its corner.

    One small slice per vehicle and step is far cheaper than indexing numpy 26 times (or converting a
    whole 30^3 field to lists at every wind change).
    """
    if field is None:
        return None, 0, 0, 0
    x0, y0, z0 = max(cell[0] - 1, 0), max(cell[1] - 1, 0), max(cell[2] - 1, 0)
    return field[x0 : cell[0] + 2, y0 : cell[1] + 2, z0 : cell[2] + 2].tolist(), x0, y0, z0


def choose_move(world: World, field: np.ndarray | None, cell: Cell, target: Cell, step: int) -> Choice:
    """Pick the move whose wind-displaced landing is ``target`` (or nearest to it) under the true world.

    The vehicle measures the true local wind, so it ranks every move by where the wind really puts it:
    exact landing first, then Chebyshev and Euclidean distance to ``target``, then the least burn, then
    the fixed MOVES order (the order the planner breaks ties in, so it repeats the plan's choice). Only
    the best-ranked distance class is considered: a real autopilot flies the straight line and stops at
    an obstacle, it does not invent a detour. If no move of that class is legal, it holds and reports.

    Args:
        world: the true world (planner physics).
        field: the wind field in force at ``step`` (``TrueWorld.wind_field``), None if calm.
        cell: where the vehicle is at ``step``.
        target: the waypoint cell.
        step: the mission step (the transition goes to step + 1).

    Returns:
        The Choice: the planner Outcome of the move to take, or a hold with the blocking cell.
    """
    nx, ny, nz = world.size
    tx, ty, tz = target
    cx, cy, cz = cell
    wind, ox, oy, oz = neighbourhood(field, cell)
    best: tuple[int, int] | None = None
    group: list[tuple[float, int, Move]] = []
    for order, move in enumerate(MOVES):
        ix, iy, iz = cx + move[0], cy + move[1], cz + move[2]
        if ix < 0 or iy < 0 or iz < 0 or ix >= nx or iy >= ny or iz >= nz:
            continue
        if wind is None:
            lx, ly, lz, dot = ix, iy, iz, 0
        else:
            wx, wy, wz = wind[ix - ox][iy - oy][iz - oz]
            lx, ly, lz = ix + wx, iy + wy, iz + wz
            lx = 0 if lx < 0 else (nx - 1 if lx >= nx else lx)
            ly = 0 if ly < 0 else (ny - 1 if ly >= ny else ly)
            lz = 0 if lz < 0 else (nz - 1 if lz >= nz else lz)
            dot = move[0] * wx + move[1] * wy + move[2] * wz
        dx, dy, dz = abs(lx - tx), abs(ly - ty), abs(lz - tz)
        key = (max(dx, dy, dz), dx * dx + dy * dy + dz * dz)
        if best is not None and key > best:
            continue
        # Burn without turbulence: alpha of the landing cell scales every candidate of one landing alike.
        rough_burn = 1.0 + (1.0 if move[2] else 0.0) + (1.0 if dot < 0 else (-0.5 if dot > 0 else 0.0))
        if best is None or key < best:
            best, group = key, []
        group.append((rough_burn, order, move))
    if best is None:
        return Choice(None, cell)
    group.sort()
    first_block: Cell | None = None
    legal: list[Outcome] = []
    for _burn, _order, move in group:
        result = outcome(world, cell, move, step)
        if isinstance(result, str):
            if first_block is None:
                intended = Cell(cx + move[0], cy + move[1], cz + move[2])
                first_block = intended if result == "blocked" else _landing_of(world, intended, step)
            continue
        legal.append(result)
    if legal:
        # The true burn (with turbulence) decides among legal equals; sort is stable, so MOVES order stays.
        legal.sort(key=lambda o: o.burn)
        return Choice(legal[0])
    return Choice(None, first_block if first_block is not None else cell)


def _landing_of(world: World, intended: Cell, step: int) -> Cell:
    wx, wy, wz = world.wind_at(intended, step)
    nx, ny, nz = world.size
    return Cell(
        min(max(intended[0] + wx, 0), nx - 1),
        min(max(intended[1] + wy, 0), ny - 1),
        min(max(intended[2] + wz, 0), nz - 1),
    )
