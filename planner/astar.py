"""Single-drone A* over (cell, fuel, step): wind epochs, closures, refuelling, reservations, a horizon."""

from __future__ import annotations

import gc
import math
from collections import OrderedDict
from collections.abc import Iterator
from contextlib import contextmanager
from contextvars import ContextVar
from dataclasses import dataclass
from heapq import heappop, heappush
from weakref import WeakKeyDictionary

import numpy as np

from planner.cost import (BATCH_ACTIONS, FUEL_DIGITS, batch_outcomes_rows, burn, open_mask, outcome_arrays,
                          pad_masks)
from planner.grid import World
from planner.heuristic import (Bounds, _goal_array, _world_digests, has_relaxed_graph, use_goal_table,
                               via_array, world_bounds)
from planner.reservations import Reservations
from planner.route import Infeasible, Route, RouteQuery, RouteResult, RouteStep
from planner.types import WAIT, Action, Cell

_ACTIONS: tuple[Action, ...] = BATCH_ACTIONS

TABLE_EPOCHS = 2
"""Goal tables follow the wind epochs for this many epoch starts after the start step, then jump to the final
one (each later table is tighter but costs a Dijkstra: on the bench every epoch halves the worst query's
expansions, on fleet100 1 is fastest in total; 2 is the compromise, see docs/search.md)."""

Row = list[tuple[int, Cell, float, bool, int]]
"""Legal actions from one cell under one phase pair: (landing index, landing, burn, station?, action column)."""


@dataclass
class _Pair:
    """The batch outcome arrays of one (phase of t, phase of t+1) and the rows built from them so far.

    A pair derived from another after a small change shares the other's arrays and overrides the changed
    cells' rows with ``patch`` (those rows are built eagerly, so ``_row`` never reads a stale array row).
    """

    landing: np.ndarray
    burn: np.ndarray
    rows: list[Row | None]
    patch: tuple[np.ndarray, np.ndarray, np.ndarray] | None = None
    """(origins, landing rows, burn rows) that replace those of ``landing`` and ``burn``."""

    def arrays(self) -> tuple[np.ndarray, np.ndarray]:
        """The full (landing, burn) arrays, with the patch applied (materialized once, on first use)."""
        if self.patch is not None:
            origins, landing, burned = self.patch
            self.landing, self.burn = self.landing.copy(), self.burn.copy()
            self.landing[origins], self.burn[origins] = landing, burned
            self.patch = None
        return self.landing, self.burn


@dataclass
class _Content:
    """What a pair's arrays depend on besides the static world: the wind field at t and closed cells at t+1."""

    field_digest: bytes | None
    field: np.ndarray | None
    closed: frozenset[int]
    pair: _Pair


@dataclass
class _Static:
    """Shared by every World with the same grid, obstacles, turbulence and pads (with_closure/with_wind keep
    them): flat cells, station flags and an LRU of pairs by content, so a replan's new World reuses them."""

    cells: list[Cell]
    station: list[bool]
    dyadic: bool
    """Every burn is a multiple of 1/256 (alpha values are): sums are exact in binary floating point."""
    pairs: OrderedDict[tuple[object, ...], _Content]


@dataclass
class _Tables:
    """Per-world view: the shared static part and, per phase pair of this world, its pair."""

    cells: list[Cell]
    station: list[bool]
    pairs: dict[tuple[int, int], _Pair]
    dyadic: bool
    static: _Static


_TABLES: WeakKeyDictionary[World, _Tables] = WeakKeyDictionary()
_STATICS: OrderedDict[tuple[object, ...], _Static] = OrderedDict()
_STATIC_LIMIT = 4
"""Static parts kept (grids in use at once: a mission, its replans and a benchmark's worlds)."""
_PAIR_BUDGET_CELLS = 1_500_000
"""Pairs kept per static part: this many cells' worth (0.43 KB of arrays per cell, plus rows), at least 16
(a mission's phases); 55 pairs on 30^3. Derived pairs share their base's arrays, so they cost less."""
_PATCH_MAX_CHANGED = 256
"""A pair is derived from a cached one when at most this many cells differ (open flag or wind)."""


