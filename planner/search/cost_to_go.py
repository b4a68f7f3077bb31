"""The exact time-dependent cost-to-go h*(cell, step) of one goal, fuel ignored, by backward passes (numba).

For a goal g and a step t, h*(c, t) is the least cost (burn for objective "fuel", steps for "steps") of any
sequence of legal actions from cell c at step t to g, over the real outcome arrays of every step (the wind
field in force, the pads' waits), ignoring fuel, the horizon, reservations and closures. It is the Bellman
backward pass over the same outcome arrays the search expands:

    h*(g, t) = 0,    h*(c, t) = min over legal actions a of cost(c, a, t) + h*(landing(c, a, t), t + 1).

Why it is an admissible and consistent heuristic for the search (the proof the tests check):
every real transition (c, t) -> (c', t + 1) of cost C is a legal action of the world without closures, so
h*(c, t) <= C + h*(c', t + 1) by the minimum above; fuel, horizon, reservations and closures only remove
transitions. After the last change L the world is time-invariant and the search folds steps there, so the
row of L must satisfy h(c) <= C + h(c') under the final pair alone.

A table covers a box of cells around the query's start and goal and a window of steps [lo, hi); outside
them the search uses the closed-form bound B(c, t) (planner.search.heuristic.Bounds, consistent). The pass starts
from B at the window's end (or, when the window reaches L, from the row of L, below) and takes, for a cell
of the box, the minimum over its actions with the successor's value taken from the table where the
successor is in the box and from B where not. Let H be that table extended by B outside box and window.
Then H is consistent: inside, H(c, t) <= C + H(c', t + 1) by the minimum, whatever side c' lies on;
outside, H(c, t) = B(c, t) <= C + B(c', t + 1) <= C + H(c', t + 1), because every computed value is at least
B (induction from B at the window's end, B being consistent). The search takes max(B, H), also consistent.

The row of L (time-invariant part): start from B at L, which is consistent under the final pair, and
raise cells one at a time in place, h(c) := min over actions of cost + h(landing). With h consistent the
minimum is >= h(c), so this only raises h; the new h(c) is <= cost + h(c') for every action out of c, and
edges into c only gain slack, so h stays consistent after every single update and never exceeds the true
cost. Sweeps alternate the cell order (Gauss-Seidel, values travel along a sweep) and stop when nothing
changes or after ``sweeps`` sweeps: any stopping point is a valid heuristic, only a tighter or looser one.
The sweeps leave the wait out: in a time-invariant world it returns to the same state at cost >= 0, so its
condition h(c) <= cost + h(c) holds anyway, and with a free wait (a pad, objective "fuel") the minimum would
include h(c) itself and never raise the pad above its bound.
"""

from __future__ import annotations

import math
from collections import OrderedDict
from dataclasses import dataclass, replace
from typing import Any
from weakref import WeakKeyDictionary

import numba
import numpy as np

from planner.search.heuristic import world_bounds, world_digests
from planner.world.grid import World
from planner.world.types import Cell

BOX_MARGIN = 4
"""Cells added on every side of the bounding box of start and goal (a detour wider than this is guided by
the closed-form bound only: still optimal, a few more expansions)."""
WINDOW_PER_CELL = 2
WINDOW_EXTRA = 12
"""The window covers WINDOW_PER_CELL * (Chebyshev distance start-goal) + WINDOW_EXTRA steps after the start
(clipped at the last change, where the time-invariant row takes over): routes that wait longer than that for
a wind are guided by the bound only after the window."""
STATIC_SWEEPS = 4
"""Gauss-Seidel sweeps of the time-invariant row (a lower bound after any number of them)."""

EXACT = False
"""True: box = the whole grid, window = up to the last change, sweeps to convergence (the exact h*): the
benchmark's peer for "at most 2x the expansions of the exact cost-to-go"."""

_BUDGET_BYTES = 2 << 30
"""Tables kept in the LRU: a whole-grid fleet100 table is 7.6 MB (all 100, 760 MB, fit, so the placement's
searches and the replans after a closure find their drone's table); a box table 1-3 MB."""

_CONVERGED_SWEEPS = 64
"""Sweeps of the exact mode: enough for every cell that reaches the goal in the benchmark worlds (cells that
cannot reach it keep rising with every sweep and would never settle)."""


