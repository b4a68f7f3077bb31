"""The transition function: the one physics every consumer uses (search, validator, emulator, referee).

A move from step t to step t+1 (DESIGN section 2):
1. c' = c + u must be inside the grid and open at step t+1.
2. w = W(c') from the field in force at step t; c'' = clip(c' + w); c'' must be open at step t+1.
3. burn C = (1 + [dz != 0] + dw) * alpha(c''), dw = +1 against the wind (u.w < 0), -0.5 with it (u.w > 0).
4. infeasible if f - C < 0; else f' = f - C, and on a station f' = min(f' + R, F).
5. wait (pads only): c'' = c, no burn, no wind; on a station f' = min(f + R, F).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from planner.world.grid import World
from planner.world.types import MOVES, WAIT, Action, Cell, Move, Wind

FUEL_DIGITS = 9
"""Fuel is rounded to this many decimals after every operation, so equal fuel compares equal."""


def burn(move: Move, wind: Wind, alpha: float) -> float:
    """Fuel burned by ``move`` under ``wind`` landing in a cell with turbulence factor ``alpha``."""
    dot = move[0] * wind[0] + move[1] * wind[1] + move[2] * wind[2]
    against = 1.0 if dot < 0 else (-0.5 if dot > 0 else 0.0)
    return (1.0 + (1.0 if move[2] != 0 else 0.0) + against) * alpha


def clip(value: int, size: int) -> int:
    return 0 if value < 0 else (size - 1 if value >= size else value)


def blown(world: World, intended: Cell, step: int) -> tuple[Wind, Cell]:
    """The wind at ``intended`` in force at ``step`` and where it puts a drone aiming there (clipped to the grid)."""
    wind = world.wind_at(intended, step)
    nx, ny, nz = world.size
    return wind, Cell(clip(intended[0] + wind[0], nx), clip(intended[1] + wind[1], ny),
                      clip(intended[2] + wind[2], nz))


@dataclass(frozen=True, slots=True)
class Outcome:
    """Where an action from a cell ends and what it burns, independent of the fuel on board."""

    action: Action
    intended: Cell
    """c' = c + u (c itself for a wait)."""
    landing: Cell
    """c'' after the wind: the cell the drone occupies at the next step."""
    wind: Wind
    burn: float


def outcome(world: World, cell: Cell, action: Action, step: int) -> Outcome | str:
    """The outcome of ``action`` from ``cell`` at ``step``, or the reason it is illegal.

    Reasons: ``"wait-off-pad"``, ``"out-of-grid"``, ``"blocked"`` (c' not open), ``"blown-into-obstacle"``
    (c'' not open), ``"closed"`` (waiting in a cell that closes).
    """
    if action == WAIT:
        if not world.is_pad(cell):
            return "wait-off-pad"
        if not world.is_open(cell, step + 1):
            return "closed"
        return Outcome(WAIT, cell, cell, (0, 0, 0), 0.0)
    dx, dy, dz = action
    intended = Cell(cell[0] + dx, cell[1] + dy, cell[2] + dz)
    if not world.in_bounds(intended):
        return "out-of-grid"
    if not world.is_open(intended, step + 1):
        return "blocked"
    wind, landing = blown(world, intended, step)
    if landing != intended and not world.is_open(landing, step + 1):
        return "blown-into-obstacle"
    return Outcome(action, intended, landing, wind, burn(action, wind, world.alpha_at(landing)))


def fuel_after(world: World, fuel: float, result: Outcome) -> float | None:
    """Fuel on board after ``result``, or None when the burn would take the tank below zero."""
    left = round(fuel - result.burn, FUEL_DIGITS)
    if left < 0:
        return None
    if result.landing in world.stations:
        left = min(round(left + world.fuel.refuel, FUEL_DIGITS), world.fuel.capacity)
    return left


@dataclass(frozen=True, slots=True)
class Transition:
    """A legal step of one drone: ``outcome`` taken with ``fuel_before``, ending with ``fuel`` at ``step``."""

    outcome: Outcome
    fuel_before: float
    fuel: float
    step: int

    @property
    def cell(self) -> Cell:
        return self.outcome.landing


def transition(world: World, cell: Cell, fuel: float, step: int, action: Action) -> Transition | str:
    """Apply ``action`` to the state (cell, fuel, step); return the Transition or the reason it is illegal.

    Reasons are those of :func:`outcome` plus ``"out-of-fuel"``.
    """
    result = outcome(world, cell, action, step)
    if isinstance(result, str):
        return result
    left = fuel_after(world, fuel, result)
    if left is None:
        return "out-of-fuel"
    return Transition(result, fuel, left, step + 1)


# --- batch form ------------------------------------------------------------------------------------------
# The same physics as outcome(), vectorized over every cell and action for one (phase of t, phase of t+1):
# what the search caches and what the heuristic's relaxed graph is built from. tests/planner/test_cost_table.py
# compares the two on every cell and action of many random worlds.

BATCH_ACTIONS: tuple[Action, ...] = (*MOVES, WAIT)
"""Column order of the batch arrays: the 26 moves in MOVES order, then the wait (column 26)."""


