"""The compiled inner loop of planner.search.astar's A* over (cell, fuel, step), with its heap and hash tables.

One search in the house: planner.search.astar prepares arrays and calls :func:`run`, which expands states until it
finds the goal, empties the heap, exhausts the budget, or needs something only Python can build (a phase
pair's outcome arrays, a step's bounds and goal table, a station table, the reachability check). Then it
returns a ``NEED_*`` status with the state intact; Python builds the missing piece and calls again, and the
search resumes exactly where it stopped (at the pending node and action column).

Semantics are those documented in planner.search.astar._search (and docs/search.md): lexicographic (g1, g2), heap
key (f1, f2, -depth, counter) with counter = node id (so ties break as heapq's tuples did), step folding,
dominance labels, exact (dyadic) or rounded (``round(x, FUEL_DIGITS)``, reproduced bit for bit by
:func:`round_fuel`) fuel arithmetic.
"""

from __future__ import annotations

import numba
import numpy as np
from numba.typed import List

from planner.search.goal_search import GoalState, settle
from planner.search.goal_search import new_state as new_goal_state
from planner.search.primitives import FREE_SLOT, NEG_ZERO_BITS, hash_key, heap_pop, heap_push, round_fuel

FOUND, EMPTY, EXHAUSTED, NEED_REACH, NEED_PAIR, NEED_STEP, NEED_VIA, NEED_ROOM = range(8)
"""Statuses of :func:`run`; the NEED_* ones come with an argument (pair: step t; step/via: step index c; room: the
ROOM_* table that is full, which Python grows with :meth:`Scratch.grow` before calling again)."""
ROOM_POOL, ROOM_LABELS, ROOM_CLOSED, ROOM_BEST = range(4)
# Internal statuses of _expand: the node needs another pair, goal or station state than the ones it was given.
_SWITCH_PAIR, _SWITCH_GOAL, _SWITCH_VIA = 8, 9, 10

# counters of Scratch.ints
_POOL, _HEAP, _CLOSED, _LABELS, _BEST, _EXPANSIONS, _PENDING, _PENDING_COL, _GEN = range(9)

# ip (integer parameters) of run()
(P_GOAL, P_GX, P_GY, P_GZ, P_START_STEP, P_LAST_CHANGE, P_FOLD, P_LIMIT, P_TIMED, P_BY_FUEL, P_EXACT,
 P_FUEL_AWARE, P_BUDGET, P_CHECK_REACH, P_BASE, P_HAS_RES, P_NCELLS, P_UNWEIGHTED, P_HSTAR, P_HX0, P_HY0, P_HZ0,
 P_HBX, P_HBY, P_HBZ, P_HOFF, P_START, P_NY, P_NZ, P_DENSE, P_MY, P_KY, P_MZ, P_KZ) = range(34)
P_COUNT = 34

DENSE_KEYS = 1 << 20
"""A search with at most this many keys (folded steps times cells) indexes the closed table by its key (32 MB at
most), with no hashing; a larger one hashes the key into a table sized by the states it closes."""

_POOL_W, _HEAP_W, _CLOSED_W, _LABEL_W, _BEST_W = 8, 4, 4, 8, 8
_NO_ROWS_INT = np.zeros((1, 27), dtype=np.int64)
_NO_ROWS_FLOAT = np.zeros((1, 27), dtype=np.float64)
"""Initial values of the kernel's current-pair arrays (replaced before any read)."""

KEEP_POOL_ROWS = 1 << 18
"""A scratch whose pool grew past this many nodes (16 MB) is trimmed back to its first size after its search."""


