"""The search's outcome-table cache: per world and phase pair, the batch outcome arrays (shared by content)."""

from __future__ import annotations

from collections import OrderedDict
from collections.abc import Sequence
from dataclasses import dataclass, field
from weakref import WeakKeyDictionary

import numpy as np

from planner.search.heuristic import world_digests
from planner.search.outcomes import outcome_arrays
from planner.world.cost import batch_outcomes_rows, open_mask, pad_masks
from planner.world.grid import World
from planner.world.types import Cell

Row = list[tuple[int, Cell, float, bool, int]]
"""Legal actions from one cell under one phase pair: (landing index, landing, burn, station?, action column)."""

_NO_OVER = np.zeros(0, dtype=np.int64)
_NO_PATCH_LANDING = np.zeros((0, 27), dtype=np.int64)
_NO_PATCH_BURN = np.zeros((0, 27), dtype=np.float64)

KernelPair = tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]
"""What the search kernel reads of a pair: (landing, burn, override, patch landing, patch burn); row ``idx``
is ``patch[override[idx]]`` where override is non-empty and ``override[idx] >= 0``, else ``landing[idx]``."""


@dataclass
class _Pair:
    """The batch outcome arrays of one (phase of t, phase of t+1).

    A pair derived from another after a small change shares the other's arrays and overrides the changed
    cells' rows with ``patch``; the search kernel reads the patch through an override index, so a derived
    pair never copies the ~12 MB of its base (``arrays()`` materializes it for the vectorized callers).
    """

    landing: np.ndarray
    burn: np.ndarray
    rows: list[Row | None]
    """Python rows built by ``_row`` (tests and debugging only: the search reads the arrays)."""
    patch: tuple[np.ndarray, np.ndarray, np.ndarray] | None = None
    """(origins, landing rows, burn rows) that replace those of ``landing`` and ``burn``."""
    kernel: KernelPair | None = field(default=None, repr=False)
    """The kernel view (built once; it keeps the arrays it points at alive even after ``arrays()``)."""
    transposed: tuple[np.ndarray, np.ndarray, np.ndarray, float] | None = field(default=None, repr=False)
    """The reverse transitions (planner.search.focused.transposed), built on first use."""

    def arrays(self) -> tuple[np.ndarray, np.ndarray]:
        """The full (landing, burn) arrays, with the patch applied (materialized once, on first use)."""
        if self.patch is not None:
            origins, landing, burned = self.patch
            self.landing, self.burn = self.landing.copy(), self.burn.copy()
            self.landing[origins], self.burn[origins] = landing, burned
            self.patch = None
        return self.landing, self.burn

    def kernel_view(self) -> KernelPair:
        """The arrays the search kernel reads (see KernelPair)."""
        if self.kernel is None:
            if self.patch is None:
                self.kernel = (self.landing, self.burn, _NO_OVER, _NO_PATCH_LANDING, _NO_PATCH_BURN)
            else:
                origins, landing, burned = self.patch
                over = np.full(self.landing.shape[0], -1, dtype=np.int64)
                over[origins] = np.arange(origins.size)
                self.kernel = (self.landing, self.burn, over, np.ascontiguousarray(landing, dtype=np.int64),
                               np.ascontiguousarray(burned, dtype=np.float64))
        return self.kernel

    def row_arrays(self, idx: int) -> tuple[np.ndarray, np.ndarray]:
        """The (landing, burn) row of cell ``idx``, with the patch applied."""
        landing, burn, over, patch_landing, patch_burn = self.kernel_view()
        if over.size and over[idx] >= 0:
            return patch_landing[over[idx]], patch_burn[over[idx]]
        return landing[idx], burn[idx]


@dataclass
class _Content:
    """What a pair's arrays depend on besides the static world: the wind field at t and closed cells at t+1."""

    field_digest: bytes | None
    field: np.ndarray | None
    closed: frozenset[int]
    pair: _Pair
    packed: np.ndarray | None = None
    """``field`` packed one integer per cell (``_packed``), made on the first comparison."""