def _layout(size: tuple[int, int, int], box: tuple[int, ...]) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(cells, box_pos, ext_of) of planner.search.cost_to_go._backward for ``box`` grown by 2 cells (clipped)."""
    x0, y0, z0, bx, by, bz = box
    lows = [max(0, v - 2) for v in (x0, y0, z0)]
    highs = [min(n, v + d + 2) for n, v, d in zip(size, (x0, y0, z0), (bx, by, bz), strict=True)]
    xs, ys, zs = np.meshgrid(*(np.arange(a, b) for a, b in zip(lows, highs, strict=True)), indexing="ij")
    xs, ys, zs = xs.reshape(-1), ys.reshape(-1), zs.reshape(-1)
    cells = (xs * size[1] + ys) * size[2] + zs
    inside = (xs >= x0) & (xs < x0 + bx) & (ys >= y0) & (ys < y0 + by) & (zs >= z0) & (zs < z0 + bz)
    box_pos = np.where(inside, ((xs - x0) * by + ys - y0) * bz + zs - z0, -1)
    ext_of = np.full(size[0] * size[1] * size[2], -1, dtype=np.int64)
    ext_of[cells] = np.arange(cells.size)
    return cells.astype(np.int64), box_pos.astype(np.int64), ext_of


@dataclass(frozen=True)
class CostToGo:
    """One table: ``values[r, b]`` = h(cell of box index b, step lo + r); what the search kernel reads."""

    values: np.ndarray
    """float64 (rows, box cells)."""
    lo: int
    """The step of row 0."""
    box: tuple[int, int, int, int, int, int]
    """(x0, y0, z0, bx, by, bz): box origin and extents; box index ((x - x0) * by + (y - y0)) * bz + z - z0."""
    last: int
    """The world's last change (with ``static``, the last row is the time-invariant row of this step)."""
    signature: tuple[bytes | None, ...]
    """The wind field digest in force at each step of the rows up to ``last`` (what the rows depend on)."""


_TABLES: OrderedDict[tuple[object, ...], list[CostToGo]] = OrderedDict()
"""Per (static content, goal, objective): the tables built (any covering a query's steps with the same wind
serves it, from the row of its first step on: rows before a query's start are never read)."""
_NO_CLOSURES: WeakKeyDictionary[World, World] = WeakKeyDictionary()


def clear() -> None:
    """Forget every cached table (benchmarks)."""
    _TABLES.clear()


def _without_closures(world: World) -> World:
    if not world.closures:
        return world
    found = _NO_CLOSURES.get(world)
    if found is None:
        found = _NO_CLOSURES[world] = replace(world, closures=())
    return found


def window(world: World, start: Cell, start_step: int, goal: Cell) -> tuple[int, int, tuple[int, ...]]:
    """(lo, hi, box) of the table for a query from ``start`` at ``start_step`` (see the module constants)."""
    last = world.last_change_step
    lo = min(start_step + 1, last)
    size = world.size
    distance = max(abs(a - b) for a, b in zip(start, goal, strict=True))
    hi = max(lo + 1, min(last + 1, lo + WINDOW_PER_CELL * distance + WINDOW_EXTRA))
    if EXACT:
        return lo, last + 1, (0, 0, 0, *size)
    low = [max(0, min(a, b) - BOX_MARGIN) for a, b in zip(start, goal, strict=True)]
    high = [min(n - 1, max(a, b) + BOX_MARGIN) for a, b, n in zip(start, goal, size, strict=True)]
    return lo, hi, (*low, *(h - lo_ + 1 for h, lo_ in zip(high, low, strict=True)))


def _content(world: World, goal: Cell, objective: str) -> tuple[object, ...]:
    blocked, alpha, _ = world_digests(world)
    return (world.size, blocked, alpha, world.stations, world.safe_zones, tuple(goal), objective)


def _signature(world: World, lo: int, hi: int) -> tuple[bytes | None, ...]:
    """The wind field digests in force at steps lo .. min(hi, last change + 1) - 1 (closures do not count: the
    tables ignore them, and the same wind is the same table whatever the closures)."""
    fields = world_digests(world)[2]
    wind = world.wind
    return tuple(fields[e] if e >= 0 else None for e in (wind.epoch_index(t) for t in
                                                         range(lo, min(hi, world.last_change_step + 1))))


