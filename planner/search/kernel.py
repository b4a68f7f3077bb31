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

from typing import NamedTuple

import numba
import numpy as np
from numba.typed import List

from planner.search.goal_search import settle
from planner.search.primitives import FREE_SLOT, NEG_ZERO_BITS, hash_key, heap_pop, heap_push, round_fuel

FOUND, EMPTY, EXHAUSTED, NEED_REACH, NEED_PAIR, NEED_STEP, NEED_VIA = range(7)
"""Statuses of :func:`run`; the NEED_* ones come with an argument (pair: step t; step/via: step index c)."""

# counters of KState.ints
_POOL, _HEAP, _CLOSED, _LABELS, _BEST, _EXPANSIONS, _PENDING, _PENDING_COL = range(8)

# ip (integer parameters) of run()
(P_GOAL, P_GX, P_GY, P_GZ, P_START_STEP, P_LAST_CHANGE, P_FOLD, P_LIMIT, P_TIMED, P_BY_FUEL, P_EXACT,
 P_FUEL_AWARE, P_BUDGET, P_CHECK_REACH, P_BASE, P_HAS_RES, P_NCELLS, P_UNWEIGHTED, P_HSTAR, P_HX0, P_HY0, P_HZ0,
 P_HBX, P_HBY, P_HBZ, P_HOFF) = range(26)
P_COUNT = 26

class KState(NamedTuple):
    """A search in progress: node pool, heap, closed labels and best costs (all grown inside the kernel).

    Each table is an int64 record array with a float64 view of the same memory (``*_f``), one record per
    row, so that a lookup touches one cache line instead of one per field (the search is memory bound).
    """

    ints: np.ndarray
    """int64[8]: pool, heap, closed, label and best counts, expansions, pending node and column."""
    pool: np.ndarray
    """Nodes (cap, 8): cell, step, parent, action column; fuel, g1, g2 in the float view (columns 4-6)."""
    pool_f: np.ndarray
    heap: np.ndarray
    """Binary heap (cap, 4): f1, f2 (float view), -depth, node id (= heapq's push counter)."""
    heap_f: np.ndarray
    closed: np.ndarray
    """Open addressing (cap, 2): key min(step, fold) * ncells + cell (_FREE where empty), first label."""
    labels: np.ndarray
    """Dominance labels (cap, 8): fuel, g1, g2 (float view, columns 0-2), step, next label of the key."""
    labels_f: np.ndarray
    best: np.ndarray
    """Open addressing (cap, 5): key min(step, fold) * ncells + cell (_FREE where empty), fuel (the key's
    second part), n1, n2 (float view, columns 1-3), step."""
    best_f: np.ndarray


_POOL_W, _HEAP_W, _CLOSED_W, _LABEL_W, _BEST_W = 8, 4, 2, 8, 5
_NO_ROWS_INT = np.zeros((1, 27), dtype=np.int64)
_NO_ROWS_FLOAT = np.zeros((1, 27), dtype=np.float64)
"""Initial values of the kernel's current-pair arrays (replaced before any read)."""


def new_state(start_idx: int, start_fuel: float, start_step: int, capacity: int = 256) -> KState:
    """A search state holding the start node (id 0) in the heap, with key (0, 0, 0, 0)."""
    cap = max(16, capacity)
    ints = np.zeros(8, dtype=np.int64)
    ints[_POOL], ints[_HEAP], ints[_PENDING] = 1, 1, -1
    pool = np.zeros((cap, _POOL_W), np.int64)
    heap = np.zeros((cap, _HEAP_W), np.int64)
    labels = np.zeros((cap, _LABEL_W), np.int64)
    best = np.zeros((2 * cap, _BEST_W), np.int64)
    best[:, 0] = FREE_SLOT
    closed = np.zeros((2 * cap, _CLOSED_W), np.int64)
    closed[:, 0] = FREE_SLOT
    state = KState(ints, pool, pool.view(np.float64), heap, heap.view(np.float64), closed, labels,
                   labels.view(np.float64), best, best.view(np.float64))
    pool[0, 0], pool[0, 1], pool[0, 2], pool[0, 3] = start_idx, start_step, -1, -1
    state.pool_f[0, 4] = start_fuel
    return state


# --- growth -----------------------------------------------------------------------------------------------

@numba.njit(cache=True)
def _grown(a: np.ndarray, rows: int) -> np.ndarray:
    out = np.zeros((rows, a.shape[1]), np.int64)
    out[:a.shape[0]] = a
    return out


@numba.njit(cache=True)
def _with_pool(s: KState) -> KState:
    pool, heap = _grown(s.pool, 2 * s.pool.shape[0]), _grown(s.heap, 2 * s.heap.shape[0])
    return KState(s.ints, pool, pool.view(np.float64), heap, heap.view(np.float64), s.closed, s.labels,
                  s.labels_f, s.best, s.best_f)