class FlatCells(Sequence[Cell]):
    """The cells of a grid by flat index (x * Y + y) * Z + z, each made when asked for: a list of them cost a
    64^3 plan 0.27 s, and a search reads only its route's."""

    def __init__(self, size: tuple[int, int, int]) -> None:
        self._ny, self._nz = size[1], size[2]
        self._count = size[0] * size[1] * size[2]

    def __len__(self) -> int:
        return self._count

    def __getitem__(self, index: int) -> Cell:  # type: ignore[override]
        if index < 0:
            index += self._count
        if not 0 <= index < self._count:
            raise IndexError(index)
        rest, z = divmod(index, self._nz)
        x, y = divmod(rest, self._ny)
        return Cell(x, y, z)


@dataclass
class _Static:
    """Shared by every World with the same grid, obstacles, turbulence and pads (with_closure/with_wind keep
    them): flat cells, station flags and an LRU of pairs by content, so a replan's new World reuses them."""

    cells: FlatCells
    station: list[bool]
    dyadic: bool
    """Every burn is a multiple of 1/256 (alpha values are): sums are exact in binary floating point."""
    pairs: OrderedDict[tuple[object, ...], _Content]
    station_flags: np.ndarray
    """uint8 per flat cell: 1 on a station (the kernel's form of ``station``)."""


@dataclass
class Tables:
    """Per-world view: the shared static part and, per phase pair of this world, its pair."""

    cells: FlatCells
    station: list[bool]
    pairs: dict[tuple[int, int], _Pair]
    dyadic: bool
    static: _Static
    kernel: object | None = None
    """planner.search.astar's per-world kernel state (pair lists and slots), built on the first search."""


_TABLES: WeakKeyDictionary[World, Tables] = WeakKeyDictionary()
_STATICS: OrderedDict[tuple[object, ...], _Static] = OrderedDict()
_STATIC_LIMIT = 4
"""Static parts kept (grids in use at once: a mission, its replans and a benchmark's worlds)."""
_PAIR_BUDGET_CELLS = 1_500_000
"""Pairs kept per static part: this many cells' worth (0.43 KB of arrays per cell, plus rows), at least 16
(a mission's phases); 55 pairs on 30^3. Derived pairs share their base's arrays, so they cost less."""
_PATCH_MAX_CHANGED = 256
"""A pair is derived from a cached one when at most this many cells differ (open flag or wind)."""


def clear_static_parts() -> None:
    """Forget every grid's static part and the outcome arrays it keeps (benchmarks that plan a world again from
    cold caches)."""
    _STATICS.clear()


def world_tables(world: World) -> Tables:
    found = _TABLES.get(world)
    if found is None:
        blocked, alpha_digest, _ = world_digests(world)
        key = (world.size, blocked, alpha_digest, world.stations, world.safe_zones)
        static = _STATICS.get(key)
        if static is None:
            cells = FlatCells(world.size)
            alpha = world.alpha if world.alpha is not None else np.ones(1)
            station_mask = pad_masks(world)[0].reshape(-1)
            dyadic = bool(np.all(alpha * 64 == np.round(alpha * 64))) and float(np.max(alpha)) < 1e6
            static = _Static(cells, station_mask.tolist(), dyadic, OrderedDict(), station_mask.astype(np.uint8))
            _STATICS[key] = static
            while len(_STATICS) > _STATIC_LIMIT:
                _STATICS.popitem(last=False)
        else:
            _STATICS.move_to_end(key)
        found = Tables(static.cells, static.station, {}, static.dyadic, static)
        _TABLES[world] = found
    return found


def cell_index(world: World, cell: Cell) -> int:
    _, ny, nz = world.size
    return (cell[0] * ny + cell[1]) * nz + cell[2]


def _closed_at(world: World, step: int) -> frozenset[int]:
    """Flat indices of the in-grid cells closed by a closure at ``step`` (the open mask minus the obstacles)."""
    _, ny, nz = world.size
    return frozenset((c[0] * ny + c[1]) * nz + c[2] for closure in world.closures if closure.active(step)
                     for c in closure.cells if world.in_bounds(c))