def lookup(world: World, start_step: int, goal: Cell, objective: str) -> tuple[CostToGo, int] | None:
    """A cached table that serves a query from ``start_step`` and the row of its first step, or None.

    A table serves when its rows cover the query's first step and the wind in force at every step it covers
    is the query world's. A closure that ends after the last wind change (a storm) moves the world's last
    change, and tables differ in their rows' count only from the wind's last change on, where they are the
    same time-invariant row (``_served``).
    """
    last = world.last_change_step
    base = min(start_step + 1, last)
    entries = _TABLES.get(_content(world, goal, objective))
    if not entries:
        return None
    for table in entries:
        rows = table.values.shape[0]
        if not table.lo <= base < max(table.lo + rows, last + 1 if table.lo + rows == table.last + 1 else 0):
            continue
        if table.last == last:
            if base >= table.lo + rows:
                continue
            if _signature(world, base, table.lo + rows) == table.signature[base - table.lo:]:
                return table, base - table.lo
            continue
        served = _served(world, table, base, goal, objective)
        if served is not None:
            return served, base - served.lo
    return None


def _served(world: World, table: CostToGo, base: int, goal: Cell, objective: str) -> CostToGo | None:
    """``table`` (built where the last change was ``table.last``) for ``world``, whose last change differs, or
    None when the wind differs.

    Both worlds have the same wind up to max(table.last, last) (checked) and closures are ignored by every
    table, so the closure-free world is the same: time-invariant from the wind's last change W on, which is at
    most both last changes. A table whose rows end before both last changes means the same in both. One
    whose last row is its world's last change holds there a row that is consistent as a time-invariant row
    under the final pair (the sweeps' row, or a focused row: planner.search.focused), so for a later last
    change it is repeated up to it, and for an earlier one the kernel (which clamps its steps there) never
    reads past it (rows between W and table.last are consistent as time-invariant rows too: each is at least
    the next under the monotone backward step, see the module docstring).
    """
    last = world.last_change_step
    rows = table.values.shape[0]
    end = table.lo + rows  # the first step without a row
    wind = world.wind
    digests = world_digests(world)[2]
    field = [digests[e] if e >= 0 else None for e in (wind.epoch_index(t) for t in range(base, max(end, last + 1)))]
    own = table.signature[base - table.lo:]
    if tuple(field[:len(own)]) != own:
        return None
    if base < end and (end <= min(last, table.last) or last < table.last):
        return table
    if end != table.last + 1 or any(f != table.signature[-1] for f in field[len(own):]):
        return None  # the wind changes after the table's last change: its final row is not time-invariant here
    extended = np.concatenate((table.values[min(base, end - 1) - table.lo:],
                               np.repeat(table.values[-1:], last + 1 - max(base + 1, end), axis=0)))
    found = CostToGo(extended, base, table.box, last, _signature(world, base, last + 1))
    _remember(world, goal, objective, found)
    return found


def _remember(world: World, goal: Cell, objective: str, table: CostToGo) -> None:
    key = _content(world, goal, objective)
    entries = _TABLES.setdefault(key, [])
    entries.insert(0, table)
    del entries[4:]
    _TABLES.move_to_end(key)
    while len(_TABLES) > 1 and sum(t.values.nbytes for e in _TABLES.values() for t in e) > _BUDGET_BYTES:
        _TABLES.popitem(last=False)


_REACH: OrderedDict[tuple[object, ...], tuple[np.ndarray, list[np.ndarray], dict[int, np.ndarray]]] = OrderedDict()


