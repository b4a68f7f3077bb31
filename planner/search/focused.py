"""The focused cost-to-go: one query's exact time-dependent cost-to-go where its search goes, a bound elsewhere.

The whole-grid table of planner.search.cost_to_go costs every cell at every step (27 000 cells x 27 actions x
35 steps a goal on fleet100), while an A* guided by it expands about a hundred states. Here the same values
h*(c, t) (least cost from cell c at step t to the goal over the real outcome arrays, fuel, closures,
reservations and the horizon ignored) come from a backward A* over the time-expanded graph, nodes (c, t) for
the query's start step t0 <= t <= L (the last change; the node (c, L) stands for every step >= L, whose
transitions are the final pair's), focused on the query's start by a forward bound F:

* F(c, t) = the closed-form bound (planner.search.heuristic.Bounds, the weights valid from t0 on) of the
  displacement start -> c, rounded down to a multiple of 1/256, and inf where c lies farther than
  ``step_reach * (t - t0)`` (Chebyshev) from the start for t < L: no route gets there by step t. F is a
  forward-consistent lower bound of the cost from (start, t0) to (c, t): F(v) <= F(u) + cost for every
  transition (u, t) -> (v, t + 1), because the closed form is (a cost multiple of 1/256 keeps that through
  the rounding down) and the cone grows by step_reach a step.
* The search pops nodes by h*(c, t) + F(c, t) (the sources: the goal at every step, h* = 0) and stops at the
  first key above the key of the start node (start, t0), that is h*(start, t0): then every node on a route of
  cost h*(start, t0) (fuel ignored) is settled, with its exact h*.

The table the kernel reads is H(c, t) = h*(c, t) on settled nodes and K - F(c, t) elsewhere, K the first key
not settled (inf when the queue ran empty). Why H is admissible and consistent (the kernel takes max(B, H), B
the closed-form bound, consistent too):

* A* with a consistent F settles in key order, so every node not settled has h* + F >= K: K - F <= h*.
* Take a transition u -> v of cost C. Both settled: h*(u) <= C + h*(v) (Bellman). u settled, v not:
  h*(u) + F(u) <= K and F(v) <= F(u) + C, so h*(u) <= K - F(v) + C. u not settled, v settled: settling v
  queued u at key <= h*(v) + C + F(u), and every queued key is >= K, so K - F(u) <= C + h*(v). Neither:
  K - F(u) <= C + K - F(v) is F's consistency. (F = inf: K - F = -inf, so H = B, consistent with anything.)
* The queue runs empty only when no node not settled can reach the goal (every transition of a node in the
  cone stays in the cone): inf is exact there.

Outside the box of cells where H can exceed B (the settled cells, inside {c : F(c) + B(c) <= K}) the kernel
uses B alone, which equals max(B, H) there. So the table is one query's, but it is a valid heuristic for any
query to the same goal under the same wind, from any start and step it covers (it is only tightest for its
own start), so replans reuse it (planner.search.cost_to_go.lookup).

After the first key above the start's, an A* guided by H expands settled nodes only (every other state has
f = g + K - F >= K > the optimum, since g >= F), except where fuel makes the optimum dearer than h*(start):
a drone that must refuel still finds its optimal route, guided by K - F off the settled nodes.
"""

from __future__ import annotations

import math

import numba
import numpy as np
from numba.typed import List

from planner.search.heuristic import world_bounds
from planner.search.kernel_world import kernel_world, resolve_pair
from planner.search.tables import Tables, phase_pair, world_tables
from planner.world.grid import World
from planner.world.types import Cell

SETTLE_BUDGET = 400_000
"""Nodes one backward search may settle before it stops early (any stopping point gives a valid table: K is
then the first key not settled). A query whose start cannot reach its goal would otherwise settle every node
that can."""

_GRID = 256.0
"""F is rounded down to multiples of 1/_GRID: with dyadic burns every key and every K - F is then exact."""


