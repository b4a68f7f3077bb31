"""Wind-compensating move choice: which of the 26 moves lands the vehicle on its next waypoint."""

from __future__ import annotations

from dataclasses import dataclass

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


def _clip(value: int, size: int) -> int:
    return 0 if value < 0 else (size - 1 if value >= size else value)


def choose_move(world: World, wind: list[list[list[list[int]]]] | None, cell: Cell, target: Cell,
                step: int) -> Choice:
    """Pick the move whose wind-displaced landing is ``target`` (or nearest to it) under the true world.

    The vehicle measures the true local wind, so it ranks every move by where the wind really puts it:
    exact landing first, then Chebyshev and Euclidean distance to ``target``, then the least burn, then
    the fixed MOVES order (the order the planner breaks ties in, so it repeats the plan's choice). Only
    the best-ranked distance class is considered: a real autopilot flies the straight line and stops at
    an obstacle, it does not invent a detour. If no move of that class is legal, it holds and reports.

    Args:
        world: the true world (planner physics).
        wind: the field in force at ``step`` as nested lists (``TrueWorld.wind_lists``), None if calm.
        cell: where the vehicle is at ``step``.
        target: the waypoint cell.
        step: the mission step (the transition goes to step + 1).

    Returns:
        The Choice: the planner Outcome of the move to take, or a hold with the blocking cell.
    """
    nx, ny, nz = world.size
    tx, ty, tz = target
    ranked: list[tuple[int, int, float, int, Move, Cell]] = []
    for order, move in enumerate(MOVES):
        ix, iy, iz = cell[0] + move[0], cell[1] + move[1], cell[2] + move[2]
        if not (0 <= ix < nx and 0 <= iy < ny and 0 <= iz < nz):
            continue
        if wind is None:
            lx, ly, lz = ix, iy, iz
            dot = 0
        else:
            wx, wy, wz = wind[ix][iy][iz]
            lx, ly, lz = _clip(ix + wx, nx), _clip(iy + wy, ny), _clip(iz + wz, nz)
            dot = move[0] * wx + move[1] * wy + move[2] * wz
        dx, dy, dz = abs(lx - tx), abs(ly - ty), abs(lz - tz)
        # Burn without turbulence: alpha of the landing cell scales every candidate of one landing alike.
        rough_burn = 1.0 + (1.0 if move[2] else 0.0) + (1.0 if dot < 0 else (-0.5 if dot > 0 else 0.0))
        ranked.append((max(dx, dy, dz), dx * dx + dy * dy + dz * dz, rough_burn, order, move,
                       Cell(ix, iy, iz)))
    if not ranked:
        return Choice(None, cell)
    ranked.sort()
    best_key = ranked[0][:2]
    first_block: Cell | None = None
    legal: list[Outcome] = []
    for cheb, eucl, _burn, _order, move, intended in ranked:
        if (cheb, eucl) != best_key:
            break
        result = outcome(world, cell, move, step)
        if isinstance(result, str):
            if first_block is None:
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
    return Cell(_clip(intended[0] + wx, nx), _clip(intended[1] + wy, ny), _clip(intended[2] + wz, nz))