def _tables(world: World) -> _Tables:
    found = _TABLES.get(world)
    if found is None:
        blocked, alpha_digest, _ = _world_digests(world)
        key = (world.size, blocked, alpha_digest, world.stations, world.safe_zones)
        static = _STATICS.get(key)
        if static is None:
            nx, ny, nz = world.size
            cells = [Cell(x, y, z) for x in range(nx) for y in range(ny) for z in range(nz)]
            alpha = world.alpha if world.alpha is not None else np.ones(1)
            station = pad_masks(world)[0].reshape(-1).tolist()
            dyadic = bool(np.all(alpha * 64 == np.round(alpha * 64))) and float(np.max(alpha)) < 1e6
            static = _Static(cells, station, dyadic, OrderedDict())
            _STATICS[key] = static
            while len(_STATICS) > _STATIC_LIMIT:
                _STATICS.popitem(last=False)
        else:
            _STATICS.move_to_end(key)
        found = _Tables(static.cells, static.station, {}, static.dyadic, static)
        _TABLES[world] = found
    return found


def _dyadic(value: float) -> bool:
    """Infinite, or a multiple of 1/256 small enough that sums of such values stay exact."""
    return math.isinf(value) or (value * 256 == round(value * 256) and abs(value) < 1e9)


def _index(world: World, cell: Cell) -> int:
    _, ny, nz = world.size
    return (cell[0] * ny + cell[1]) * nz + cell[2]


def _closed_at(world: World, step: int) -> frozenset[int]:
    """Flat indices of the in-grid cells closed by a closure at ``step`` (the open mask minus the obstacles)."""
    _, ny, nz = world.size
    return frozenset((c[0] * ny + c[1]) * nz + c[2] for closure in world.closures if closure.active(step)
                     for c in closure.cells if world.in_bounds(c))


def _pair(world: World, tables: _Tables, step: int) -> _Pair:
    """The outcome arrays for the phases of ``step`` and ``step + 1`` (built once per content, see _Static)."""
    key = (world.phase(step), world.phase(step + 1))
    found = tables.pairs.get(key)
    if found is None:
        index = world.wind.epoch_index(step)
        field = None if index < 0 else world.wind.epochs[index].field
        digest = None if index < 0 else _world_digests(world)[2][index]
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