class Scratch:
    """The search's tables, kept from one search to the next: nothing is allocated or cleared per search.

    Each table is an int64 record array with a float64 view of the same memory (``*_f``), one record per row,
    so that a lookup touches one cache line instead of one per field (the search is memory bound). The two
    hash tables stamp each slot with the search's generation (``ints[_GEN]``): a slot stamped by an earlier
    search is free, so a new search starts by incrementing the generation instead of clearing them.
    Python grows a full table (NEED_ROOM) and keeps the larger one.
    """

    def __init__(self, capacity: int = 1024) -> None:
        self.capacity = max(64, capacity)
        self.ints = np.zeros(9, dtype=np.int64)
        """pool, heap, closed, label and best counts, expansions, pending node and column, generation; a pool
        count of 0 makes the next run() start a new search."""
        self.closed = np.zeros((2 * self.capacity, _CLOSED_W), np.int64)
        """Generation, key min(step, fold) * ncells + cell, first label: row = key for a dense search (ip[P_DENSE]),
        else open addressing."""
        self._fresh_tables()

    def _fresh_tables(self) -> None:
        cap = self.capacity
        self.pool = np.zeros((cap, _POOL_W), np.int64)
        """Nodes: cell, step, parent, action column; fuel, g1, g2 in the float view (columns 4-6)."""
        self.heap = np.zeros((cap, _HEAP_W), np.int64)
        """Binary heap: f1, f2 (float view), -depth, node id (= heapq's push counter)."""
        self.labels = np.zeros((cap, _LABEL_W), np.int64)
        """Dominance labels: fuel, g1, g2 (float view, columns 0-2), step, next label of the key."""
        self.best = np.zeros((2 * cap, _BEST_W), np.int64)
        """Open addressing: generation, key, fuel (the key's second part), n1, n2 (float view, columns 2-4),
        step."""
        self.pool_f = self.pool.view(np.float64)
        self.labels_f = self.labels.view(np.float64)

    def trim(self) -> None:
        """Shrink the tables back to their first size if a search grew them past KEEP_POOL_ROWS nodes (the closed
        table stays if a dense search sized it: its rows are per key, not per search)."""
        if self.pool.shape[0] > KEEP_POOL_ROWS:
            self._fresh_tables()
            if self.closed.shape[0] > 2 * DENSE_KEYS:
                self.closed = np.zeros((2 * self.capacity, _CLOSED_W), np.int64)

    def grow(self, which: int) -> None:
        """Double the table ``which`` (a ROOM_* value), keeping its entries."""
        if which == ROOM_POOL:
            self.pool, self.heap = _doubled(self.pool), _doubled(self.heap)
            self.pool_f = self.pool.view(np.float64)
        elif which == ROOM_LABELS:
            self.labels = _doubled(self.labels)
            self.labels_f = self.labels.view(np.float64)
        elif self.ints[_GEN] == 0:  # no search ran yet (generations start at 1): nothing to keep
            table = self.closed if which == ROOM_CLOSED else self.best
            doubled = np.zeros((2 * table.shape[0], table.shape[1]), np.int64)
            if which == ROOM_CLOSED:
                self.closed = doubled
            else:
                self.best = doubled
        elif which == ROOM_CLOSED:
            self.closed = _rehashed(self.closed, self.ints[_GEN], False)
        else:
            self.best = _rehashed(self.best, self.ints[_GEN], True)

    def fit_keys(self, keys: int) -> None:
        """Give the closed table a row per key (for a dense search over ``keys`` keys)."""
        if self.closed.shape[0] < keys:
            self.closed = np.zeros((1 << (keys - 1).bit_length(), _CLOSED_W), np.int64)

    @property
    def expansions(self) -> int:
        return int(self.ints[_EXPANSIONS])


def _doubled(a: np.ndarray) -> np.ndarray:
    out = np.zeros((2 * a.shape[0], a.shape[1]), np.int64)
    out[:a.shape[0]] = a
    return out


@numba.njit(cache=True)
def _rehashed(table: np.ndarray, gen: int, by_fuel: bool) -> np.ndarray:
    """The live entries (stamped ``gen``) of a hash table in one twice its size (``by_fuel``: the best table,
    keyed on (key, fuel), else the closed table, keyed on key)."""
    size = 2 * table.shape[0]
    mask = size - 1
    out = np.zeros((size, table.shape[1]), np.int64)
    for i in range(table.shape[0]):
        if table[i, 0] == gen:
            k = _fuel_slot(table[i, 1], table[i, 2], mask) if by_fuel else _state_slot(table[i, 1], mask)
            while out[k, 0] == gen:
                k = (k + 1) & mask
            out[k] = table[i]
    return out


