"""Building blocks of the search kernel (planner.search.kernel): CPython's fuel rounding, the heap order and
binary heap, open-addressing integer sets, and the typed-list helpers Python uses to feed the kernel."""

from __future__ import annotations

import numba
import numpy as np
from numba import types
from numba.typed import List

from planner.search.goal_search import GoalState
from planner.world.cost import FUEL_DIGITS

NO_STEP = np.iinfo(np.int64).max
"""``forever`` entry of a cell that is never held for good."""

FREE_SLOT = -1
"""Empty slot of an open-addressing table (keys are >= 0)."""
_GONE = -2
"""Deleted slot (a tombstone: probing goes on past it)."""
_MIX1 = -4658895280553007687
"""0xBF58476D1CE4E5B9 as int64."""
_MIX2 = -7723592293110705685
"""0x94D049BB133111EB as int64."""
NEG_ZERO_BITS = -9223372036854775808
"""The bits of -0.0 as int64."""

_POW10 = 10.0 ** FUEL_DIGITS
_SPLIT = 134217729.0  # 2^27 + 1, Veltkamp's splitter for Dekker's exact product
_POW10_HI = _SPLIT * _POW10 - (_SPLIT * _POW10 - _POW10)
_POW10_LO = _POW10 - _POW10_HI


# --- scalar helpers ---------------------------------------------------------------------------------------

@numba.njit(cache=True, inline="always")
def round_fuel(x: float) -> float:
    """``round(x, FUEL_DIGITS)`` exactly as CPython computes it (correctly rounded, ties to even).

    CPython rounds the exact binary value of x to FUEL_DIGITS decimals and converts back. Here x * 10^9 is
    taken exactly as p + e (Dekker's product), rounded to the integer r (ties to even on the exact value),
    and r / 10^9 is the correctly rounded quotient of two exact doubles, the same double CPython returns.
    Valid while |x| * 10^9 < 2^52 (fuel below 4.5e6).
    """
    if not np.isfinite(x):
        return x
    p = x * _POW10
    c = _SPLIT * x
    hi = c - (c - x)
    lo = x - hi
    e = ((hi * _POW10_HI - p) + hi * _POW10_LO + lo * _POW10_HI) + lo * _POW10_LO
    r = np.rint(p)
    a = p - r  # exact: |a| <= 0.5 and both are close
    if a == 0.5 and e > 0.0:
        r += 1.0
    elif a == -0.5 and e < 0.0:
        r -= 1.0
    return float(r / _POW10)


@numba.njit(cache=True, inline="always")
def hash_key(key: int, mask: int) -> int:
    # splitmix64's finalizer (int64 products wrap; the arithmetic shifts are fine for a hash): every key bit
    # reaches the low bits, which linear probing uses.
    h = key ^ (key >> 31)
    h *= _MIX1
    h ^= h >> 29
    h *= _MIX2
    h ^= h >> 32
    return h & mask


@numba.njit(cache=True, inline="always")
def _before(f1a: float, f2a: float, nda: int, ida: int, f1b: float, f2b: float, ndb: int, idb: int) -> bool:
    """Heap order: (f1, f2, -depth, counter) lexicographically, as Python compares the tuples."""
    if f1a != f1b:
        return f1a < f1b
    if f2a != f2b:
        return f2a < f2b
    if nda != ndb:
        return nda < ndb
    return ida < idb


@numba.njit(cache=True, inline="always")
def heap_push(hi: np.ndarray, hf: np.ndarray, n: int, f1: float, f2: float, nd: int, node: int) -> None:
    """Push into a binary heap of n entries (int64 records ``hi`` with float view ``hf``, room for n + 1).

    Any correct heap pops the same sequence, since the keys are distinct (the counter). A 4-ary heap
    measured the same (the pops are bound by cache misses either way).
    """
    i = n
    while i > 0:
        up = (i - 1) >> 1
        if not _before(f1, f2, nd, node, hf[up, 0], hf[up, 1], hi[up, 2], hi[up, 3]):
            break
        hi[i, 0], hi[i, 1], hi[i, 2], hi[i, 3] = hi[up, 0], hi[up, 1], hi[up, 2], hi[up, 3]
        i = up
    hf[i, 0], hf[i, 1] = f1, f2
    hi[i, 2], hi[i, 3] = nd, node


@numba.njit(cache=True, inline="always")
def heap_pop(hi: np.ndarray, hf: np.ndarray, n: int) -> int:
    """Pop the least of n > 0 entries; returns its node id (the heap then holds n - 1)."""
    top = hi[0, 3]
    last = n - 1
    if last > 0:
        f1, f2, nd, node = hf[last, 0], hf[last, 1], hi[last, 2], hi[last, 3]
        i = 0
        while True:
            child = 2 * i + 1
            if child >= last:
                break
            if child + 1 < last and _before(hf[child + 1, 0], hf[child + 1, 1], hi[child + 1, 2], hi[child + 1, 3],
                                            hf[child, 0], hf[child, 1], hi[child, 2], hi[child, 3]):
                child += 1
            if not _before(hf[child, 0], hf[child, 1], hi[child, 2], hi[child, 3], f1, f2, nd, node):
                break
            hi[i, 0], hi[i, 1], hi[i, 2], hi[i, 3] = hi[child, 0], hi[child, 1], hi[child, 2], hi[child, 3]
            i = child
        hf[i, 0], hf[i, 1] = f1, f2
        hi[i, 2], hi[i, 3] = nd, node
    return int(top)