def open_mask(world: World, step: int) -> np.ndarray:
    """bool (X, Y, Z): cells inside the grid that are neither obstacles nor closed at ``step``."""
    mask = ~world.blocked
    for closure in world.closures:
        if closure.active(step):
            for cell in closure.cells:
                if world.in_bounds(cell):
                    mask[cell] = False
    return mask


def wind_field(world: World, step: int) -> np.ndarray | None:
    """The int8 (X, Y, Z, 3) field in force at ``step``, or None before the first epoch (calm)."""
    index = world.wind.epoch_index(step)
    return None if index < 0 else world.wind.epochs[index].field


@dataclass(frozen=True)
class _Geometry:
    """Per grid size: flat cell coordinates and, per move, where c' = c + u lies (0 where off the grid)."""

    coords: np.ndarray
    """int64 (3, N): x, y, z of each flat index."""
    inside: list[np.ndarray]
    """Per move, bool (N,): c' is inside the grid."""
    intended: list[np.ndarray]
    """Per move, int64 (N,): the flat index of c' (0 where it is outside, masked by ``inside``)."""


_GEOMETRY: dict[tuple[int, int, int], _Geometry] = {}
_AGAINST = np.array([1.0, 0.0, -0.5])
"""dw indexed by sign(u . w) + 1: +1 against the wind, 0 across it, -0.5 with it."""
_MOVE_COLUMNS = tuple(np.asarray(MOVES, dtype=np.int64)[:, k : k + 1] for k in range(3))
"""dx, dy, dz of the 26 moves in MOVES order, as (26, 1) columns that broadcast against (K,) cells."""


def geometry(size: tuple[int, int, int]) -> _Geometry:
    """The cached index arithmetic for one grid size (shared by the batch outcomes and the heuristic)."""
    found = _GEOMETRY.get(size)
    if found is None:
        nx, ny, nz = size
        coords = np.indices(size, dtype=np.int64).reshape(3, -1)
        inside, intended = [], []
        for dx, dy, dz in MOVES:
            ix, iy, iz = coords[0] + dx, coords[1] + dy, coords[2] + dz
            ok = (ix >= 0) & (ix < nx) & (iy >= 0) & (iy < ny) & (iz >= 0) & (iz < nz)
            inside.append(ok)
            intended.append(np.where(ok, (ix * ny + iy) * nz + iz, 0))
        found = _Geometry(coords, inside, intended)
        _GEOMETRY[size] = found
    return found