def _derive(world: World, tables: _Tables, step: int, field: np.ndarray | None, digest: bytes | None,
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
    for content in reversed(tables.static.pairs.values()):
        if (content.field is None) != (field is None):
            continue
        extra = len(content.closed ^ closed)
        if extra >= best_changed:
            continue
        if content.field_digest == digest:
            winds = np.zeros(0, dtype=np.int64)
        elif field is not None and content.field is not None:
            winds = _field_diff(content, field, digest)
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
        found = _Pair(landing, burned, list(source.rows))
    else:
        found = _Pair(source.landing, source.burn, list(source.rows), (origins, land_rows, burn_rows))
    cells, station = tables.cells, tables.station
    first = origins.size - near.size  # the carried-over rows are in source.rows already
    for i, idx in enumerate(near.tolist()):
        burns = burn_rows[first + i].tolist()
        found.rows[idx] = [(lidx, cells[lidx], burns[column], station[lidx], column)
                           for column, lidx in enumerate(land_rows[first + i].tolist()) if lidx >= 0]
    return found


_FIELD_DIFFS: OrderedDict[tuple[bytes | None, bytes | None], np.ndarray] = OrderedDict()


def _field_diff(content: _Content, field: np.ndarray, digest: bytes | None) -> np.ndarray:
    """Flat indices of the cells whose wind differs between ``content``'s field and ``field`` (cached)."""
    key = (content.field_digest, digest)
    found = _FIELD_DIFFS.get(key)
    if found is None:
        found = np.flatnonzero(np.any(content.field != field, axis=-1))
        _FIELD_DIFFS[key] = found
        while len(_FIELD_DIFFS) > 1024:
            _FIELD_DIFFS.popitem(last=False)
    return found


def _row(tables: _Tables, pair: _Pair, idx: int) -> Row:
    """The legal actions from cell ``idx`` (built from the batch arrays on first use)."""
    cells, station = tables.cells, tables.station
    burns = pair.burn[idx].tolist()
    row: Row = [(lidx, cells[lidx], burns[column], station[lidx], column)
                for column, lidx in enumerate(pair.landing[idx].tolist()) if lidx >= 0]
    pair.rows[idx] = row
    return row


def warm(world: World, rows: bool = False) -> None:
    """Build the outcome arrays for every phase pair (optional: they are built on first use anyway).

    Benchmarks call this so per-query timings exclude the one-off table build, as networkx's do.

    Args:
        world: the world.
        rows: also build every cell's Python row (what the search reads; otherwise built on first expansion).
    """
    tables = _tables(world)
    for step in range(world.last_change_step + 1):
        pair = _pair(world, tables, step)
        if rows:
            for idx, row in enumerate(pair.rows):
                if row is None:
                    _row(tables, pair, idx)


def reachable(world: World, start: Cell, start_step: int, goal: Cell) -> bool:
    """Whether any sequence of legal actions leads from ``start`` at ``start_step`` to ``goal``, ignoring
    fuel, the horizon and reservations (the "unreachable" verdict), by vectorized forward sets of cells.

    Before the last change the set is stepped one step at a time; after it the world is time-invariant, so the
    closure of that set under the final phase pair decides. About a hundred ms on 30^3, so the search calls it
    only once it has expanded CHECK_REACH_AFTER states.
    """
    tables = _tables(world)
    goal_idx, last = _index(world, goal), world.last_change_step
    current = np.zeros(len(tables.cells), dtype=bool)
    current[_index(world, start)] = True
    step = start_step
    while True:
        if current[goal_idx]:
            return True
        landing = _pair(world, tables, min(step, last)).arrays()[0][current].reshape(-1)
        after = np.zeros_like(current)
        after[landing[landing >= 0]] = True
        if step >= last:  # time-invariant from here: grow the union to its closure
            after |= current
            if np.array_equal(after, current):
                return False
        current, step = after, step + 1


CHECK_REACH_AFTER = 20_000
"""Expansions after which a failing-looking search first checks reachability (so "unreachable" is fast)."""


def _skip_through(world: World, start_step: int, later: list[int], last_change: int) -> int:
    """The last epoch index whose steps search without a goal table (-2: none), after a wind change.

    Only inside ``lazy_tables()`` (the fleet replanner). A wind change leaves the relaxed graphs of the
    unchanged later epoch suffixes cached but not those of the suffixes that contain the changed epoch;
    building those (and their goal tables) costs hundreds of ms, while a replan should take a few. So when the final suffix's graph is cached, the steps up to the
    last epoch with an uncached graph use the closed-form bounds alone and the later steps their tables.
    Still consistent: h_t = max(closed-form_t, table_t or 0) stays nondecreasing in t, since a table of G(t)
    is never below the closed-form bound of t (each relaxed edge costs at least the bound's weighted norm
    of its displacement) and both grow with t (see planner.heuristic).
    """
    if not _LAZY_TABLES.get() or not has_relaxed_graph(world, last_change):
        return -2  # a first query: build everything (the initial plan's drones share it)
    missing = [s for s in (start_step + 1, *later) if s <= last_change and not has_relaxed_graph(world, s)]
    return world.wind.epoch_index(max(missing)) if missing else -2


SEARCH_BUDGET = 150_000
"""Expansions one search may take (a few seconds); past it plan_route answers "search-budget" rather than
spend minutes proving a verdict (a fleet parks such a drone)."""

_BUDGET: ContextVar[int | None] = ContextVar("search_budget", default=None)


@contextmanager
def search_budget(expansions: int) -> Iterator[None]:
    """Searches run inside this block stop after ``expansions`` expansions instead of SEARCH_BUDGET.

    The fleet replanner uses a smaller budget: a drone in flight must get an answer in time.
    """
    token = _BUDGET.set(expansions)
    try:
        yield
    finally:
        _BUDGET.reset(token)


_LAZY_TABLES: ContextVar[bool] = ContextVar("lazy_tables", default=False)


@contextmanager
def lazy_tables() -> Iterator[None]:
    """Searches inside skip goal tables whose relaxed graph is not cached yet when later ones are (see
    ``_skip_through``): for replans after a wind change, where building them costs more than the search.

    Not the default: an initial plan builds each graph once for all its drones, so it pays to build them.
    """
    token = _LAZY_TABLES.set(True)
    try:
        yield
    finally:
        _LAZY_TABLES.reset(token)


def _budget() -> int:
    found = _BUDGET.get()
    return SEARCH_BUDGET if found is None else found


@dataclass
class _Found:
    node: tuple[object, ...] | None
    expansions: int
    unreachable: bool = False
    exhausted: bool = False
    """Stopped at SEARCH_BUDGET expansions: nothing is proven."""


def _search(world: World, query: RouteQuery, reservations: Reservations | None, start_fuel: float,
            capacity: float, limit_step: int | None) -> _Found:
    """The one A*: returns the goal node (idx, fuel, step, g1, g2, parent, outcome) or None.

    Lexicographic cost (g1, g2): (burn, steps) for objective "fuel", (steps, burn) for "steps". States at the
    same (cell, folded step) are pruned by dominance: an expanded state with at least as much fuel and no
    later step (its g is no larger, since it was popped first under a consistent heuristic) dominates.
    After ``fold`` nothing in the world or the reservations changes, so steps fold there.
    """
    tables = _tables(world)
    cells = tables.cells
    refuel = world.fuel.refuel
    last_change = world.last_change_step
    fold = max(last_change, reservations.last_step) if reservations is not None else last_change
    by_fuel = query.objective == "fuel"
    gx, gy, gz = query.goal
    goal_idx = _index(world, query.goal)
    start = query.start
    start_step = query.start_step
    if reservations is not None and not reservations.is_free(start, start_step):
        return _Found(None, 0)
    bounds_by_step: dict[int, Bounds] = {}
    tabled = use_goal_table(world, start_step)
    tables_by_step: dict[int, object] = {}
    # Tables per epoch suffix for the first TABLE_EPOCHS epoch starts after the start step, then the one of
    # the cap step until the last change, then the final one: a nondecreasing choice in t, so consistent.
    later = [e.from_step for e in world.wind.epochs if e.from_step > start_step]
    cap_step = later[TABLE_EPOCHS - 1] if len(later) >= TABLE_EPOCHS else last_change
    skip_through = _skip_through(world, start_step, later, last_change) if tabled else -2
    vias_by_step: dict[int, object] = {}
    inf = math.inf
    phase = world.phase
    pairs = tables.pairs
    closed: dict[tuple[int, int], list[tuple[float, int]]] = {}
    best: dict[tuple[int, float, int], tuple[float, float, int]] = {}
    start_node = (_index(world, start), start_fuel, start_step, 0.0, 0.0, None, None)
    heap: list[tuple[float, float, int, int, tuple[object, ...]]] = [(0.0, 0.0, 0, 0, start_node)]
    counter = 1
    expansions = 0
    timed = limit_step is not None
    budget = _budget()
    held_next: set[Cell] | None = None
    if reservations is not None:
        forever_get, held_cells, swaps = reservations.forever.get, reservations.cells, reservations.swaps
    exact = tables.dyadic and all(_dyadic(v) for v in (start_fuel, refuel, capacity))
    # Fuel-aware bound (planner.heuristic.via_array): its "must refuel" test needs exact fuel arithmetic.
    fuel_aware = tabled and by_fuel and exact and math.isfinite(start_fuel) and bool(world.stations)
    while heap:
        entry = heappop(heap)
        node = entry[4]
        idx, fuel, step, g1, g2 = node[0], node[1], node[2], node[3], node[4]
        key = (idx, step if step < fold else fold)
        labels = closed.get(key)
        if labels is None:
            closed[key] = [(fuel, step, g1, g2)]  # type: ignore[list-item]
        else:
            # The cost test matters only with the fuel-aware bound (it makes h depend on fuel, so a state
            # popped first may carry a larger g); with a fuel-independent h it always holds.
            if any(lf >= fuel and (ls <= step or not timed) and (lg1 < g1 or (lg1 == g1 and lg2 <= g2))
                   for lf, ls, lg1, lg2 in labels):  # type: ignore[operator]
                continue
            labels.append((fuel, step, g1, g2))  # type: ignore[arg-type]
        expansions += 1
        if idx == goal_idx:
            return _Found(node, expansions)
        if expansions > budget:
            return _Found(None, expansions, exhausted=True)
        if expansions == CHECK_REACH_AFTER and not reachable(world, start, start_step, query.goal):
            return _Found(None, expansions, unreachable=True)
        if timed and step >= limit_step:  # type: ignore[operator]
            continue
        t = step if step < last_change else last_change  # type: ignore[operator]
        pkey = (phase(t), phase(t + 1))
        pair = pairs.get(pkey)
        if pair is None:
            pair = _pair(world, tables, t)
        row = pair.rows[idx]  # type: ignore[index]
        if row is None:
            row = _row(tables, pair, idx)  # type: ignore[arg-type]
        nstep = step + 1  # type: ignore[operator]
        bounds = bounds_by_step.get(nstep if nstep < last_change else last_change)
        if bounds is None:
            bounds = world_bounds(world, nstep)
            bounds_by_step[nstep if nstep < last_change else last_change] = bounds
        nfold = nstep if nstep < fold else fold
        table = None
        if tabled:  # h(c, t) = goal table of G(t): nondecreasing in t, hence consistent (planner.heuristic)
            tkey = nstep if nstep < cap_step else (cap_step if nstep < last_change else last_change)
            table = tables_by_step.get(tkey)  # type: ignore[assignment]
            if table is None and tkey not in tables_by_step:
                if world.wind.epoch_index(tkey) > skip_through:
                    table = _goal_array(world, query.goal, query.objective, tkey)
                tables_by_step[tkey] = table
            via = vias_by_step.get(tkey) if fuel_aware else None
        depth = nstep - start_step
        origin = cells[idx]
        if reservations is not None:
            held_next = held_cells.get(nstep)
        wzc, wc, wxy, wz = bounds.zcheb, bounds.cheb, bounds.cheb_xy, bounds.z
        plain = wc <= wzc and wxy <= wzc and wz <= 2 * wzc  # then |dz| + cheb >= each other norm
        inv_reach = 1.0 / bounds.step_reach
        for lidx, landing, cost, station, column in row:
            if table is not None:
                ht = table[lidx]
                if ht == inf:  # no relaxed path to the goal, so no real one
                    continue
            if reservations is not None:  # Reservations.move_allowed, inlined (a third of a replan's time)
                held_from = forever_get(landing)
                if held_from is not None and nstep >= held_from:
                    continue
                if held_next is not None and landing in held_next:
                    continue
                if swaps and (step, landing, origin) in swaps:
                    continue
            # Same arithmetic as planner.cost.fuel_after (inlined: this loop is the hot path). Dyadic
            # values (multiples of 1/256) are exact in binary, so rounding them changes nothing.
            nfuel = fuel - cost if exact else round(fuel - cost, FUEL_DIGITS)  # type: ignore[operator]
            if nfuel < 0:
                continue
            if station:
                nfuel = min(nfuel + refuel if exact else round(nfuel + refuel, FUEL_DIGITS), capacity)
            if by_fuel:
                n1 = g1 + cost if exact else round(g1 + cost, FUEL_DIGITS)  # type: ignore[operator]
                n2 = g2 + 1.0  # type: ignore[operator]
            else:
                n1 = g1 + 1.0  # type: ignore[operator]
                n2 = g2 + cost if exact else round(g2 + cost, FUEL_DIGITS)  # type: ignore[operator]
            if fuel_aware and table is not None and nfuel < ht:  # too little fuel to reach the goal without refuelling first
                if via is None:
                    via = via_array(world, query.goal, tkey)
                    vias_by_step[tkey] = via
                hv = via[lidx]  # type: ignore[index]
                if hv == inf:
                    continue
                if hv > ht:
                    ht = hv
            bkey = (lidx, nfuel, nfold)
            old = best.get(bkey)
            if old is not None and (old[0] < n1 or (old[0] == n1 and old[1] <= n2)) and (
                    old[2] <= nstep or not timed):
                continue
            best[bkey] = (n1, n2, nstep)
            # Inlined Bounds.fuel_to_go / steps_to_go (see planner.heuristic for the proof).
            adx = landing[0] - gx
            if adx < 0:
                adx = -adx
            ady = landing[1] - gy
            if ady < 0:
                ady = -ady
            adz = landing[2] - gz
            if adz < 0:
                adz = -adz
            hxy = adx if adx > ady else ady
            c3 = hxy if hxy > adz else adz
            hf = wzc * (adz + c3)
            if not plain:
                hf = max(hf, wc * c3, wxy * hxy, wz * adz)
            hs = c3 * inv_reach
            if table is not None:  # max of consistent bounds is consistent (planner.heuristic)
                if by_fuel:
                    if ht > hf:
                        hf = ht
                elif ht > hs:
                    hs = ht
            if by_fuel:
                f1 = n1 + hf
                f2 = n2 + hs
            else:
                f1 = n1 + hs
                f2 = n2 + hf
            # Ties on f go to the deeper node: on integer costs that cuts expansions many-fold.
            heappush(heap, (f1, f2, -depth, counter, (lidx, nfuel, nstep, n1, n2, node, column)))
            counter += 1
    return _Found(None, expansions)


def _route(world: World, node: tuple[object, ...]) -> Route:
    """The route ending at ``node``. Wind and burn come from the same physics (planner.cost.burn and the
    wind field in force), without re-running outcome() per step (that was a quarter of a calm query)."""
    tables = _tables(world)
    cells = tables.cells
    steps: list[RouteStep] = []
    current: tuple[object, ...] | None = node
    while current is not None:
        idx, fuel, step, _, _, parent, column = current
        cell = cells[idx]  # type: ignore[index]
        if parent is None:
            steps.append(RouteStep(step, cell, fuel))  # type: ignore[arg-type]
        else:
            action = _ACTIONS[column]  # type: ignore[index]
            if action == WAIT:
                steps.append(RouteStep(step, cell, fuel, WAIT, (0, 0, 0), 0.0))  # type: ignore[arg-type]
            else:
                origin = cells[parent[0]]  # type: ignore[index]
                intended = Cell(origin[0] + action[0], origin[1] + action[1], origin[2] + action[2])  # type: ignore[index]
                wind = world.wind_at(intended, parent[2])  # type: ignore[arg-type]
                steps.append(RouteStep(step, cell, fuel, action, wind,  # type: ignore[arg-type]
                                       burn(action, wind, world.alpha_at(cell))))  # type: ignore[arg-type]
        current = parent  # type: ignore[assignment]
    return Route(tuple(reversed(steps)))


def _check(world: World, query: RouteQuery) -> None:
    if not world.in_bounds(query.start):
        raise ValueError(f"start {tuple(query.start)} is outside the grid {world.size}")
    if not world.in_bounds(query.goal):
        raise ValueError(f"goal {tuple(query.goal)} is outside the grid {world.size}")
    if query.objective not in ("fuel", "steps"):
        raise ValueError(f"objective must be 'fuel' or 'steps', not {query.objective!r}")
    if query.horizon < 0:
        raise ValueError(f"horizon must be >= 0, not {query.horizon}")
    if query.fuel is not None and not query.fuel >= 0:
        raise ValueError(f"start fuel must be >= 0, not {query.fuel}")


def plan_route(world: World, query: RouteQuery, reservations: Reservations | None = None) -> RouteResult:
    """The optimal route for one drone, or why there is none.

    The route starts at ``query.start`` at ``query.start_step`` (the start cell is occupied then) with
    ``query.fuel`` (None: a full tank) and ends at the first step it lands in ``query.goal``, at the latest at
    ``start_step + horizon``. Objective "fuel" minimises total burn, ties by fewer steps; "steps" minimises
    steps, ties by less burn.

    When the search fails, the reason is found by re-searching relaxed problems (only then, so feasible
    queries pay nothing): without the reservations (success: "blocked-by-traffic"); with unlimited fuel and no
    horizon (failure: "unreachable"); with fuel but no horizon (success: "beyond-horizon", failure:
    "not-enough-fuel"). Every search terminates: steps fold once nothing changes and fuel levels are finite.

    Args:
        world: the world as the planner knows it (its wind schedule is used as given).
        query: start, goal, start step, start fuel, horizon and objective.
        reservations: cells and swaps held by other drones and traffic; None or empty for none.

    Returns:
        A RouteResult with the route, or with ``infeasible`` set; ``expansions`` counts all searches run.

    Raises:
        ValueError: start or goal outside the grid, an unknown objective, negative horizon or fuel.
    """
    _check(world, query)
    if reservations is not None and not (reservations.cells or reservations.swaps or reservations.forever):
        reservations = None
    # The search allocates many small tuples that are never cyclic garbage; the collector's generation scans
    # over them took up to half of a windy query (measured in planner.bench), so it pauses while we search.
    collecting = gc.isenabled()
    if collecting:
        gc.disable()
    try:
        return _plan(world, query, reservations)
    finally:
        if collecting:
            gc.enable()


def _plan(world: World, query: RouteQuery, reservations: Reservations | None) -> RouteResult:
    """plan_route after the input checks (see there)."""
    capacity = world.fuel.capacity
    start_fuel = capacity if query.fuel is None else round(float(query.fuel), FUEL_DIGITS)
    limit = query.start_step + query.horizon
    found = _search(world, query, reservations, start_fuel, capacity, limit)
    total = found.expansions
    if found.node is not None:
        return RouteResult(_route(world, found.node), None, total)
    if found.unreachable:
        return RouteResult(None, Infeasible("unreachable", f"no path from {tuple(query.start)} to "
                                            f"{tuple(query.goal)} even ignoring fuel and time"), total)
    if found.exhausted:
        return _over_budget("the search", total)
    if reservations is not None:
        free = _search(world, query, None, start_fuel, capacity, limit)
        total += free.expansions
        if free.node is not None:
            return RouteResult(None, Infeasible("blocked-by-traffic",
                                                "a route exists without the other drones' reservations"), total)
        if free.exhausted:
            return _over_budget("the search without reservations", total)
    relaxed = _search(world, query, None, math.inf, math.inf, None)
    total += relaxed.expansions
    if relaxed.exhausted:
        return _over_budget("the reachability proof (no fuel limit, no horizon)", total)
    if relaxed.node is None or relaxed.unreachable:
        return RouteResult(None, Infeasible("unreachable", f"no path from {tuple(query.start)} to "
                                            f"{tuple(query.goal)} even ignoring fuel and time"), total)
    untimed = _search(world, query, None, start_fuel, capacity, None)
    total += untimed.expansions
    if untimed.exhausted:
        return _over_budget("the fuel proof (no horizon)", total)
    if untimed.node is not None:
        arrival = untimed.node[2]
        return RouteResult(None, Infeasible("beyond-horizon", f"the cheapest fuel-feasible route arrives "
                                            f"at step {arrival}, after the horizon step {limit}"), total)
    return RouteResult(None, Infeasible("not-enough-fuel", "every path runs the tank dry, even with refuelling"),
                       total)


def _over_budget(which: str, total: int) -> RouteResult:
    """The "search-budget" answer: no route found and no verdict proven within SEARCH_BUDGET expansions."""
    return RouteResult(None, Infeasible("search-budget", f"{which} stopped after {_budget()} expansions "
                                        f"without a route or a proof that there is none"), total)