@numba.njit(cache=True)
def _with_labels(s: KState) -> KState:
    labels = _grown(s.labels, 2 * s.labels.shape[0])
    return KState(s.ints, s.pool, s.pool_f, s.heap, s.heap_f, s.closed, labels, labels.view(np.float64),
                  s.best, s.best_f)


@numba.njit(cache=True)
def _with_closed(s: KState, ncells: int) -> KState:
    size = 2 * s.closed.shape[0]
    mask = size - 1
    closed = np.zeros((size, _CLOSED_W), np.int64)
    closed[:, 0] = FREE_SLOT
    for i in range(s.closed.shape[0]):
        key = s.closed[i, 0]
        if key != FREE_SLOT:
            k = _state_slot(key, ncells, mask)
            while closed[k, 0] != FREE_SLOT:
                k = (k + 1) & mask
            closed[k, 0], closed[k, 1] = key, s.closed[i, 1]
    return KState(s.ints, s.pool, s.pool_f, s.heap, s.heap_f, closed, s.labels, s.labels_f, s.best, s.best_f)


@numba.njit(cache=True, inline="always")
def _state_slot(key: int, ncells: int, mask: int) -> int:
    """Home slot of a (folded step, cell) key in the closed and best tables (entries of one key with other
    fuels probe on from there). A scrambling hash: slots that keep the cell order (for cache locality) made
    linear probing cluster into runs of thousands (measured: 20x slower)."""
    return hash_key(key, mask)


@numba.njit(cache=True, inline="always")
def _fuel_slot(key: int, fuel_bits: int, mask: int) -> int:
    """Home slot of a (key, fuel) entry of the best table; -0.0 hashes as 0.0 (the same dict key in Python)."""
    bits = 0 if fuel_bits == NEG_ZERO_BITS else fuel_bits
    return hash_key(key * 1_000_003 + (bits ^ (bits >> 40)), mask)


@numba.njit(cache=True)
def _with_best(s: KState, ncells: int) -> KState:
    size = 2 * s.best.shape[0]
    mask = size - 1
    best = np.zeros((size, _BEST_W), np.int64)
    best[:, 0] = FREE_SLOT
    for i in range(s.best.shape[0]):
        key = s.best[i, 0]
        if key != FREE_SLOT:
            k = _fuel_slot(key, s.best[i, 1], mask)
            while best[k, 0] != FREE_SLOT:
                k = (k + 1) & mask
            for j in range(_BEST_W):
                best[k, j] = s.best[i, j]
    return KState(s.ints, s.pool, s.pool_f, s.heap, s.heap_f, s.closed, s.labels, s.labels_f, best,
                  best.view(np.float64))


# --- the search -------------------------------------------------------------------------------------------