# --- integer key sets (reservations) ----------------------------------------------------------------------

@numba.njit(cache=True, inline="always")
def set_contains(table: np.ndarray, key: int) -> bool:
    """Whether ``key`` (>= 0) is in the open-addressing set ``table`` (size a power of two)."""
    mask = table.size - 1
    i = hash_key(key, mask)
    while True:
        k = table[i]
        if k == key:
            return True
        if k == FREE_SLOT:
            return False
        i = (i + 1) & mask


@numba.njit(cache=True)
def set_update(table: np.ndarray, used: np.ndarray, added: np.ndarray, removed: np.ndarray) -> np.ndarray:
    """Remove then add keys in an open-addressing set; returns it (rebuilt when slots run short).

    ``used`` (int64[1]) counts occupied slots, tombstones included, so probing always finds a free slot.
    """
    mask = table.size - 1
    for j in range(removed.size):
        key = removed[j]
        i = hash_key(key, mask)
        while table[i] != FREE_SLOT:
            if table[i] == key:
                table[i] = _GONE
                break
            i = (i + 1) & mask
    if 2 * (used[0] + added.size) + 2 > table.size:
        live = 0
        for i in range(table.size):
            if table[i] >= 0:
                live += 1
        size = 16
        while size < 4 * (live + added.size) + 2:
            size *= 2
        fresh = np.full(size, FREE_SLOT, np.int64)
        mask = size - 1
        for i in range(table.size):
            key = table[i]
            if key >= 0:
                k = hash_key(key, mask)
                while fresh[k] != FREE_SLOT:
                    k = (k + 1) & mask
                fresh[k] = key
        table = fresh
        used[0] = live
    for j in range(added.size):
        key = added[j]
        i = hash_key(key, mask)
        spot = -1
        while table[i] != FREE_SLOT:
            if table[i] == key:
                spot = -2
                break
            if table[i] == _GONE and spot == -1:
                spot = i
            i = (i + 1) & mask
        if spot == -2:
            continue
        if spot == -1:
            spot = i
            used[0] += 1
        table[spot] = key
    return table


# --- typed lists (built by cached njit helpers: the typed-list methods compile once, then load) --------------

@numba.njit(cache=True)
def new_list_2d_int() -> List:
    return List.empty_list(types.int64[:, ::1])


@numba.njit(cache=True)
def new_list_2d_float() -> List:
    return List.empty_list(types.float64[:, ::1])


@numba.njit(cache=True)
def new_list_1d_int() -> List:
    return List.empty_list(types.int64[::1])


@numba.njit(cache=True)
def new_list_1d_float() -> List:
    return List.empty_list(types.float64[::1])


_PAIR_TYPE = types.Tuple((types.int64[:, ::1], types.float64[:, ::1], types.int64[::1],  # type: ignore[no-untyped-call]
                          types.int64[:, ::1], types.float64[:, ::1]))


@numba.njit(cache=True)
def new_pair_list() -> List:
    """A typed list of pair views (planner.search.tables.KernelPair), one item per pair slot."""
    return List.empty_list(_PAIR_TYPE)


@numba.njit(cache=True)
def append_pair(pairs: List, lands: List, burns: List, overs: List, patch_lands: List, patch_burns: List,
                land: np.ndarray, burn: np.ndarray, over: np.ndarray, patch_land: np.ndarray,
                patch_burn: np.ndarray) -> int:
    """Append one pair's kernel view to the per-world lists (as one item of ``pairs``, which the search reads,
    and one item of each of the others, which the cost-to-go reads); returns its slot."""
    pairs.append((land, burn, over, patch_land, patch_burn))
    lands.append(land)
    burns.append(burn)
    overs.append(over)
    patch_lands.append(patch_land)
    patch_burns.append(patch_burn)
    return len(lands) - 1


@numba.njit(cache=True)
def new_goal_list(placeholder: GoalState, indptr: np.ndarray, indices: np.ndarray, data: np.ndarray) -> List:
    """A typed list of (goal state, its graph's indptr, indices, data) holding one placeholder at slot 0."""
    goals = List()
    goals.append((placeholder, indptr, indices, data))
    return goals


@numba.njit(cache=True)
def append_goal(goals: List, state: GoalState, indptr: np.ndarray, indices: np.ndarray, data: np.ndarray) -> int:
    """Append a goal state and its graph; returns the slot."""
    goals.append((state, indptr, indices, data))
    return len(goals) - 1


@numba.njit(cache=True)
def new_state_list(placeholder: GoalState) -> List:
    """A typed list of goal states holding ``placeholder`` at slot 0."""
    states = List()
    states.append(placeholder)
    return states


@numba.njit(cache=True)
def append_state(states: List, state: GoalState) -> int:
    states.append(state)
    return len(states) - 1
