"""The batch outcome arrays of one phase pair in one compiled pass (planner.world.cost.outcome_arrays's arithmetic).

planner.world.cost.batch_outcomes builds them with 26 rounds of whole-grid numpy operations and a transpose:
0.5 s a pair on 64^3, and a windy 64^3 fleet plan builds 11 pairs (5.4 of its 14 s). One loop over cells and
actions writes the cell-major rows directly. The arithmetic is the same expressions in the same order, so the
arrays are equal bit for bit (tests/planner/test_outcomes.py).
"""

from __future__ import annotations

import numba
import numpy as np

from planner.world.cost import open_mask, pad_masks, wind_field
from planner.world.grid import World
from planner.world.types import MOVES

_MOVES = np.asarray(MOVES, dtype=np.int64)
_NO_WIND = np.zeros((0, 3), dtype=np.int64)


@numba.njit(cache=True)
def _fill(open_flat: np.ndarray, wind: np.ndarray, alpha: np.ndarray, pads: np.ndarray, nx: int, ny: int,
          nz: int, moves: np.ndarray, landing: np.ndarray, burned: np.ndarray) -> None:  # pragma: no cover
    windy = wind.shape[0] > 0
    for x in range(nx):
        for y in range(ny):
            for z in range(nz):
                i = (x * ny + y) * nz + z
                for c in range(moves.shape[0]):
                    dx, dy, dz = moves[c, 0], moves[c, 1], moves[c, 2]
                    ix, iy, iz = x + dx, y + dy, z + dz
                    landing[i, c] = -1
                    burned[i, c] = 0.0
                    if ix < 0 or ix >= nx or iy < 0 or iy >= ny or iz < 0 or iz >= nz:
                        continue
                    intended = (ix * ny + iy) * nz + iz
                    if not open_flat[intended]:
                        continue
                    climb = 2.0 if dz != 0 else 1.0
                    if windy:
                        wx, wy, wz = wind[intended, 0], wind[intended, 1], wind[intended, 2]
                        lx = min(max(x + (dx + wx), 0), nx - 1)
                        ly = min(max(y + (dy + wy), 0), ny - 1)
                        lz = min(max(z + (dz + wz), 0), nz - 1)
                        land = (lx * ny + ly) * nz + lz
                        if not open_flat[land]:
                            continue  # blown into an obstacle or a closed cell
                        dot = dx * wx + dy * wy + dz * wz
                        against = 1.0 if dot < 0 else (-0.5 if dot > 0 else 0.0)
                        landing[i, c] = land
                        burned[i, c] = (climb + against) * alpha[land]
                    else:
                        landing[i, c] = intended
                        burned[i, c] = (climb + 0.0) * alpha[intended]
                wait = moves.shape[0]
                landing[i, wait] = i if (pads[i] and open_flat[i]) else -1
                burned[i, wait] = 0.0


def outcome_arrays(world: World, step: int) -> tuple[np.ndarray, np.ndarray]:
    """planner.world.cost.outcome_arrays(world, step), computed in one compiled pass (same values).

    Returns:
        ``(landing, burn)``: int64 and float64 of shape (X*Y*Z, 27), one row per flat cell, columns in
        planner.world.cost.BATCH_ACTIONS order; landing -1 and burn 0 where the action is illegal.
    """
    nx, ny, nz = world.size
    count = nx * ny * nz
    alpha = world.alpha if world.alpha is not None else np.ones(world.size)
    field = wind_field(world, step)
    wind = _NO_WIND if field is None else np.ascontiguousarray(field.reshape(-1, 3), dtype=np.int64)
    landing = np.empty((count, len(MOVES) + 1), dtype=np.int64)
    burned = np.empty((count, len(MOVES) + 1), dtype=np.float64)
    _fill(np.ascontiguousarray(open_mask(world, step + 1).reshape(-1)), wind,
          np.ascontiguousarray(alpha, dtype=np.float64).reshape(-1),
          np.ascontiguousarray(pad_masks(world)[1].reshape(-1)), nx, ny, nz, _MOVES, landing, burned)
    return landing, burned