@numba.njit(cache=True)
def run(s: KState, ip: np.ndarray, fp: np.ndarray,
        lands: List, burns: List, overs: List, patch_lands: List, patch_burns: List,
        pair_slot: np.ndarray, station: np.ndarray, coords: np.ndarray,
        bounds: np.ndarray, ready: np.ndarray, tslot: np.ndarray, goals: List,
        gptrs: List, gidxs: List, gdatas: List, vslot: np.ndarray, vias: List,
        forever: np.ndarray, held: np.ndarray, swaps: np.ndarray, hstar: np.ndarray, station_burn: np.ndarray
        ) -> tuple[int, int, KState]:
    """Run (or resume) the search; returns (status, argument, state).

    Args:
        s: the state (from new_state or the previous call).
        ip: int64[P_COUNT] parameters (P_* indices); fp: float64[2] (refuel, capacity).
        lands, burns, overs, patch_lands, patch_burns: per pair slot, its kernel view (see
            planner.search.tables.KernelPair).
        pair_slot: per step t <= last change, the slot of the pair of (phase t, phase t+1) or -1 (NEED_PAIR).
        station: uint8 per cell. coords: int64 [Y, Z] (the grid's last two sizes; flat index (x * Y + y) * Z + z).
        bounds: float64 (nb, 5) per step index c = min(t + 1, last change) - base: the closed-form weights
            (zcheb, cheb, cheb_xy, z, 1 / step reach); ready[c] = 0 until bounds and table are known
            (NEED_STEP). tslot[c]: index into ``goals`` (paused reverse Dijkstras, planner.search.goal_search) and
            their graphs ``gptrs``/``gidxs``/``gdatas`` (>= 1: slot 0 is a placeholder), or -1 (no table).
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
    ints = s.ints
    goal, gx, gy, gz = ip[P_GOAL], ip[P_GX], ip[P_GY], ip[P_GZ]
    start_step, last_change, fold, limit = ip[P_START_STEP], ip[P_LAST_CHANGE], ip[P_FOLD], ip[P_LIMIT]
    timed, by_fuel, exact, fuel_aware = ip[P_TIMED] != 0, ip[P_BY_FUEL] != 0, ip[P_EXACT] != 0, ip[P_FUEL_AWARE] != 0
    budget, check_reach, base, has_res, ncells = (ip[P_BUDGET], ip[P_CHECK_REACH], ip[P_BASE], ip[P_HAS_RES] != 0,
                                                  ip[P_NCELLS])
    unweighted = ip[P_UNWEIGHTED] != 0
    hstar_on = ip[P_HSTAR] != 0
    hx0, hy0, hz0, hbx, hby, hbz = ip[P_HX0], ip[P_HY0], ip[P_HZ0], ip[P_HBX], ip[P_HBY], ip[P_HBZ]
    hrows, hoff = hstar.shape[0], ip[P_HOFF]
    refuel, capacity = fp[0], fp[1]
    ny, nz = coords[0], coords[1]
    inf = np.inf
    buf = np.zeros(1)
    bits = buf.view(np.int64)

    # The tables as locals, re-read only after a growth: a read of a KState field may cost an incref and a
    # decref of the array (numba's reference counts are atomic).
    pool, pool_f, heap, heap_f = s.pool, s.pool_f, s.heap, s.heap_f
    closed, labels, labels_f, best, best_f = s.closed, s.labels, s.labels_f, s.best, s.best_f
    cur_slot, cur_gslot, cur_vslot = -1, 0, 0
    land_all, burn_all, over = _NO_ROWS_INT, _NO_ROWS_FLOAT, _NO_ROWS_INT[0]
    patch_land, patch_burn = _NO_ROWS_INT, _NO_ROWS_FLOAT
    goal_state, gptr, gidx, gdata = goals[0], gptrs[0], gidxs[0], gdatas[0]
    goal_done, goal_dist = goal_state.settled, goal_state.dist
    via_state = vias[0]
    node = ints[_PENDING]
    col0 = ints[_PENDING_COL]
    ints[_PENDING] = -1
    while True:
        if node < 0:
            if ints[_HEAP] == 0:
                return EMPTY, 0, s
            node = heap_pop(heap, heap_f, ints[_HEAP])
            ints[_HEAP] -= 1
            idx, step = pool[node, 0], pool[node, 1]
            fuel, g1, g2 = pool_f[node, 4], pool_f[node, 5], pool_f[node, 6]
            key = (step if step < fold else fold) * ncells + idx
            mask = closed.shape[0] - 1
            i = _state_slot(key, ncells, mask)
            while closed[i, 0] != FREE_SLOT and closed[i, 0] != key:
                i = (i + 1) & mask
            if closed[i, 0] == FREE_SLOT:
                if 2 * (ints[_CLOSED] + 1) > closed.shape[0]:
                    s = _with_closed(s, ncells)
                    closed = s.closed
                    mask = closed.shape[0] - 1
                    i = _state_slot(key, ncells, mask)
                    while closed[i, 0] != FREE_SLOT:
                        i = (i + 1) & mask
                closed[i, 0] = key
                closed[i, 1] = -1
                ints[_CLOSED] += 1
            else:
                # The cost test matters only with the fuel-aware bound (it makes h depend on fuel, so a state
                # popped first may carry a larger g); with a fuel-independent h it always holds.
                dominated = False
                lab = closed[i, 1]
                while lab >= 0:
                    if (labels_f[lab, 0] >= fuel and (labels[lab, 3] <= step or not timed)
                            and (labels_f[lab, 1] < g1 or (labels_f[lab, 1] == g1 and labels_f[lab, 2] <= g2))):
                        dominated = True
                        break
                    lab = labels[lab, 4]
                if dominated:
                    node = -1
                    continue
            if ints[_LABELS] == labels.shape[0]:
                s = _with_labels(s)
                labels, labels_f = s.labels, s.labels_f
            lab = ints[_LABELS]
            ints[_LABELS] += 1
            labels_f[lab, 0], labels_f[lab, 1], labels_f[lab, 2] = fuel, g1, g2
            labels[lab, 3], labels[lab, 4] = step, closed[i, 1]
            closed[i, 1] = lab
            ints[_EXPANSIONS] += 1
            if idx == goal:
                return FOUND, node, s
            if ints[_EXPANSIONS] > budget:
                return EXHAUSTED, 0, s
            col0 = 0
            if ints[_EXPANSIONS] == check_reach:
                ints[_PENDING], ints[_PENDING_COL] = node, 0
                return NEED_REACH, 0, s
        # expand node from action column col0 on
        idx, step = pool[node, 0], pool[node, 1]
        fuel, g1, g2 = pool_f[node, 4], pool_f[node, 5], pool_f[node, 6]
        if timed and step >= limit:
            node = -1
            continue
        t = step if step < last_change else last_change
        slot = pair_slot[t]
        if slot < 0:
            ints[_PENDING], ints[_PENDING_COL] = node, col0
            return NEED_PAIR, t, s
        nstep = step + 1
        c = (nstep if nstep < last_change else last_change) - base
        if ready[c] == 0:
            ints[_PENDING], ints[_PENDING_COL] = node, col0
            return NEED_STEP, c, s
        # Typed-list items are re-read only when the slot changes: each read increfs (atomically) every
        # array of the item.
        if slot != cur_slot:
            land_all, burn_all, over = lands[slot], burns[slot], overs[slot]
            patch_land, patch_burn = patch_lands[slot], patch_burns[slot]
            cur_slot = slot
        row = idx
        patched = over.size > 0 and over[idx] >= 0
        if patched:
            row = over[idx]
        wzc, wc, wxy, wz, inv_reach = bounds[c, 0], bounds[c, 1], bounds[c, 2], bounds[c, 3], bounds[c, 4]
        plain = wc <= wzc and wxy <= wzc and wz <= 2 * wzc  # then |dz| + cheb >= each other norm
        ts = tslot[c]
        tabled = ts >= 0
        gslot = ts if tabled else 0  # slot 0 is a placeholder, never read
        if gslot != cur_gslot:
            goal_state, gptr, gidx, gdata = goals[gslot], gptrs[gslot], gidxs[gslot], gdatas[gslot]
            goal_done, goal_dist = goal_state.settled, goal_state.dist
            cur_gslot = gslot
        vs = vslot[c]
        if vs >= 0 and vs != cur_vslot:
            via_state = vias[vs]
            cur_vslot = vs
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
                hrest = lidx // nz
                hx, hy, hz = hrest // ny - hx0, hrest - (hrest // ny) * ny - hy0, lidx - hrest * nz - hz0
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
                    return NEED_VIA, c, s
                hv = settle(via_state, gptr, gidx, gdata, False, lidx)
                if hv == inf:
                    continue
                if hv > ht:
                    ht = hv
            bkey = nfold * ncells + lidx
            mask = best.shape[0] - 1
            buf[0] = nfuel
            i = _fuel_slot(bkey, bits[0], mask)
            while best[i, 0] != FREE_SLOT and not (best[i, 0] == bkey and best_f[i, 1] == nfuel):
                i = (i + 1) & mask
            if best[i, 0] != FREE_SLOT:
                if (best_f[i, 2] < n1 or (best_f[i, 2] == n1 and best_f[i, 3] <= n2)) and (
                        best[i, 4] <= nstep or not timed):
                    continue
            else:
                if 10 * (ints[_BEST] + 1) > 7 * best.shape[0]:  # load factor 0.7 (records share cache lines)
                    s = _with_best(s, ncells)
                    best, best_f = s.best, s.best_f
                    mask = best.shape[0] - 1
                    i = _fuel_slot(bkey, bits[0], mask)
                    while best[i, 0] != FREE_SLOT:
                        i = (i + 1) & mask
                best[i, 0] = bkey
                best_f[i, 1] = nfuel
                ints[_BEST] += 1
            best_f[i, 2], best_f[i, 3] = n1, n2
            best[i, 4] = nstep
            # A state an expanded label dominates now is dominated when popped too (labels are only added),
            # and dropped there without any effect; not pushing it keeps the pop order (push order decides
            # ties) and saves the heap traffic, which is what bounds this loop.
            # (Written out, not a function: passing arrays to a function, even an inlined one, may incref
            # and decref each of them, per successor.)
            dominated = False
            cmask = closed.shape[0] - 1
            j = _state_slot(bkey, ncells, cmask)
            while closed[j, 0] != FREE_SLOT:
                if closed[j, 0] == bkey:
                    lab = closed[j, 1]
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
            rest = lidx // nz
            adx = abs(rest // ny - gx)
            ady = abs(rest - (rest // ny) * ny - gy)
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
            if ints[_POOL] == pool.shape[0]:
                s = _with_pool(s)
                pool, pool_f, heap, heap_f = s.pool, s.pool_f, s.heap, s.heap_f
            new = ints[_POOL]
            ints[_POOL] += 1
            pool[new, 0], pool[new, 1], pool[new, 2], pool[new, 3] = lidx, nstep, node, col
            pool_f[new, 4], pool_f[new, 5], pool_f[new, 6] = nfuel, n1, n2
            # Ties on f go to the deeper node: on integer costs that cuts expansions many-fold.
            heap_push(heap, heap_f, ints[_HEAP], f1, f2, -depth, new)
            ints[_HEAP] += 1
        node = -1