def phase_pair(world: World, tables: Tables, step: int) -> _Pair:
    """The outcome arrays for the phases of ``step`` and ``step + 1`` (built once per content, see _Static)."""
    key = (world.phase(step), world.phase(step + 1))
    found = tables.pairs.get(key)
    if found is None:
        index = world.wind.epoch_index(step)
        field = None if index < 0 else world.wind.epochs[index].field
        digest = None if index < 0 else world_digests(world)[2][index]
        closed = _closed_at(world, step + 1)
        content_key = (digest, closed)
        static = tables.static
        content = static.pairs.get(content_key)
        if content is None:
            content = _Content(digest, field, closed, _derive(world, tables, step, field, digest, closed))
            static.pairs[content_key] = content
            while len(static.pairs) > max(16, _PAIR_BUDGET_CELLS // max(1, len(tables.cells))):
                static.pairs.popitem(last=False)
        else:
            static.pairs.move_to_end(content_key)
        found = content.pair
        tables.pairs[key] = found
    return found


def _near(world: World, changed: np.ndarray, reach: int) -> np.ndarray:
    """Flat indices of the cells within Chebyshev distance ``reach`` of the flat indices ``changed``."""
    nx, ny, nz = world.size
    coords = np.stack(np.unravel_index(changed, world.size), axis=1)
    offsets = np.indices((2 * reach + 1,) * 3).reshape(3, -1).T - reach
    around = (coords[:, None, :] + offsets[None, :, :]).reshape(-1, 3)
    ok = ((around >= 0) & (around < np.asarray([nx, ny, nz]))).all(axis=1)
    around = around[ok]
    return np.unique((around[:, 0] * ny + around[:, 1]) * nz + around[:, 2])


def _derive(world: World, tables: Tables, step: int, field: np.ndarray | None, digest: bytes | None,
            closed: frozenset[int]) -> _Pair:
    """A new pair: patched from a cached one that differs in few cells, else computed in full.

    Which rows can change: a cell whose open flag changes affects the moves that aim at it (origins within 1)
    and that are blown into it (origins within 2) and its own wait; a cell whose wind changes affects only
    the moves aiming at it (origins within 1). Every other row of the batch arrays is the same function of
    the same inputs, so it is reused.
    """
    base: _Content | None = None
    best_changed = _PATCH_MAX_CHANGED + 1
    best_winds = np.zeros(0, dtype=np.int64)
    packed: np.ndarray | None = None  # _packed(field), made once on the first comparison that needs it
    for content in reversed(tables.static.pairs.values()):
        if (content.field is None) != (field is None):
            continue
        extra = len(content.closed ^ closed)
        if extra >= best_changed:
            continue
        if content.field_digest == digest:
            winds = np.zeros(0, dtype=np.int64)
        elif field is not None and content.field is not None:
            if packed is None and (content.field_digest, digest) not in _FIELD_DIFFS:
                packed = _packed(field)
            winds = _field_diff(content, field, digest, packed)
        else:
            continue
        if extra + winds.size < best_changed:
            base, best_changed, best_winds = content, extra + winds.size, winds
            if best_changed == 0:
                break
    near: np.ndarray | None = None
    if base is not None:
        parts = [np.zeros(0, dtype=np.int64)]
        extra_cells = base.closed ^ closed
        if extra_cells:
            parts.append(_near(world, np.fromiter(extra_cells, dtype=np.int64), 2))
        if best_winds.size:
            parts.append(_near(world, best_winds, 1))
        near = np.unique(np.concatenate(parts))
    if base is None or near is None:
        landing, burned = outcome_arrays(world, step)
        return _Pair(landing, burned, [None] * len(tables.cells))
    source = base.pair
    alpha = world.alpha if world.alpha is not None else np.ones(world.size)
    land_rows, burn_rows = batch_outcomes_rows(open_mask(world, step + 1), field, alpha, pad_masks(world)[1],
                                               near)
    origins = near
    if source.patch is not None:  # carry the base's own patch over (its rows not recomputed here)
        old_origins, old_land, old_burn = source.patch
        keep = ~np.isin(old_origins, near)
        origins = np.concatenate((old_origins[keep], near))
        land_rows = np.concatenate((old_land[keep], land_rows))
        burn_rows = np.concatenate((old_burn[keep], burn_rows))
    if origins.size * 8 > len(tables.cells):  # a large patch: materialize instead of carrying it on
        landing, burned = source.arrays()
        landing, burned = landing.copy(), burned.copy()
        landing[origins], burned[origins] = land_rows, burn_rows
        return _Pair(landing, burned, [None] * len(tables.cells))
    return _Pair(source.landing, source.burn, [None] * len(tables.cells), (origins, land_rows, burn_rows))


_FIELD_DIFFS: OrderedDict[tuple[bytes | None, bytes | None], np.ndarray] = OrderedDict()


def _packed(wind: np.ndarray) -> np.ndarray | None:
    """``wind`` (X, Y, Z, 3) as one integer per cell, equal exactly where all three components are equal.

    A (cells, 3) comparison followed by ``any(axis=-1)`` costs ~0.4 ms on 30^3; one int32 per cell ~7 us,
    and _derive compares a new field with every cached pair's (~50 on fleet100: ~10 ms per wind search before).
    Components of 1 or 2 bytes (int8 fields are the house's) are padded to 4 and viewed as one integer;
    None for wider ones (the caller compares them component-wise).
    """
    size = wind.dtype.itemsize
    if size not in (1, 2):
        return None
    cells = np.ascontiguousarray(wind).reshape(-1, 3)
    padded = np.zeros((cells.shape[0], 4), dtype=wind.dtype)
    padded[:, :3] = cells
    return padded.view(np.int32 if size == 1 else np.int64).reshape(-1)


def _field_diff(content: _Content, wind: np.ndarray, digest: bytes | None,
                packed: np.ndarray | None = None) -> np.ndarray:
    """Flat indices of the cells whose wind differs between ``content``'s field and ``wind`` (cached).

    ``packed`` is ``_packed(wind)`` when the caller has it (it compares many contents with one field).
    """
    key = (content.field_digest, digest)
    found = _FIELD_DIFFS.get(key)
    if found is None:
        if content.field is None:  # a calm content: the caller never compares it with a field
            raise ValueError("no wind field to compare with")
        if packed is not None and content.packed is None:
            content.packed = _packed(content.field)
        # Same dtype only: the packed form compares bytes (int8 -1 and uint8 255 would look equal).
        if packed is not None and content.packed is not None and content.field.dtype == wind.dtype:
            found = np.flatnonzero(content.packed != packed)
        else:
            found = np.flatnonzero(np.any(content.field != wind, axis=-1))
        _FIELD_DIFFS[key] = found
        while len(_FIELD_DIFFS) > 1024:
            _FIELD_DIFFS.popitem(last=False)
    return found


def action_row(tables: Tables, pair: _Pair, idx: int) -> Row:
    """The legal actions from cell ``idx`` as a Python row (tests and debugging; the search reads arrays)."""
    cells, station = tables.cells, tables.station
    landing, burn = pair.row_arrays(idx)
    burns = burn.tolist()
    row: Row = [(lidx, cells[lidx], burns[column], station[lidx], column)
                for column, lidx in enumerate(landing.tolist()) if lidx >= 0]
    pair.rows[idx] = row
    return row


def warm(world: World, rows: bool = False) -> None:
    """Build the outcome arrays for every phase pair (optional: they are built on first use anyway).

    Benchmarks call this so per-query timings exclude the one-off table build, as networkx's do.

    Args:
        world: the world.
        rows: also build each pair's kernel view (the search builds it on first use otherwise; the Python
            rows of the old search loop are gone, so this is all that is left to warm).
    """
    tables = world_tables(world)
    for step in range(world.last_change_step + 1):
        pair = phase_pair(world, tables, step)
        if rows:
            pair.kernel_view()


def reachable(world: World, start: Cell, start_step: int, goal: Cell) -> bool:
    """Whether any sequence of legal actions leads from ``start`` at ``start_step`` to ``goal``, ignoring
    fuel, the horizon and reservations (the "unreachable" verdict), by vectorized forward sets of cells.

    Before the last change the set is stepped one step at a time; after it the world is time-invariant, so the
    closure of that set under the final phase pair decides. About a hundred ms on 30^3, so the search calls it
    only once it has expanded CHECK_REACH_AFTER states.
    """
    tables = world_tables(world)
    goal_idx, last = cell_index(world, goal), world.last_change_step
    current = np.zeros(len(tables.cells), dtype=bool)
    current[cell_index(world, start)] = True
    step = start_step
    while True:
        if current[goal_idx]:
            return True
        landing = phase_pair(world, tables, min(step, last)).arrays()[0][current].reshape(-1)
        after = np.zeros_like(current)
        after[landing[landing >= 0]] = True
        if step >= last:  # time-invariant from here: grow the union to its closure
            after |= current
            if np.array_equal(after, current):
                return False
        current, step = after, step + 1


