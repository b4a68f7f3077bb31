"""The vehicle's autopilot model: the move it takes towards its waypoint, the burn of a hold, the battery scale.

One model for the whole house: the emulator flies by it (`sitl_sim.vehicle`) and the ground station predicts
flights with it (`groundctl.tracking.predict_flight`), so a predicted flight is the flight the emulator makes.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from planner.world.cost import Outcome, blown, outcome, wind_field
from planner.world.grid import World
from planner.world.types import MOVES, Cell, Move

HOVER_BURN = 1.0
"""Fuel a hold off a pad burns per step, times the cell's alpha: hovering is flying (docs/emulator.md)."""

MAH_PER_FUEL_UNIT = 100.0
"""The emulator's battery: one fuel unit is 100 mAh (BATTERY_STATUS.current_consumed, BATT_CAPACITY)."""


@dataclass(frozen=True, slots=True)
class Choice:
    """The autopilot's decision for one step: a legal move, or a hold because the way is blocked."""

    outcome: Outcome | None
    """The planner's outcome of the chosen move; None when holding."""
    blocked_cell: Cell | None = None
    """When holding: the cell that stopped the move (the obstacle the vehicle reports)."""


def hold_burn(world: World, cell: Cell) -> float:
    """Fuel one step of holding at ``cell`` burns: nothing on a pad (a wait), a hover elsewhere."""
    return 0.0 if world.is_pad(cell) else HOVER_BURN * world.alpha_at(cell)


def _neighbourhood(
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


def choose_move(world: World, cell: Cell, target: Cell, step: int) -> Choice:
    """Pick the move whose wind-displaced landing is ``target`` (or nearest to it) in ``world``.

    The autopilot measures the local wind, so it ranks every move by where the wind puts it: exact landing
    first, then Chebyshev and Euclidean distance to ``target``. Only the best-ranked distance class is
    considered: a real autopilot flies the straight line and stops at an obstacle, it does not invent a
    detour. Among the legal moves of that class it takes the least burn (turbulence included), ties broken
    by the burn without turbulence and then the fixed MOVES order (the order the planner breaks ties in, so
    it repeats the plan's choice). If no move of that class is legal, it holds and reports the cell that
    stopped it.

    Args:
        world: the world the autopilot flies in (the emulator's truth, or the ground station's belief).
        cell: where the vehicle is at ``step``.
        target: the waypoint cell (not ``cell``: waiting on a waypoint is the caller's decision).
        step: the mission step (the transition goes to step + 1).

    Returns:
        The Choice: the planner Outcome of the move to take, or a hold with the blocking cell.
    """
    nx, ny, nz = world.size
    tx, ty, tz = target
    cx, cy, cz = cell
    wind, ox, oy, oz = _neighbourhood(wind_field(world, step), cell)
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
                first_block = intended if result == "blocked" else blown(world, intended, step)[1]
            continue
        legal.append(result)
    if legal:
        # The true burn (with turbulence) decides among legal equals; sort is stable, so the order above stays.
        legal.sort(key=lambda o: o.burn)
        return Choice(legal[0])
    return Choice(None, first_block if first_block is not None else cell)