def _can_reach(world: World, goal: Cell) -> np.ndarray:
    """bool per flat cell: some sequence of moves under the final pair (closures ignored) reaches ``goal``.

    The strongly connected components of the final pair's move graph, once per content, then per goal a walk
    back through the (small) graph of components: a few ms, where a search from a cell that cannot reach the
    goal would expand until its reachability check. From the last change on nothing changes, so a cell
    outside this set has no route at any step >= last change: inf there is exact.
    """
    from scipy.sparse import csr_matrix
    from scipy.sparse.csgraph import connected_components

    last = world.last_change_step
    fields = world_digests(world)[2]
    epoch = world.wind.epoch_index(last)
    key = (*_content(world, goal, "")[:5], fields[epoch] if epoch >= 0 else None)
    found = _REACH.get(key)
    if found is None:
        from planner.search.tables import phase_pair, world_tables

        landing = phase_pair(world, world_tables(world), last).arrays()[0][:, :26]
        count = landing.shape[0]
        origins = np.repeat(np.arange(count), 26)
        flat = landing.reshape(-1)
        keep = flat >= 0
        graph = csr_matrix((np.ones(int(keep.sum()), dtype=np.int8), (origins[keep], flat[keep])), shape=(count, count))
        _, labels = connected_components(graph, directed=True, connection="strong")
        a, b = labels[origins[keep]], labels[flat[keep]]
        # component -> its predecessors, as sorted unique codes (a 1-D unique: the rows' unique (axis=0) sorted
        # a structured view, 0.22 s of fleet100's plan)
        comps = np.int64(labels.max()) + 1
        codes = np.unique(b[a != b].astype(np.int64) * comps + a[a != b])
        cross = np.stack((codes // comps, codes % comps), axis=1)
        into: list[np.ndarray] = [np.zeros(0, dtype=np.int64)] * (int(labels.max()) + 1)
        if cross.size:
            splits = np.flatnonzero(np.diff(cross[:, 0])) + 1
            for part in np.split(cross, splits):
                into[int(part[0, 0])] = part[:, 1]
        found = (labels, into, {})
        _REACH[key] = found
        while len(_REACH) > 8:
            _REACH.popitem(last=False)
    labels, into, masks = found
    _, ny, nz = world.size
    first = int(labels[(goal[0] * ny + goal[1]) * nz + goal[2]])
    mask = masks.get(first)  # per component: most goals lie in the one large component
    if mask is None:
        seen = {first}
        stack = [first]
        while stack:
            for comp in into[stack.pop()].tolist():
                if comp not in seen:
                    seen.add(comp)
                    stack.append(comp)
        mask = masks[first] = np.isin(labels, np.fromiter(seen, dtype=np.int64))
        while len(masks) > 64:
            masks.pop(next(iter(masks)))
    return mask


def _pairs_for(world: World, lo: int, hi: int) -> object:
    """The search's per-world pair lists of ``world`` with every step of [lo, hi) resolved."""
    from planner.search.kernel_world import kernel_world, resolve_pair
    from planner.search.tables import world_tables

    tables = world_tables(world)
    kw = kernel_world(world, tables)
    last = world.last_change_step
    for t in sorted({min(t, last) for t in range(lo, hi)}):
        if kw.pair_slot[t] < 0:
            resolve_pair(world, tables, kw, t)
    return kw


def _bounds(world: World, lo: int, hi: int) -> np.ndarray:
    """The closed-form weights of steps lo..hi (rows of planner.search.astar._Steps.bounds)."""
    last = world.last_change_step
    bounds = np.zeros((hi - lo + 1, 5))
    for r, t in enumerate(range(lo, hi + 1)):
        b = world_bounds(world, min(t, last))
        bounds[r] = (b.zcheb, b.cheb, b.cheb_xy, b.z, 1.0 / b.step_reach)
    return bounds


def cost_to_go(world: World, start: Cell, start_step: int, goal: Cell, objective: str) -> tuple[CostToGo, int]:
    """The table for a query and the row of its first step (cached by content: closures ignored, same wind).

    A table from ``prepare`` (the whole grid) or an earlier query serves when its rows cover the query's steps
    under the same wind; otherwise one is built over the box of start and goal.

    Args:
        world: the world searched (its closures are ignored, see the module docstring).
        start: the query's start cell (it places the box).
        start_step: the query's start step (the table starts at the next step).
        goal: the goal cell.
        objective: "fuel" (burn) or "steps" (every action counts 1, waits included).

    Returns:
        (table, row offset): the kernel reads row ``offset + c`` for step index c.
    """
    found = lookup(world, start_step, goal, objective)
    if found is not None:
        return found
    lo, hi, box = window(world, start, start_step, goal)
    last = world.last_change_step
    plain = _without_closures(world)
    kw = _pairs_for(plain, lo, hi)
    values = np.empty((hi - lo, box[3] * box[4] * box[5]))
    cells, box_pos, ext_of = _layout(world.size, box)
    unit = objective == "steps"
    _, ny, nz = world.size
    fallback = _bound_rows(world, goal, cells, _bounds(world, lo, hi), unit)
    if hi == last + 1:
        # Box cells that cannot reach the goal (exactly inf, see _can_reach); the ring keeps the bound the
        # search uses there. An edge from such a cell to the ring is the only place where h(c) <= cost + h(c')
        # fails, and it does not matter: no route passes through a cell that cannot reach the goal.
        fallback[-2, (box_pos >= 0) & ~_can_reach(plain, goal)[cells]] = np.inf
    _backward(kw.lands, kw.burns, kw.overs, kw.patch_lands, kw.patch_burns, kw.pair_slot,  # type: ignore[attr-defined]
              plain.last_change_step, lo, hi == last + 1, _CONVERGED_SWEEPS if EXACT else STATIC_SWEEPS, cells,
              box_pos, ext_of, (goal[0] * ny + goal[1]) * nz + goal[2], unit, fallback, values)
    table = CostToGo(values, lo, box, last, _signature(world, lo, hi))  # type: ignore[arg-type]
    _remember(world, goal, objective, table)
    return table, 0


FOCUSED = True
"""True: a query without a cached table gets the focused one (planner.search.focused: exact where its search
goes, a perimeter bound elsewhere) instead of a box table, and ``prepare`` builds nothing."""


def focused(world: World, start: Cell, start_step: int, goal: Cell, objective: str,
            start_fuel: float = math.inf, whole_if_refuel: bool = True) -> tuple[CostToGo, int]:
    """A cached table that serves the query (``lookup``), else the focused table of the query (cached: it is
    a valid heuristic for any later query to the same goal under the same wind, see planner.search.focused).

    When the fuel-free optimum h*(start) burns more than ``start_fuel`` the drone must refuel: its optimum
    is dearer than h*(start), past the part the focused table settles, so on grids of at most
    PREPARE_MAX_CELLS cells it gets the whole-grid table instead (one backward pass, ~50 ms on 30^3; the
    focused one left d17 of fleet100 94k expansions against 27k); not with ``whole_if_refuel`` False (a
    replan, where a drone low on fuel is common and the pass would cost more than the search).

    Returns:
        (table, row offset) as ``cost_to_go``.
    """
    found = lookup(world, start_step, goal, objective)
    if found is not None:
        return found
    from planner.search.focused import focused_values

    size = world.size
    values, first, box, _, start_value = focused_values(_without_closures(world), start, start_step, goal,
                                                        objective, world.last_change_step)
    if whole_if_refuel and objective == "fuel" and start_fuel < start_value < math.inf and (
            size[0] * size[1] * size[2] <= PREPARE_MAX_CELLS):
        _prepare(world, [(start, start_step, goal, objective)])
        found = lookup(world, start_step, goal, objective)
        if found is not None:
            return found
    table = CostToGo(values, first, box, world.last_change_step,
                     _signature(world, first, world.last_change_step + 1))
    _remember(world, goal, objective, table)
    return table, 0


_STATION_BURN: OrderedDict[tuple[object, ...], np.ndarray] = OrderedDict()


def station_burn(world: World) -> np.ndarray:
    """Per flat cell, a lower bound of the burn of any route from it to a station (inf: no station; cached).

    A move burns at least 0.5 * alpha of its landing (a tailwind's 1 - 0.5, no climb) and moves at most two cells
    along each axis (the move plus the wind), so a route from c to a station s burns at least
    0.5 * min(alpha) * ceil(chebyshev(c, s) / 2); waits burn nothing and do not move.
    """
    blocked, alpha_digest, _ = world_digests(world)
    key = (world.size, blocked, alpha_digest, world.stations)
    found = _STATION_BURN.get(key)
    if found is None:
        size = world.size
        coords = np.indices(size).reshape(3, -1).T
        distance = np.full(coords.shape[0], np.iinfo(np.int64).max // 4, dtype=np.int64)
        for cell in world.stations:
            if world.in_bounds(cell):
                np.minimum(distance, np.abs(coords - np.asarray(cell)).max(axis=1), out=distance)
        low = 0.5 * max(0.0, float(np.min(world.alpha)) if world.alpha is not None else 1.0)
        found = np.where(distance >= np.iinfo(np.int64).max // 4, np.inf, low * ((distance + 1) // 2))
        _STATION_BURN[key] = found
        while len(_STATION_BURN) > 8:
            _STATION_BURN.popitem(last=False)
    return found


GOALS_PER_PASS = 32
"""Goals computed together by ``prepare`` (each outcome row read once for all of them)."""
PREPARE_MAX_CELLS = 100_000
"""``prepare`` builds whole-grid tables on grids of at most this many cells (30^3 is 27 000); on larger ones every
search builds the box table of its query. On 64x64x32 a whole-grid table is 131k cells x ~46 steps (48 MB a
goal): 10 drones planned in 3.9-5.1 s with box tables against 7.8 s with whole-grid ones, 100 drones in
28-33 s against 38 s, same routes' costs and outcomes (docs/search.md, "Scale")."""


def prepare(world: World, queries: list[tuple[Cell, int, Cell, str]]) -> int:
    """Build whole-grid tables for many queries (start, start step, goal, objective) at once, in parallel.

    A fleet plan calls this before its searches: the queries that share a first step and an objective are
    computed together, GOALS_PER_PASS goals per backward pass (windows: the longest of the group), as many
    as fill three quarters of the cache (1000 drones on 64x64x32 would need tens of GB: most of them get
    box tables).

    Returns:
        The number of tables built.
    """
    size = world.size
    if size[0] * size[1] * size[2] > PREPARE_MAX_CELLS:
        return 0
    threads = numba.get_num_threads()
    numba.set_num_threads(max(1, min(threads, PREPARE_THREADS or threads)))
    try:
        return _prepare(world, queries)
    finally:
        numba.set_num_threads(threads)


PREPARE_THREADS = 1
"""Threads of prepare's passes (0: numba's default, every core). One: on the shared 2-core build machine two
threads measured 0.5-1.06x of one (python -m benchmarks.search heuristic), each pass waiting for the slower."""


def _prepare(world: World, queries: list[tuple[Cell, int, Cell, str]]) -> int:
    """prepare with the thread count set (see there)."""
    last = world.last_change_step
    plain = _without_closures(world)
    groups: dict[tuple[int, str], dict[Cell, int]] = {}
    for start, start_step, goal, objective in queries:
        if lookup(world, start_step, goal, objective) is not None:
            continue
        lo, hi, _ = window(world, start, start_step, goal)
        group = groups.setdefault((lo, objective), {})
        group[goal] = max(group.get(goal, 0), hi)
    built = 0
    size = world.size
    count = size[0] * size[1] * size[2]
    flat = np.arange(count, dtype=np.int64)
    for (lo, objective), goals_hi in groups.items():
        unit = objective == "steps"
        kw = _pairs_for(plain, lo, max(goals_hi.values()))
        goals = sorted(goals_hi, key=lambda g: (goals_hi[g], g))  # similar windows share a pass
        for first in range(0, len(goals), GOALS_PER_PASS):
            chunk = goals[first:first + GOALS_PER_PASS]
            hi = max(goals_hi[g] for g in chunk)
            if (built + len(chunk)) * (hi - lo) * count * 8 > _BUDGET_BYTES * 3 // 4:
                return built  # the rest would evict these: those searches build box tables instead
            static = hi == last + 1
            signature = _signature(world, lo, hi)
            bounds = _bounds(world, lo, hi)
            initial = np.empty((count, len(chunk)))
            for g, goal in enumerate(chunk):
                initial[:, g] = _bound_rows(world, goal, flat, bounds[-2 if static else -1:][:1], unit)[0]
                if static:
                    initial[~_can_reach(plain, goal), g] = np.inf
            out = np.empty((len(chunk), hi - lo, count))
            idxs = np.asarray([(g[0] * size[1] + g[1]) * size[2] + g[2] for g in chunk], dtype=np.int64)
            _backward_many(kw.lands, kw.burns, kw.overs, kw.patch_lands, kw.patch_burns,  # type: ignore[attr-defined]
                           kw.pair_slot, plain.last_change_step, lo, static,  # type: ignore[attr-defined]
                           _CONVERGED_SWEEPS if EXACT else STATIC_SWEEPS, idxs, unit, initial, out)
            for g, goal in enumerate(chunk):
                _remember(world, goal, objective, CostToGo(out[g], lo, (0, 0, 0, *size), last, signature))
                built += 1
    return built


def _bound_rows(world: World, goal: Cell, cells: np.ndarray, bounds: np.ndarray, unit: bool) -> np.ndarray:
    """The closed-form bound of flat ``cells`` for every bounds row: the search kernel's arithmetic exactly
    (the same products and maxima; with the kernel's shortcut condition the other norms cannot exceed the
    first, so the maximum over all four is the same float)."""
    _, ny, nz = world.size
    rest = cells // nz
    adx = np.abs(rest // ny - goal[0])
    ady = np.abs(rest % ny - goal[1])
    adz = np.abs(cells % nz - goal[2])
    hxy = np.maximum(adx, ady)
    c3 = np.maximum(hxy, adz)
    if unit:
        return np.asarray(c3[None, :] * bounds[:, 4:5])
    out = bounds[:, 0:1] * (adz + c3)[None, :]
    for column, norm in ((1, c3), (2, hxy), (3, adz)):
        out = np.maximum(out, bounds[:, column:column + 1] * norm[None, :])
    return np.asarray(out)


_FAST = {"nsz", "arcp", "contract", "reassoc"}
"""Fast-math flags that leave one addition and a minimum bit-exact but let the goal loop vectorize (no "nnan"
or "ninf": inf marks cells that cannot reach the goal)."""


@numba.njit(cache=True, parallel=True, fastmath=_FAST)
def _pass_many(land: np.ndarray, burn: np.ndarray, over: np.ndarray, patch_land: np.ndarray, patch_burn: np.ndarray,
               goal_idxs: np.ndarray, unit: bool, raise_only: bool, after: np.ndarray, here: np.ndarray) -> None:
    """One backward step for G goals: here[c, g] = min over c's actions of cost + after[landing, g] (0 at a
    goal; with ``raise_only`` never below after[c, g], the Jacobi sweep of the time-invariant row)."""
    count, goals = after.shape
    inf = np.inf
    for ci in numba.prange(count):
        c = np.int64(ci)  # prange's index is unsigned; mixed with int64 it would become a float
        # Plain 2D indexing, no row views: a view's reference count is shared by all threads (atomic
        # increments on one cache line made 2 threads 3-5x slower than 1, measured).
        for g in range(goals):
            here[c, g] = inf
        row = c
        patched = over.size > 0 and over[c] >= 0
        if patched:
            row = np.int64(over[c])
        for col in range(26 if raise_only else 27):  # the time-invariant row: no waits (below)
            lidx = patch_land[row, col] if patched else land[row, col]
            if lidx < 0:
                continue
            cost = 1.0 if unit else (patch_burn[row, col] if patched else burn[row, col])
            for g in range(goals):
                here[c, g] = min(here[c, g], cost + after[lidx, g])
        if raise_only:
            for g in range(goals):
                here[c, g] = max(here[c, g], after[c, g])
    for g in range(goals):
        here[goal_idxs[g], g] = 0.0


@numba.njit(cache=True)
def _backward_many(lands: Any, burns: Any, overs: Any, patch_lands: Any, patch_burns: Any, pair_slot: np.ndarray,
                   plain_last: int, lo: int, static: bool, sweeps: int, goal_idxs: np.ndarray, unit: bool,
                   start: np.ndarray, out: np.ndarray) -> None:
    """``_backward`` over the whole grid for G goals at once (``out`` (G, rows, cells)), cells in parallel.

    Each outcome row is read once for all G goals (the pass is bound by those reads), and the G values of a
    landing sit side by side. ``start`` (cells, G): the bound after the last row, or with ``static`` the
    bound at the last change, which ``sweeps`` Jacobi sweeps under the final pair raise (each keeps it a
    consistent lower bound: the new value is at most cost + the old value of every landing, and the old
    values only rise).
    """
    goals, rows, count = out.shape
    after = start.copy()
    for g in range(goals):
        after[goal_idxs[g], g] = 0.0
    here = np.empty_like(after)
    top = rows - 1
    if static:
        t = lo + top
        slot = pair_slot[t if t < plain_last else plain_last]
        for _ in range(sweeps):
            _pass_many(lands[slot], burns[slot], overs[slot], patch_lands[slot], patch_burns[slot], goal_idxs,
                       unit, True, after, here)
            after, here = here, after
        for g in range(goals):
            out[g, top] = after[:, g]
        top -= 1
    for r in range(top, -1, -1):
        t = lo + r
        slot = pair_slot[t if t < plain_last else plain_last]
        _pass_many(lands[slot], burns[slot], overs[slot], patch_lands[slot], patch_burns[slot], goal_idxs, unit,
                   False, after, here)
        for g in range(goals):
            out[g, r] = here[:, g]
        after, here = here, after


@numba.njit(cache=True)
def _backward(lands: Any, burns: Any, overs: Any, patch_lands: Any, patch_burns: Any, pair_slot: np.ndarray,
              plain_last: int, lo: int, static: bool, sweeps: int, cells: np.ndarray, box_pos: np.ndarray,
              ext_of: np.ndarray, goal_idx: int, unit: bool, fallback: np.ndarray, out: np.ndarray) -> None:
    """Fill ``out`` (rows = hi - lo, box cells) backward from the window's end (see the module docstring).

    The pass runs over the box grown by 2 cells (every landing of a box cell lies in it): ``cells`` are its
    flat indices, ``box_pos`` their box index (-1 on the ring around the box, whose values are the bound
    ``fallback[r]``), ``ext_of`` the position in ``cells`` of every flat cell (-1 elsewhere). Index arrays
    instead of coordinates: integer divisions cost more than the rest of an edge.
    ``static``: the last row is the time-invariant row of the last change (Gauss-Seidel, ``sweeps`` at most);
    otherwise the values after the last row are the bound (``fallback[rows]``).
    """
    rows = out.shape[0]
    count = cells.shape[0]
    inf = np.inf
    after = fallback[rows].copy()
    here = np.empty(count)
    top = rows - 1
    if static:
        r = top
        slot = pair_slot[lo + r if lo + r < plain_last else plain_last]
        land, burn, over = lands[slot], burns[slot], overs[slot]
        patch_land, patch_burn = patch_lands[slot], patch_burns[slot]
        for e in range(count):
            here[e] = 0.0 if cells[e] == goal_idx else fallback[r, e]
        for sweep in range(sweeps):
            changed = False
            for k in range(count):
                e = k if sweep % 2 == 0 else count - 1 - k
                idx = cells[e]
                if box_pos[e] < 0 or idx == goal_idx:
                    continue
                row = idx
                patched = over.size > 0 and over[idx] >= 0
                if patched:
                    row = over[idx]
                best = inf
                for col in range(26):  # no wait: a zero-cost self-loop would pin a pad at its bound
                    lidx = patch_land[row, col] if patched else land[row, col]
                    if lidx < 0:
                        continue
                    cost = 1.0 if unit else (patch_burn[row, col] if patched else burn[row, col])
                    v = cost + here[ext_of[lidx]]
                    if v < best:
                        best = v
                if best > here[e]:
                    here[e] = best
                    changed = True
            if not changed:
                break
        for e in range(count):
            if box_pos[e] >= 0:
                out[r, box_pos[e]] = here[e]
        after, here = here, after
        top = rows - 2
    for r in range(top, -1, -1):
        t = lo + r
        slot = pair_slot[t if t < plain_last else plain_last]
        land, burn, over = lands[slot], burns[slot], overs[slot]
        patch_land, patch_burn = patch_lands[slot], patch_burns[slot]
        for e in range(count):
            b = box_pos[e]
            if b < 0:
                here[e] = fallback[r, e]
                continue
            idx = cells[e]
            if idx == goal_idx:
                here[e] = 0.0
                out[r, b] = 0.0
                continue
            row = idx
            patched = over.size > 0 and over[idx] >= 0
            if patched:
                row = over[idx]
            best = inf
            for col in range(27):
                lidx = patch_land[row, col] if patched else land[row, col]
                if lidx < 0:
                    continue
                cost = 1.0 if unit else (patch_burn[row, col] if patched else burn[row, col])
                v = cost + after[ext_of[lidx]]
                if v < best:
                    best = v
            here[e] = best
            out[r, b] = best
        after, here = here, after