def transposed(world: World, step: int) -> tuple[np.ndarray, np.ndarray, np.ndarray, float]:
    """The reverse of the transitions at ``step`` (the kernel's pair, patches applied), cached on the pair.

    Returns:
        (indptr, origin, cost, least) as CSR over landing cells: the transitions landing in cell v are entries
        indptr[v] .. indptr[v + 1] - 1, origin = from-cell * 27 + action column, cost their burn (float32:
        burns are multiples of 1/256 below 2^15 where the table is used, see planner.search.astar); least:
        the smallest burn of a move (not a wait), inf without moves.
    """
    tables = world_tables(world)
    pair = phase_pair(world, tables, step)
    found = pair.transposed
    if found is None:
        landing, burn, over, patch_landing, patch_burn = pair.kernel_view()
        if over.size:
            landing, burn = landing.copy(), burn.copy()
            rows = np.flatnonzero(over >= 0)
            landing[rows], burn[rows] = patch_landing[over[rows]], patch_burn[over[rows]]
        indptr, origin, cost, least = _transpose(landing, burn)
        found = pair.transposed = (indptr, origin, cost, float(least))
    return found


@numba.njit(cache=True)
def _transpose(landing: np.ndarray, burn: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, float]:
    count, cols = landing.shape
    least = np.inf
    indptr = np.zeros(count + 1, np.int64)
    for u in range(count):
        for col in range(cols):
            v = landing[u, col]
            if v >= 0:
                indptr[v + 1] += 1
    for v in range(count):
        indptr[v + 1] += indptr[v]
    fill = indptr[:-1].copy()
    origin = np.empty(indptr[count], np.int32)
    cost = np.empty(indptr[count], np.float32)
    for u in range(count):
        for col in range(cols):
            v = landing[u, col]
            if v >= 0:
                k = fill[v]
                origin[k] = u * cols + col
                cost[k] = burn[u, col]
                fill[v] = k + 1
                if col < cols - 1 and burn[u, col] < least:
                    least = burn[u, col]
    return indptr, origin, cost, least


_WORK: dict[int, tuple[np.ndarray, np.ndarray]] = {}


def _work(nodes: int) -> tuple[np.ndarray, np.ndarray]:
    """The backward search's node arrays (value, F) for ``nodes`` nodes: inf / any on entry, and reset after
    each use on the nodes it touched only, so that a query pays for its nodes, not for the grid times the
    steps. float32: the values are multiples of 1/256 below 2^15 (dyadic burns, unit costs), exact in its 24
    bits, and half the memory the search walks through."""
    found = _WORK.get(nodes)
    if found is None:
        _WORK.clear()
        found = _WORK[nodes] = (np.full(nodes, np.inf, dtype=np.float32), np.zeros(nodes, dtype=np.float32))
    return found


def weights(world: World, step: int, least: float) -> np.ndarray:
    """(zcheb, cheb, cheb_xy, z, 1 / step_reach, step_reach) of the closed form valid from ``step`` on, and
    ``least`` (the smallest burn of a move from then on)."""
    b = world_bounds(world, step)
    return np.asarray([b.zcheb, b.cheb, b.cheb_xy, b.z, 1.0 / b.step_reach, b.step_reach, least], dtype=np.float64)


@numba.njit(cache=True, inline="always")
def _closed_form(w: np.ndarray, unit: bool, adx: int, ady: int, adz: int) -> float:
    """planner.search.kernel's closed-form bound of a displacement (the same products and maxima)."""
    hxy = adx if adx > ady else ady
    c3 = hxy if hxy > adz else adz
    if unit:
        return float(c3 * w[4])
    return float(max(w[0] * (adz + c3), w[1] * c3, w[2] * hxy, w[3] * adz))