def batch_outcomes(open_next: np.ndarray, field: np.ndarray | None, alpha: np.ndarray,
                   pads: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """:func:`outcome` for every cell and action at once (cell-major: one row per cell, see below).

    Same as :func:`batch_outcomes_by_action`, transposed to shape (X*Y*Z, 27).
    """
    landing, burned = batch_outcomes_by_action(open_next, field, alpha, pads)
    return np.ascontiguousarray(landing.T), np.ascontiguousarray(burned.T)


def batch_outcomes_by_action(open_next: np.ndarray, field: np.ndarray | None, alpha: np.ndarray,
                             pads: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """:func:`outcome` for every cell and action at once, for one open mask at t+1 and one wind field at t.

    Args:
        open_next: bool (X, Y, Z), cells open at step t+1 (see :func:`open_mask`).
        field: int8 (X, Y, Z, 3), the wind in force at step t, or None for calm.
        alpha: float (X, Y, Z), the turbulence factor.
        pads: bool (X, Y, Z), stations and safe zones.

    Returns:
        ``(landing, burn)``, both of shape (27, X*Y*Z): per action of BATCH_ACTIONS and flat cell index
        ``(x * Y + y) * Z + z``, the flat index of c'' (-1 where the action is illegal) and its burn (0 where
        illegal).
    """
    size = open_next.shape
    nx, ny, nz = size
    count = nx * ny * nz
    geo = geometry(size)
    xs, ys, zs = geo.coords
    open_flat = open_next.reshape(-1)
    alpha_flat = np.asarray(alpha, dtype=np.float64).reshape(-1)
    winds = None if field is None else [field[..., k].reshape(-1).astype(np.int64) for k in range(3)]
    landing = np.full((len(BATCH_ACTIONS), count), -1, dtype=np.int64)
    burned = np.zeros((len(BATCH_ACTIONS), count), dtype=np.float64)
    for column, (dx, dy, dz) in enumerate(MOVES):
        intended = geo.intended[column]
        ok = geo.inside[column] & open_flat[intended]
        climb = 1.0 + (1.0 if dz != 0 else 0.0)
        if winds is None:
            land = intended
            cost = (climb + 0.0) * alpha_flat[land]
        else:
            wx, wy, wz = winds[0][intended], winds[1][intended], winds[2][intended]
            lx = np.clip(xs + (dx + wx), 0, nx - 1)
            ly = np.clip(ys + (dy + wy), 0, ny - 1)
            lz = np.clip(zs + (dz + wz), 0, nz - 1)
            land = (lx * ny + ly) * nz + lz
            ok &= open_flat[land]  # c'' == c' is open already, so this is outcome()'s "blown-into-obstacle" test
            against = _AGAINST[np.sign(dx * wx + dy * wy + dz * wz) + 1]
            cost = (climb + against) * alpha_flat[land]
        landing[column] = np.where(ok, land, -1)
        burned[column] = np.where(ok, cost, 0.0)
    waits = pads.reshape(-1) & open_flat
    landing[len(MOVES)] = np.where(waits, np.arange(count), -1)
    return landing, burned


def pad_masks(world: World) -> tuple[np.ndarray, np.ndarray]:
    """bool (X, Y, Z) masks of the stations and of all pads (stations and safe zones) inside the grid."""
    stations = np.zeros(world.size, dtype=bool)
    pads = np.zeros(world.size, dtype=bool)
    for cell in world.stations:
        if world.in_bounds(cell):
            stations[cell] = pads[cell] = True
    for cell in world.safe_zones:
        if world.in_bounds(cell):
            pads[cell] = True
    return stations, pads


def outcome_arrays(world: World, step: int) -> tuple[np.ndarray, np.ndarray]:
    """:func:`batch_outcomes` for ``world`` at ``step`` (they depend only on the phases of step and step+1).

    Args:
        world: the world.
        step: the step t the actions are taken at.

    Returns:
        ``(landing, burn)`` as in :func:`batch_outcomes`.
    """
    alpha = world.alpha if world.alpha is not None else np.ones(world.size)
    return batch_outcomes(open_mask(world, step + 1), wind_field(world, step), alpha, pad_masks(world)[1])


def batch_outcomes_rows(open_next: np.ndarray, field: np.ndarray | None, alpha: np.ndarray, pads: np.ndarray,
                        origins: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The rows of :func:`batch_outcomes` for the flat cell indices ``origins`` only (same arithmetic).

    The search patches a cached table with these after a closure or a local wind change, instead of
    recomputing every cell (the rows of cells more than two cells from any change are unchanged).

    Args:
        open_next, field, alpha, pads: as in :func:`batch_outcomes_by_action`.
        origins: int64 (K,) flat cell indices.

    Returns:
        ``(landing, burn)``, both of shape (K, 27), equal to ``batch_outcomes(...)[i][origins]``.
    """
    size = open_next.shape
    nx, ny, nz = size
    geo = geometry(size)
    origins = np.asarray(origins, dtype=np.int64)
    xs, ys, zs = geo.coords[0][origins], geo.coords[1][origins], geo.coords[2][origins]
    open_flat = open_next.reshape(-1)
    alpha_flat = np.asarray(alpha, dtype=np.float64).reshape(-1)
    flat_field = None if field is None else field.reshape(-1, 3)
    landing = np.full((len(BATCH_ACTIONS), origins.size), -1, dtype=np.int64)
    burned = np.zeros((len(BATCH_ACTIONS), origins.size), dtype=np.float64)
    # All 26 moves at once, as (26, K) arrays: a patch is ~100-200 rows, so a loop over the moves paid numpy's
    # per-call overhead 26 times (~1 ms per patch, several patches per replan). Same elementwise arithmetic
    # as the loop of batch_outcomes_by_action (integer index sums, then (climb + against) * alpha), so the
    # rows are bit-identical (tests/planner/test_replan_speed.py::test_rows_equal_the_full_batch).
    dx, dy, dz = _MOVE_COLUMNS
    ix, iy, iz = xs + dx, ys + dy, zs + dz
    inside = (ix >= 0) & (ix < nx) & (iy >= 0) & (iy < ny) & (iz >= 0) & (iz < nz)
    intended = np.where(inside, (ix * ny + iy) * nz + iz, 0)  # 0 off the grid, as geometry() has it
    ok = inside & open_flat[intended]
    climb = np.where(dz != 0, 2.0, 1.0)  # 1.0 + (1.0 if dz != 0 else 0.0)
    if flat_field is None:
        land = intended
        cost = (climb + 0.0) * alpha_flat[land]
    else:
        local = flat_field[intended].astype(np.int64)
        wx, wy, wz = local[..., 0], local[..., 1], local[..., 2]
        lx = np.clip(xs + (dx + wx), 0, nx - 1)
        ly = np.clip(ys + (dy + wy), 0, ny - 1)
        lz = np.clip(zs + (dz + wz), 0, nz - 1)
        land = (lx * ny + ly) * nz + lz
        ok &= open_flat[land]
        against = _AGAINST[np.sign(dx * wx + dy * wy + dz * wz) + 1]
        cost = (climb + against) * alpha_flat[land]
    landing[: len(MOVES)] = np.where(ok, land, -1)
    burned[: len(MOVES)] = np.where(ok, cost, 0.0)
    waits = pads.reshape(-1)[origins] & open_flat[origins]
    landing[len(MOVES)] = np.where(waits, origins, -1)
    return np.ascontiguousarray(landing.T), np.ascontiguousarray(burned.T)