def divisor(d: int) -> tuple[int, int]:
    """(m, k) with (n * m) >> k == n // d for every 0 <= n < 2^31 (Granlund and Montgomery, "Division by invariant
    integers using multiplication", PLDI 1994): the kernel splits flat cell indices into coordinates this way,
    since a 64-bit division costs tens of cycles, twice per successor.

    With k = 31 + ceil(log2 d) and m = ceil(2^k / d), the error e = m * d - 2^k is below d, so n * m / 2^k =
    n // d + (n mod d + n * e / 2^k) / d, and n * e < 2^31 * 2^ceil(log2 d) = 2^k keeps the fraction below 1;
    n * m < 2^31 * 2^32 fits int64.
    """
    k = 31 + (d - 1).bit_length()
    return -(-(1 << k) // d), k


@numba.njit(cache=True, inline="always")
def _state_slot(key: int, mask: int) -> int:
    """Home slot of a (folded step, cell) key in the closed table. A scrambling hash: slots that keep the cell
    order (for cache locality) made linear probing cluster into runs of thousands (measured: 20x slower)."""
    return hash_key(key, mask)


@numba.njit(cache=True, inline="always")
def _fuel_slot(key: int, fuel_bits: int, mask: int) -> int:
    """Home slot of a (key, fuel) entry of the best table; -0.0 hashes as 0.0 (the same dict key in Python)."""
    bits = 0 if fuel_bits == NEG_ZERO_BITS else fuel_bits
    return hash_key(key * 1_000_003 + (bits ^ (bits >> 40)), mask)


@numba.njit(cache=True)
def route_nodes(pool: np.ndarray, node: int) -> tuple[np.ndarray, np.ndarray]:
    """The nodes from the start to ``node`` in ``pool``: (cell, step, action column) per node, and its fuel."""
    count = 0
    current = node
    while current >= 0:
        count += 1
        current = pool[current, 2]
    rows = np.empty((count, 3), np.int64)
    fuels = np.empty(count)
    pool_f = pool.view(np.float64)
    current = node
    for i in range(count - 1, -1, -1):
        rows[i, 0], rows[i, 1], rows[i, 2] = pool[current, 0], pool[current, 1], pool[current, 3]
        fuels[i] = pool_f[current, 4]
        current = pool[current, 2]
    return rows, fuels


# --- the search -------------------------------------------------------------------------------------------

@numba.njit(cache=True)
def run(ints: np.ndarray, ip: np.ndarray, refuel: float, capacity: float, start_fuel: float, pool: np.ndarray,
        heap: np.ndarray, closed: np.ndarray, labels: np.ndarray, best: np.ndarray, pairs: List,
        pair_slot: np.ndarray, station: np.ndarray, bounds: np.ndarray, ready: np.ndarray, tslot: np.ndarray,
        goals: List, vslot: np.ndarray, vias: List, forever: np.ndarray, held: np.ndarray, swaps: np.ndarray,
        hstar: np.ndarray, station_burn: np.ndarray) -> tuple[int, int]:
    """Run (or resume) the search; returns (status, argument).

    Args:
        ints, pool, heap, closed, labels, best: the search's tables (a :class:`Scratch`); ``ints[0] == 0``
            starts a new search from cell ip[P_START] at step ip[P_START_STEP] with ``start_fuel``.
        ip: int64[P_COUNT] parameters (P_* indices); refuel, capacity: of the world's fuel model.
        pairs: per pair slot, its kernel view (planner.search.tables.KernelPair).
        pair_slot: per step t <= last change, the slot of the pair of (phase t, phase t+1) or -1 (NEED_PAIR).
        station: uint8 per cell (flat index (x * ip[P_NY] + y) * ip[P_NZ] + z).
        bounds: float64 (nb, 5) per step index c = min(t + 1, last change) - base: the closed-form weights
            (zcheb, cheb, cheb_xy, z, 1 / step reach); ready[c] = 0 until bounds and table are known
            (NEED_STEP). tslot[c]: index into ``goals`` (paused reverse Dijkstras, planner.search.goal_search,
            each with its graph's indptr, indices and data; >= 1: slot 0 is a placeholder), or -1 (no table).
            vslot[c]: index into ``vias`` (the station states, on the same graph), -1 until built (NEED_VIA).
        forever: per cell the step it is held from for good (NO_STEP: never); held: set of step * ncells +
            cell; swaps: set of (t * ncells + a) * ncells + b for a drone moving a -> b at t.
        hstar: with ip[P_HSTAR], the cost-to-go table (planner.search.cost_to_go): row c + ip[P_HOFF] for step
            index c (the index of ``bounds``), column the cell's index in the box (P_HX0.. origin, P_HBX..
            extents); outside the box and past its last row the closed-form bound alone.
        station_burn: with ip[P_HSTAR] and objective "fuel", per cell a lower bound of the burn to the nearest
            station (planner.search.cost_to_go.station_burn): a successor with less fuel than both its table value
            and this bound can reach neither the goal nor a station, so it is dropped.

    Returns:
        FOUND (argument: goal node id), EMPTY, EXHAUSTED, or NEED_* with its argument.
    """
    pool_f, heap_f, labels_f, best_f = pool.view(np.float64), heap.view(np.float64), labels.view(np.float64), \
        best.view(np.float64)
    if ints[_POOL] == 0:
        ints[_GEN] += 1
        ints[_POOL], ints[_HEAP], ints[_CLOSED], ints[_LABELS], ints[_BEST], ints[_EXPANSIONS] = 1, 1, 0, 0, 0, 0
        ints[_PENDING], ints[_PENDING_COL] = -1, 0
        pool[0, 0], pool[0, 1], pool[0, 2], pool[0, 3] = ip[P_START], ip[P_START_STEP], -1, -1
        pool_f[0, 4], pool_f[0, 5], pool_f[0, 6] = start_fuel, 0.0, 0.0
        heap_f[0, 0], heap_f[0, 1], heap[0, 2], heap[0, 3] = 0.0, 0.0, 0, 0
    # The loop itself runs in _expand, whose arrays are all arguments it never rebinds: an array variable that
    # a loop rebinds gets a reference count increment and decrement (atomic) at every merge of control flow,
    # which cost a third of a calm search. A node that needs another pair or table comes back here.
    cur_slot, cur_gslot, cur_vslot = -1, 0, 0
    land_all, burn_all, over = _NO_ROWS_INT, _NO_ROWS_FLOAT, _NO_ROWS_INT[0]
    patch_land, patch_burn = _NO_ROWS_INT, _NO_ROWS_FLOAT
    goal_state, gptr, gidx, gdata = goals[0]
    via_state = vias[0]
    while True:
        status, arg = _expand(ints, ip, refuel, capacity, pool, pool_f, heap, heap_f, closed, labels, labels_f, best,
                              best_f, cur_slot, land_all, burn_all, over, patch_land, patch_burn, pair_slot, station,
                              bounds, ready, tslot, cur_gslot, goal_state, gptr, gidx, gdata, vslot, cur_vslot,
                              via_state, forever, held, swaps, hstar, station_burn)
        if status == _SWITCH_PAIR:
            land_all, burn_all, over, patch_land, patch_burn = pairs[arg]
            cur_slot = arg
        elif status == _SWITCH_GOAL:
            goal_state, gptr, gidx, gdata = goals[arg]
            cur_gslot = arg
        elif status == _SWITCH_VIA:
            via_state = vias[arg]
            cur_vslot = arg
        else:
            return status, arg


@numba.njit(cache=True)
def run_untabled(ints: np.ndarray, ip: np.ndarray, refuel: float, capacity: float, start_fuel: float,
                 pool: np.ndarray, heap: np.ndarray, closed: np.ndarray, labels: np.ndarray, best: np.ndarray,
                 pairs: List, pair_slot: np.ndarray, station: np.ndarray, bounds: np.ndarray, ready: np.ndarray,
                 tslot: np.ndarray, vslot: np.ndarray, forever: np.ndarray, held: np.ndarray, swaps: np.ndarray,
                 hstar: np.ndarray, station_burn: np.ndarray) -> tuple[int, int]:
    """run() for a search without goal tables (``tslot`` and ``vslot`` all -1): the same, with one-placeholder
    tuples made here for the goal and station lists, since each typed list passed in from Python costs ~2 us to
    unbox (a calm search takes ~100 in all)."""
    placeholder = new_goal_state(1, 0)
    goals = ((placeholder, np.zeros(2, np.int32), np.zeros(0, np.int32), np.zeros(0)),)
    vias = (placeholder,)
    return run(ints, ip, refuel, capacity, start_fuel, pool, heap, closed, labels, best, pairs, pair_slot, station,
               bounds, ready, tslot, goals, vslot, vias, forever, held, swaps, hstar, station_burn)


@numba.njit(cache=True)
def _expand(ints: np.ndarray, ip: np.ndarray, refuel: float, capacity: float, pool: np.ndarray, pool_f: np.ndarray,
            heap: np.ndarray, heap_f: np.ndarray, closed: np.ndarray, labels: np.ndarray, labels_f: np.ndarray,
            best: np.ndarray, best_f: np.ndarray, cur_slot: int, land_all: np.ndarray, burn_all: np.ndarray,
            over: np.ndarray, patch_land: np.ndarray, patch_burn: np.ndarray, pair_slot: np.ndarray,
            station: np.ndarray, bounds: np.ndarray, ready: np.ndarray, tslot: np.ndarray, cur_gslot: int,
            goal_state: GoalState, gptr: np.ndarray, gidx: np.ndarray, gdata: np.ndarray, vslot: np.ndarray,
            cur_vslot: int, via_state: GoalState, forever: np.ndarray, held: np.ndarray, swaps: np.ndarray,
            hstar: np.ndarray, station_burn: np.ndarray) -> tuple[int, int]:
    """The search loop of run(), with the pair of slot ``cur_slot`` (its arrays), the goal state of slot
    ``cur_gslot`` and the station state of slot ``cur_vslot``; any status of run(), or a _SWITCH_* one with the
    slot the pending node needs."""
    goal, gx, gy, gz = ip[P_GOAL], ip[P_GX], ip[P_GY], ip[P_GZ]
    start_step, last_change, fold, limit = ip[P_START_STEP], ip[P_LAST_CHANGE], ip[P_FOLD], ip[P_LIMIT]
    timed, by_fuel, exact, fuel_aware = ip[P_TIMED] != 0, ip[P_BY_FUEL] != 0, ip[P_EXACT] != 0, ip[P_FUEL_AWARE] != 0
    budget, check_reach, base, has_res, ncells = (ip[P_BUDGET], ip[P_CHECK_REACH], ip[P_BASE], ip[P_HAS_RES] != 0,
                                                  ip[P_NCELLS])
    unweighted = ip[P_UNWEIGHTED] != 0
    hstar_on = ip[P_HSTAR] != 0
    hx0, hy0, hz0, hbx, hby, hbz = ip[P_HX0], ip[P_HY0], ip[P_HZ0], ip[P_HBX], ip[P_HBY], ip[P_HBZ]
    hrows, hoff = hstar.shape[0], ip[P_HOFF]
    ny, nz = ip[P_NY], ip[P_NZ]
    my, ky, mz, kz = ip[P_MY], ip[P_KY], ip[P_MZ], ip[P_KZ]  # n // ny == (n * my) >> ky (see divisor)
    gen = ints[_GEN]
    inf = np.inf
    buf = np.zeros(1)
    bits = buf.view(np.int64)
    goal_done, goal_dist = goal_state.settled, goal_state.dist
    cmask, bmask = closed.shape[0] - 1, best.shape[0] - 1
    dense = ip[P_DENSE] != 0  # then the closed table has a row per key (Python sized it)
    pool_cap, labels_cap = pool.shape[0], labels.shape[0]
    node = ints[_PENDING]
    col0 = ints[_PENDING_COL]
    ints[_PENDING] = -1
    while True:
        if node < 0:
            if ints[_HEAP] == 0:
                return EMPTY, 0
            if not dense and 2 * (ints[_CLOSED] + 1) > closed.shape[0]:
                return NEED_ROOM, ROOM_CLOSED
            if ints[_LABELS] == labels_cap:
                return NEED_ROOM, ROOM_LABELS
            node = heap_pop(heap, heap_f, ints[_HEAP])
            ints[_HEAP] -= 1
            idx, step = pool[node, 0], pool[node, 1]
            fuel, g1, g2 = pool_f[node, 4], pool_f[node, 5], pool_f[node, 6]
            key = (step if step < fold else fold) * ncells + idx
            i = key if dense else _state_slot(key, cmask)
            while closed[i, 0] == gen and closed[i, 1] != key:
                i = (i + 1) & cmask
            if closed[i, 0] != gen:
                closed[i, 0], closed[i, 1], closed[i, 2] = gen, key, -1
                ints[_CLOSED] += 1
            else:
                # The cost test matters only with the fuel-aware bound (it makes h depend on fuel, so a state
                # popped first may carry a larger g); with a fuel-independent h it always holds.
                dominated = False
                lab = closed[i, 2]
                while lab >= 0:
                    if (labels_f[lab, 0] >= fuel and (labels[lab, 3] <= step or not timed)
                            and (labels_f[lab, 1] < g1 or (labels_f[lab, 1] == g1 and labels_f[lab, 2] <= g2))):
                        dominated = True
                        break
                    lab = labels[lab, 4]
                if dominated:
                    node = -1
                    continue
            lab = ints[_LABELS]
            ints[_LABELS] += 1
            labels_f[lab, 0], labels_f[lab, 1], labels_f[lab, 2] = fuel, g1, g2
            labels[lab, 3], labels[lab, 4] = step, closed[i, 2]
            closed[i, 2] = lab
            ints[_EXPANSIONS] += 1
            if idx == goal:
                return FOUND, node
            if ints[_EXPANSIONS] > budget:
                return EXHAUSTED, 0
            col0 = 0
            if ints[_EXPANSIONS] == check_reach:
                ints[_PENDING], ints[_PENDING_COL] = node, 0
                return NEED_REACH, 0
        # expand node from action column col0 on
        idx, step = pool[node, 0], pool[node, 1]
        fuel, g1, g2 = pool_f[node, 4], pool_f[node, 5], pool_f[node, 6]
        if timed and step >= limit:
            node = -1
            continue
        if ints[_POOL] + 27 > pool_cap:
            ints[_PENDING], ints[_PENDING_COL] = node, col0
            return NEED_ROOM, ROOM_POOL
        if 10 * (ints[_BEST] + 27) > 7 * best.shape[0]:  # load factor 0.7 (records share cache lines)
            ints[_PENDING], ints[_PENDING_COL] = node, col0
            return NEED_ROOM, ROOM_BEST
        t = step if step < last_change else last_change
        slot = pair_slot[t]
        if slot < 0:
            ints[_PENDING], ints[_PENDING_COL] = node, col0
            return NEED_PAIR, t
        nstep = step + 1
        c = (nstep if nstep < last_change else last_change) - base
        if ready[c] == 0:
            ints[_PENDING], ints[_PENDING_COL] = node, col0
            return NEED_STEP, c
        if slot != cur_slot:
            ints[_PENDING], ints[_PENDING_COL] = node, col0
            return _SWITCH_PAIR, slot
        ts = tslot[c]
        tabled = ts >= 0
        gslot = ts if tabled else 0  # slot 0 is a placeholder, never read
        if gslot != cur_gslot:
            ints[_PENDING], ints[_PENDING_COL] = node, col0
            return _SWITCH_GOAL, gslot
        vs = vslot[c]
        if vs >= 0 and vs != cur_vslot:
            ints[_PENDING], ints[_PENDING_COL] = node, col0
            return _SWITCH_VIA, vs
        row = idx
        patched = over.size > 0 and over[idx] >= 0
        if patched:
            row = over[idx]
        wzc, wc, wxy, wz, inv_reach = bounds[c, 0], bounds[c, 1], bounds[c, 2], bounds[c, 3], bounds[c, 4]
        plain = wc <= wzc and wxy <= wzc and wz <= 2 * wzc  # then |dz| + cheb >= each other norm
        nfold = nstep if nstep < fold else fold
        depth = nstep - start_step
        hrow = hstar_on and c + hoff < hrows
        hr = c + hoff
        for col in range(col0, 27):
            lidx = patch_land[row, col] if patched else land_all[row, col]
            if lidx < 0:
                continue
            ht = 0.0
            if tabled:
                # settle()'s own fast path, inlined: most cells asked about are settled already.
                ht = goal_dist[lidx] if goal_done[lidx] else settle(goal_state, gptr, gidx, gdata, unweighted, lidx)
                if ht == inf:  # no relaxed path to the goal, so no real one
                    continue
            elif hrow:
                hrest = (lidx * mz) >> kz
                hxg = (hrest * my) >> ky
                hx, hy, hz = hxg - hx0, hrest - hxg * ny - hy0, lidx - hrest * nz - hz0
                if 0 <= hx < hbx and 0 <= hy < hby and 0 <= hz < hbz:
                    ht = hstar[hr, (hx * hby + hy) * hbz + hz]
                    if ht == inf:  # no legal actions lead to the goal from there (planner.search.cost_to_go)
                        continue
            if has_res:
                if nstep >= forever[lidx]:
                    continue
                key = nstep * ncells + lidx  # set_contains(held, key), written out (see below)
                j = hash_key(key, held.size - 1)
                while held[j] != FREE_SLOT and held[j] != key:
                    j = (j + 1) & (held.size - 1)
                if held[j] == key:
                    continue
                key = (step * ncells + lidx) * ncells + idx
                j = hash_key(key, swaps.size - 1)
                while swaps[j] != FREE_SLOT and swaps[j] != key:
                    j = (j + 1) & (swaps.size - 1)
                if swaps[j] == key:
                    continue
            cost = patch_burn[row, col] if patched else burn_all[row, col]
            nfuel = fuel - cost if exact else round_fuel(fuel - cost)
            if nfuel < 0:
                continue
            if station[lidx] != 0:
                nfuel = nfuel + refuel if exact else round_fuel(nfuel + refuel)
                if capacity < nfuel:
                    nfuel = capacity
            if by_fuel:
                n1 = g1 + cost if exact else round_fuel(g1 + cost)
                n2 = g2 + 1.0
            else:
                n1 = g1 + 1.0
                n2 = g2 + cost if exact else round_fuel(g2 + cost)
            if hrow and by_fuel and nfuel < ht and nfuel < station_burn[lidx]:
                continue  # it runs dry before the goal and before any station
            if fuel_aware and tabled and nfuel < ht:  # too little fuel to reach the goal without refuelling
                if vs < 0:
                    ints[_PENDING], ints[_PENDING_COL] = node, col
                    return NEED_VIA, c
                hv = settle(via_state, gptr, gidx, gdata, False, lidx)
                if hv == inf:
                    continue
                if hv > ht:
                    ht = hv
            bkey = nfold * ncells + lidx
            buf[0] = nfuel
            i = _fuel_slot(bkey, bits[0], bmask)
            while best[i, 0] == gen and not (best[i, 1] == bkey and best_f[i, 2] == nfuel):
                i = (i + 1) & bmask
            if best[i, 0] == gen:
                if (best_f[i, 3] < n1 or (best_f[i, 3] == n1 and best_f[i, 4] <= n2)) and (
                        best[i, 5] <= nstep or not timed):
                    continue
            else:
                best[i, 0], best[i, 1] = gen, bkey
                best_f[i, 2] = nfuel
                ints[_BEST] += 1
            best_f[i, 3], best_f[i, 4] = n1, n2
            best[i, 5] = nstep
            # A state an expanded label dominates now is dominated when popped too (labels are only added),
            # and dropped there without any effect; not pushing it keeps the pop order (push order decides
            # ties) and saves the heap traffic, which is what bounds this loop.
            dominated = False
            j = bkey if dense else _state_slot(bkey, cmask)
            while closed[j, 0] == gen:
                if closed[j, 1] == bkey:
                    lab = closed[j, 2]
                    while lab >= 0:
                        if (labels_f[lab, 0] >= nfuel and (labels[lab, 3] <= nstep or not timed)
                                and (labels_f[lab, 1] < n1 or (labels_f[lab, 1] == n1 and labels_f[lab, 2] <= n2))):
                            dominated = True
                            break
                        lab = labels[lab, 4]
                    break
                j = (j + 1) & cmask
            if dominated:
                continue
            # Closed-form bounds (planner.search.heuristic.Bounds.fuel_to_go / steps_to_go, see there for the proof).
            # Coordinates by division, not from coordinate arrays: three fewer cache misses per successor.
            rest = (lidx * mz) >> kz
            xg = (rest * my) >> ky
            adx = abs(xg - gx)
            ady = abs(rest - xg * ny - gy)
            adz = abs(lidx - rest * nz - gz)
            hxy = adx if adx > ady else ady
            c3 = hxy if hxy > adz else adz
            hf = wzc * (adz + c3)
            if not plain:
                hf = max(hf, wc * c3, wxy * hxy, wz * adz)
            hs = c3 * inv_reach
            if tabled or hrow:  # max of consistent bounds is consistent (planner.search.heuristic)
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
            new = ints[_POOL]
            ints[_POOL] += 1
            pool[new, 0], pool[new, 1], pool[new, 2], pool[new, 3] = lidx, nstep, node, col
            pool_f[new, 4], pool_f[new, 5], pool_f[new, 6] = nfuel, n1, n2
            # Ties on f go to the deeper node: on integer costs that cuts expansions many-fold.
            heap_push(heap, heap_f, ints[_HEAP], f1, f2, -depth, new)
            ints[_HEAP] += 1
        node = -1