@numba.njit(cache=True, inline="always")
def _parts(w: np.ndarray, unit: bool, ny: int, nz: int, start: int, cell: int,
           pads: np.ndarray) -> tuple[int, float, float]:
    """The step-independent parts of F(cell, .): (Chebyshev distance from the start, closed form start ->
    cell, least closed form start -> pad -> cell); ``pads``: (x, y, z, closed form start -> pad) rows."""
    srest, rest = start // nz, cell // nz
    x, y, z = rest // ny, rest % ny, cell % nz
    adx = abs(x - srest // ny)
    ady = abs(y - srest % ny)
    adz = abs(z - start % nz)
    c3 = max(adx, ady, adz)
    if unit:
        return c3, c3 * w[4], np.inf
    via = np.inf
    for i in range(pads.shape[0]):
        v = pads[i, 3] + _closed_form(w, unit, abs(x - int(pads[i, 0])), abs(y - int(pads[i, 1])),
                                      abs(z - int(pads[i, 2])))
        if v < via:
            via = v
    return c3, _closed_form(w, unit, adx, ady, adz), via


@numba.njit(cache=True, inline="always")
def _combine(w: np.ndarray, unit: bool, c3: int, direct: float, via: float, t: int, t0: int, last: int) -> float:
    """F(cell, t) from its parts (module docstring): inf outside the cone, else the closed form, raised to
    least * (t - t0) (every step off a pad is a move) unless a wait on a pad is cheaper, rounded down."""
    if t < last and c3 > w[5] * (t - t0):
        return np.inf
    if unit:
        return max(direct, float(t - t0))
    moving = w[6] * (t - t0)
    f = max(direct, min(moving, via))
    return float(math.floor(f * 256.0) / 256.0)


@numba.njit(cache=True, inline="always")
def _queue(head: np.ndarray, enode: np.ndarray, enext: np.ndarray, entries: int, node: int,
           bucket: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Entry ``entries`` of the bucket queue: ``node`` at the front of ``bucket``'s list (the arrays grown
    as needed, so the caller rebinds them)."""
    while bucket >= head.size:
        head = np.concatenate((head, np.full(head.size, -1, np.int64)))
    if entries == enode.size:
        enode = np.concatenate((enode, np.empty(enode.size, np.int64)))
        enext = np.concatenate((enext, np.empty(enext.size, np.int64)))
    enode[entries], enext[entries] = node, head[bucket]
    head[bucket] = entries
    return head, enode, enext


@numba.njit(cache=True)
def _settle(indptrs: List, origins: List, costs: List, slot_of: np.ndarray, count: int, ny: int, nz: int,
            t0: int, last: int, start: int, goal: int, w: np.ndarray, unit: bool, pads: np.ndarray,
            budget: int, dist: np.ndarray, fval: np.ndarray) -> tuple[float, float, np.ndarray, int]:
    """The backward A* (module docstring) over nodes (t - t0) * count + cell, t0 <= t <= last.

    ``slot_of[t - t0]``: the index in the lists of the reverse transitions taken at t (at ``last``, the
    final pair's, waits excluded: the node stands for every later step). ``dist`` (inf on entry): h* so far
    on queued nodes, -1 - h* on settled ones, -inf outside the cone (one read tells a relaxation all three);
    ``fval``: F of the queued and settled nodes.

    The queue is a bucket queue on key * 256: keys are exact multiples of 1/256 (dyadic burns or unit costs,
    F rounded down) and never decrease (F is consistent), so a pop is a scan to the next non-empty bucket.

    Returns:
        (K, h*(start, t0) or inf, the nodes touched, how many were settled); the caller resets the touched
        nodes.
    """
    inf = np.inf
    head = np.full(1024, -1, np.int64)
    enode = np.empty(1024, np.int64)
    enext = np.empty(1024, np.int64)
    entries = 0
    touched = np.empty(1024, np.int64)
    ntouched = 0
    gc3, gdirect, gvia = _parts(w, unit, ny, nz, start, goal, pads)
    for t in range(t0, last + 1):
        node = (t - t0) * count + goal
        f = _combine(w, unit, gc3, gdirect, gvia, t, t0, last)
        if ntouched == touched.size:
            touched = np.concatenate((touched, np.empty(touched.size, np.int64)))
        touched[ntouched] = node
        ntouched += 1
        if f == inf:
            dist[node] = -inf
            continue
        dist[node] = 0.0
        fval[node] = f
        head, enode, enext = _queue(head, enode, enext, entries, node, int(f * 256.0))
        entries += 1
    stop = 1 << 60
    cur_slot = -1
    indptr, origin, cost = indptrs[0], origins[0], costs[0]
    answer = inf
    start_value = inf
    settled = 0
    current = 0
    while True:
        while current < head.size and head[current] < 0:
            current += 1
        if current == head.size:
            break
        e = head[current]
        node = enode[e]
        base = dist[node]
        if base < 0.0:  # settled already: a stale entry
            head[current] = enext[e]
            continue
        if current > stop or settled >= budget:
            answer = current / 256.0
            break
        head[current] = enext[e]
        dist[node] = -1.0 - base
        settled += 1
        if node == start:  # the start at t0 (row 0)
            stop = current
            start_value = base
        row = node // count
        v = node - row * count
        t = t0 + row
        for part in range(2):
            # Predecessors: at t - 1 through the transitions of t - 1, and at the final row also at the
            # final row itself (the final pair, waits left out: a wait there stays on the same node).
            if part == 0:
                pt = t - 1
                if pt < t0:
                    continue
            else:
                if t != last:
                    continue
                pt = last
            slot = slot_of[pt - t0]
            if slot != cur_slot:  # a typed-list read increfs its array: only when the slot changes
                indptr, origin, cost = indptrs[slot], origins[slot], costs[slot]
                cur_slot = slot
            prow = (pt - t0) * count
            for k in range(indptr[v], indptr[v + 1]):
                code = origin[k]
                u = code // 27
                if part == 1 and code - u * 27 == 26:
                    continue
                unode = prow + u
                through = base + (1.0 if unit else np.float64(cost[k]))
                old = dist[unode]
                if through < old:  # false on settled nodes and outside the cone (both negative)
                    if old == inf:
                        if ntouched == touched.size:
                            touched = np.concatenate((touched, np.empty(touched.size, np.int64)))
                        touched[ntouched] = unode
                        ntouched += 1
                        c3, direct, via = _parts(w, unit, ny, nz, start, u, pads)
                        fu = _combine(w, unit, c3, direct, via, pt, t0, last)
                        if fu == inf:
                            dist[unode] = -inf
                            continue
                        fval[unode] = fu
                    dist[unode] = through
                    head, enode, enext = _queue(head, enode, enext, entries, unode,
                                                int((through + fval[unode]) * 256.0))
                    entries += 1
    return answer, start_value, touched[:ntouched], settled


@numba.njit(cache=True)
def _box(count: int, nx: int, ny: int, nz: int, t0: int, last: int, start: int, goal: int, w: np.ndarray,
         wb: np.ndarray, unit: bool, pads: np.ndarray, k_value: float, touched: np.ndarray,
         dist: np.ndarray) -> np.ndarray:
    """(x0, y0, z0, bx, by, bz): the bounding box of the settled cells and of {c : F0(c) + B(c) <= K} (F0 the
    closed form from the start, at most F at every step; B with the weights ``wb`` of the table's first step,
    the smallest), which holds every cell where H can exceed B."""
    lo = np.array([nx, ny, nz])
    hi = np.array([-1, -1, -1])
    gx, gy, gz = goal // nz // ny, goal // nz % ny, goal % nz
    sx, sy, sz = start // nz // ny, start // nz % ny, start % nz
    for i in range(touched.size):
        node = touched[i]
        if -np.inf < dist[node] < 0.0:
            cell = node % count
            x, y, z = cell // nz // ny, cell // nz % ny, cell % nz
            lo[0], lo[1], lo[2] = min(lo[0], x), min(lo[1], y), min(lo[2], z)
            hi[0], hi[1], hi[2] = max(hi[0], x), max(hi[1], y), max(hi[2], z)
    if k_value == np.inf:
        return np.array([0, 0, 0, nx, ny, nz])
    # Both bounds are at least ``axis`` times the displacement along any one axis: planes and lines that
    # cannot hold a cell of the region are skipped.
    axis = w[4] if unit else max(w[0], w[1], w[2])
    axis_b = wb[4] if unit else max(wb[0], wb[1], wb[2])
    for x in range(nx):
        if axis * abs(x - sx) + axis_b * abs(x - gx) > k_value:
            continue
        for y in range(ny):
            if axis * abs(y - sy) + axis_b * abs(y - gy) > k_value:
                continue
            inside_xy = lo[0] <= x <= hi[0] and lo[1] <= y <= hi[1]
            for z in range(nz):
                if inside_xy and lo[2] <= z <= hi[2]:
                    continue
                # The closed form from the start is at most F at any step: a superset of the region, without
                # F's pads and steps (four times the scan's cost, for a box a few cells larger).
                f = _closed_form(w, unit, abs(x - sx), abs(y - sy), abs(z - sz))
                if f + _closed_form(wb, unit, abs(x - gx), abs(y - gy), abs(z - gz)) <= k_value:
                    lo[0], lo[1], lo[2] = min(lo[0], x), min(lo[1], y), min(lo[2], z)
                    hi[0], hi[1], hi[2] = max(hi[0], x), max(hi[1], y), max(hi[2], z)
    if hi[0] < 0:
        return np.array([gx, gy, gz, 1, 1, 1])
    return np.array([lo[0], lo[1], lo[2], hi[0] - lo[0] + 1, hi[1] - lo[1] + 1, hi[2] - lo[2] + 1])


@numba.njit(cache=True)
def _fill(box: np.ndarray, count: int, ny: int, nz: int, t0: int, first: int, last: int, start: int,
          w: np.ndarray, unit: bool, pads: np.ndarray, k_value: float, touched: np.ndarray, dist: np.ndarray,
          out: np.ndarray) -> None:
    """out[r, b] = H(cell of box index b, step first + r) (module docstring): K - F everywhere (-inf outside
    the cone), then h* on the settled nodes."""
    x0, y0, z0, bx, by, bz = box[0], box[1], box[2], box[3], box[4], box[5]
    cells = bx * by * bz
    c3s = np.empty(cells, np.int64)
    directs = np.empty(cells)
    vias = np.empty(cells)
    for i in range(bx):
        for j in range(by):
            for k in range(bz):
                b = (i * by + j) * bz + k
                c3s[b], directs[b], vias[b] = _parts(w, unit, ny, nz, start, ((x0 + i) * ny + y0 + j) * nz + z0 + k,
                                                     pads)
    for r in range(last - first + 1):
        t = first + r
        for b in range(cells):
            f = _combine(w, unit, c3s[b], directs[b], vias[b], t, t0, last)
            out[r, b] = -np.inf if f == np.inf else k_value - f
    for i in range(touched.size):
        node = touched[i]
        value = dist[node]
        if not -np.inf < value < 0.0:
            continue
        row = node // count
        r = t0 + row - first
        if r < 0:
            continue
        cell = node - row * count
        rest = cell // nz
        x, y, z = rest // ny - x0, rest % ny - y0, cell % nz - z0
        if 0 <= x < bx and 0 <= y < by and 0 <= z < bz:
            out[r, (x * by + y) * bz + z] = -1.0 - value


@numba.njit(cache=True)
def _reset(touched: np.ndarray, dist: np.ndarray) -> None:
    for i in range(touched.size):
        dist[touched[i]] = np.inf


_SLOTS: dict[tuple[int, int, int], tuple[List, List, List, np.ndarray, float]] = {}


def _reverse_lists(world: World, tables: Tables, t0: int, last: int) -> tuple[List, List, List, np.ndarray, float]:
    """The reverse transitions of steps t0 .. ``last`` as the lists ``_settle`` reads (past the world's own last
    change, its final pair), and the least burn of a move among them (cached per world view, t0 and last)."""
    key = (id(tables), t0, last)
    found = _SLOTS.get(key)
    if found is not None:
        return found
    own_last = world.last_change_step
    kw = kernel_world(world, tables)
    indptrs, origins, costs = List(), List(), List()
    slot_of = np.empty(last - t0 + 1, np.int64)
    seen: dict[int, int] = {}
    least = math.inf
    for t in range(t0, last + 1):
        step = min(t, own_last)
        if kw.pair_slot[step] < 0:
            resolve_pair(world, tables, kw, step)
        reverse = transposed(world, step)
        least = min(least, reverse[3])
        index = seen.get(id(reverse[0]))
        if index is None:
            index = seen[id(reverse[0])] = len(indptrs)
            indptrs.append(reverse[0])
            origins.append(reverse[1])
            costs.append(reverse[2])
        slot_of[t - t0] = index
    found = (indptrs, origins, costs, slot_of, least)
    if len(_SLOTS) > 16:
        _SLOTS.clear()
        _LIVE.clear()
    _SLOTS[key] = found
    _LIVE[key] = tables
    return found


_LIVE: dict[tuple[int, int, int], Tables] = {}
"""Keeps the Tables of a _SLOTS key alive, so that its id is not reused while the entry exists."""


def focused_values(world: World, start: Cell, start_step: int, goal: Cell, objective: str,
                   last: int) -> tuple[np.ndarray, int, tuple[int, int, int, int, int, int], int, float]:
    """H for one query over its box and the steps min(start_step + 1, L) .. L (module docstring).

    ``world`` must have no closures (the table ignores them: planner.search.cost_to_go); ``last`` is the last
    change of the world searched (its closures may end after the wind's last change): the rows run up to it,
    so that the kernel's step index (clamped there) finds them, and the transitions past ``world``'s own last
    change are its final pair's.

    Returns:
        (values (rows, box cells), the step of row 0, the box, how many nodes were settled, h*(start, start
        step) with fuel ignored, inf when not settled).
    """
    t0 = min(start_step, last)
    first = min(start_step + 1, last)
    size = world.size
    count = size[0] * size[1] * size[2]
    unit = objective == "steps"
    tables = world_tables(world)
    indptrs, origins, costs, slot_of, least = _reverse_lists(world, tables, t0, last)
    dist, fval = _work((last - t0 + 1) * count)
    _, ny, nz = size
    flat = (start[0] * ny + start[1]) * nz + start[2]
    goal_idx = (goal[0] * ny + goal[1]) * nz + goal[2]
    w = weights(world, t0, least)
    bounds = world_bounds(world, t0)
    pads = np.asarray([(*p, bounds.fuel_to_go(p[0] - start[0], p[1] - start[1], p[2] - start[2]))
                       for p in sorted(world.stations | world.safe_zones) if world.in_bounds(p)],
                      dtype=np.float64).reshape(-1, 4)
    k_value, start_value, touched, settled = _settle(indptrs, origins, costs, slot_of, count, ny, nz, t0, last, flat,
                                                     goal_idx, w, unit, pads, SETTLE_BUDGET, dist, fval)
    try:
        box = _box(count, size[0], ny, nz, t0, last, flat, goal_idx, w, weights(world, first, least), unit, pads,
                   k_value, touched, dist)
        values = np.empty((last - first + 1, int(box[3] * box[4] * box[5])))
        _fill(box, count, ny, nz, t0, first, last, flat, w, unit, pads, k_value, touched, dist, values)
    finally:
        _reset(touched, dist)
    return values, first, tuple(int(v) for v in box), settled, start_value  # type: ignore[return-value]
