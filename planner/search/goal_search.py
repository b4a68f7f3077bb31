"""Resumable reverse Dijkstra (goal tables on demand) as numba kernels, callable from other njit code.

Silver's Reverse Resumable A* (Cooperative Pathfinding, AIIDE 2005) with a zero heuristic: a Dijkstra from
the goal over the transposed relaxed graph (planner.search.heuristic.relaxed_graph: row = landing cell, columns =
the origins that land there), paused as soon as the cell the A* asks about is settled and resumed at the
next question. The A* reaches a small part of the grid, so it pays for that part only, and every value it
gets equals the full table's (a settled distance is final, whatever is asked later).

The state is a NamedTuple of plain arrays, so it crosses into and out of njit functions unchanged:

    state = new_state(count, goal)                     # or new_multi_state(count, sources, offsets)
    h = settle(state, indptr, indices, data, False, cell)  # inf: the goal cannot be reached from cell

In a hot loop read the settled cells straight from the arrays (hoist them out of the loop) and call settle
only for the others: passing the tuple into a compiled call costs ~65 ns, the array read ~2 ns.

    h = dist[cell] if settled[cell] else settle(state, indptr, indices, data, False, cell)

The heap is an indexed binary heap with decrease-key (``pos`` maps a cell to its heap slot), so it holds
each cell at most once and never has to grow: all arrays are sized by the cell count when created.
Weights must be >= 0 (the relaxed graph's are > 0). Each settled value is the same floating-point sum as
scipy's (the minimum over settled predecessors of dist + weight); on dyadic weights such as the relaxed
graph's burns the tables are bit-identical to scipy.sparse.csgraph.dijkstra (tests/planner/test_goal_search.py).

Caching: numba's on-disk cache of an njit function that calls these is not invalidated when this file changes
(numba issue #1833), so planner.search.jit_cache.ensure_fresh, called before the first kernel call, drops the
kernel's cache when any of its sources changed.
"""

from __future__ import annotations

from typing import NamedTuple

import numba
import numpy as np

NOT_QUEUED = -1
"""``pos`` of a cell that is not in the heap (never reached, or settled already)."""


class GoalState(NamedTuple):
    """A paused Dijkstra from one source (or several, with offsets); every array is mutated in place."""

    dist: np.ndarray
    """float64[n]: final distance where ``settled``, else the best found so far (inf: not reached yet)."""
    settled: np.ndarray
    """uint8[n]: 1 once the cell's distance is final."""
    pos: np.ndarray
    """int64[n]: heap slot of a queued cell, NOT_QUEUED otherwise."""
    heap_node: np.ndarray
    """int64[n]: the heap's cells, a binary min-heap on ``heap_key``."""
    heap_key: np.ndarray
    """float64[n]: the heap's keys, beside the cells so that sifting reads one array per side."""
    counters: np.ndarray
    """int64[2]: [heap size, cells settled so far]."""


# The helpers take the arrays one by one, not the GoalState: passing a tuple of arrays into a compiled call
# costs ~65 ns (reference counts of every member), passing plain arrays next to nothing (measured).

@numba.njit(cache=True)
def _sift_up(heap_node: np.ndarray, heap_key: np.ndarray, pos: np.ndarray, slot: int, node: int,
             key: float) -> None:
    """Put ``node`` with ``key`` into the free ``slot``, moving it up to its place."""
    while slot > 0:
        parent = (slot - 1) >> 1
        if heap_key[parent] <= key:
            break
        heap_node[slot] = heap_node[parent]
        heap_key[slot] = heap_key[parent]
        pos[heap_node[slot]] = slot
        slot = parent
    heap_node[slot] = node
    heap_key[slot] = key
    pos[node] = slot


@numba.njit(cache=True)
def _sift_down(heap_node: np.ndarray, heap_key: np.ndarray, pos: np.ndarray, size: int, slot: int, node: int,
               key: float) -> None:
    """Put ``node`` with ``key`` into the free ``slot`` of a heap of ``size``, moving it down to its place."""
    while True:
        child = 2 * slot + 1
        if child >= size:
            break
        if child + 1 < size and heap_key[child + 1] < heap_key[child]:
            child += 1
        if heap_key[child] >= key:
            break
        heap_node[slot] = heap_node[child]
        heap_key[slot] = heap_key[child]
        pos[heap_node[slot]] = slot
        slot = child
    heap_node[slot] = node
    heap_key[slot] = key
    pos[node] = slot


@numba.njit(cache=True)
def _lower(dist: np.ndarray, pos: np.ndarray, heap_node: np.ndarray, heap_key: np.ndarray, size: int, node: int,
           key: float) -> int:
    """Queue ``node`` at ``key``, or lower its key (the caller checked that it is smaller); the new heap size."""
    dist[node] = key
    slot = pos[node]
    if slot == NOT_QUEUED:
        slot = size
        size += 1
    _sift_up(heap_node, heap_key, pos, slot, node, key)
    return size


@numba.njit(cache=True)
def _pop(pos: np.ndarray, heap_node: np.ndarray, heap_key: np.ndarray, size: int) -> int:
    """Remove the queued cell with the smallest key from a heap of ``size`` > 0 (now size - 1); that cell."""
    top = int(heap_node[0])
    pos[top] = NOT_QUEUED
    last = size - 1
    if last > 0:
        _sift_down(heap_node, heap_key, pos, last, 0, heap_node[last], heap_key[last])
    return top


@numba.njit(cache=True)
def new_multi_state(count: int, sources: np.ndarray, offsets: np.ndarray) -> GoalState:
    """A Dijkstra state seeded with several sources, each at its own starting distance.

    This is the super-source construction without the extra node: the super-source's edge to a source
    weighs its offset, so fl(0 + offset) = offset and the distances are those of the augmented graph.

    Args:
        count: the number of nodes (cells).
        sources: node indices (a repeated node keeps its smallest offset).
        offsets: float64 starting distance of each source.

    Returns:
        The state, nothing settled yet.
    """
    state = GoalState(np.full(count, np.inf), np.zeros(count, np.uint8), np.full(count, NOT_QUEUED, np.int64),
                      np.zeros(count, np.int64), np.zeros(count, np.float64), np.zeros(2, np.int64))
    size = 0
    for i in range(len(sources)):
        node = sources[i]
        if node < 0 or node >= count:
            raise IndexError("source outside the graph")
        if offsets[i] < state.dist[node]:
            size = _lower(state.dist, state.pos, state.heap_node, state.heap_key, size, node, offsets[i])
    state.counters[0] = size
    return state


@numba.njit(cache=True)
def new_state(count: int, source: int) -> GoalState:
    """A Dijkstra state from one source (the goal) at distance 0.

    Args:
        count: the number of nodes (cells).
        source: the source node (flat cell index of the goal).

    Returns:
        The state, nothing settled yet.
    """
    return new_multi_state(count, np.array([source], np.int64), np.zeros(1, np.float64))


@numba.njit(cache=True)
def _advance(state: GoalState, indptr: np.ndarray, indices: np.ndarray, data: np.ndarray, unweighted: bool,
             cell: int) -> float:
    """Settle nodes until ``cell`` is settled (its distance) or the heap is empty (inf); cell -1: never stop."""
    dist, settled, pos, heap_node, heap_key = state.dist, state.settled, state.pos, state.heap_node, state.heap_key
    size, done = state.counters[0], state.counters[1]
    answer = np.inf
    while size > 0:
        node = _pop(pos, heap_node, heap_key, size)
        size -= 1
        settled[node] = 1
        done += 1
        base = dist[node]
        # Relax before answering, so that a paused state never holds a settled node with unrelaxed edges.
        for k in range(indptr[node], indptr[node + 1]):
            # No settled check: a settled node has dist <= base <= through (weights >= 0), so it never lowers.
            other = indices[k]
            through = base + (1.0 if unweighted else data[k])
            if through < dist[other]:
                size = _lower(dist, pos, heap_node, heap_key, size, other, through)
        if node == cell:
            answer = base
            break
    state.counters[0], state.counters[1] = size, done
    return answer


@numba.njit(cache=True, inline="always")
def settle(state: GoalState, indptr: np.ndarray, indices: np.ndarray, data: np.ndarray, unweighted: bool,
           cell: int) -> float:
    """Resume the Dijkstra until ``cell`` is settled; its distance from the source(s).

    Row u of the CSR graph lists the nodes v one step from u (for the transposed relaxed graph: the origins
    that land on u), with the weight of that step. Pass the same graph and ``unweighted`` on every call
    for one state.

    Args:
        state: the state, advanced in place.
        indptr: CSR row pointers (length n + 1).
        indices: CSR column indices.
        data: CSR weights (ignored when ``unweighted``); all >= 0.
        unweighted: every edge counts 1 (scipy's ``unweighted=True``; the "steps" objective).
        cell: the node asked about.

    Returns:
        The distance, exactly as final as a full Dijkstra's; inf when the source(s) cannot reach ``cell``.

    Raises:
        IndexError: ``cell`` is outside the graph.
    """
    if cell < 0 or cell >= state.dist.size:
        raise IndexError("cell outside the graph")
    # Fast path: the A* asks again and again about cells settled by earlier questions. Hot loops should test
    # ``settled[cell]`` themselves and call settle only when it is 0: the call alone costs ~65 ns (see above).
    if state.settled[cell]:
        return float(state.dist[cell])
    return _advance(state, indptr, indices, data, unweighted, cell)


@numba.njit(cache=True)
def settle_all(state: GoalState, indptr: np.ndarray, indices: np.ndarray, data: np.ndarray,
               unweighted: bool) -> int:
    """Run the Dijkstra to the end (a full goal table in ``state.dist``); the number of cells settled.

    Args:
        state: the state, advanced in place.
        indptr: CSR row pointers, as for ``settle``.
        indices: CSR column indices.
        data: CSR weights.
        unweighted: every edge counts 1.

    Returns:
        How many cells are settled in total (the reachable ones).
    """
    _advance(state, indptr, indices, data, unweighted, -1)
    return int(state.counters[1])


@numba.njit(cache=True)
def new_via_state(goal_state: GoalState, indptr: np.ndarray, indices: np.ndarray, data: np.ndarray,
                  stations: np.ndarray, goal: int) -> GoalState:
    """The state of heuristic.via_array: min over stations s != goal of d(c, s) + d(s, goal), on demand.

    Settles each station in ``goal_state`` (the fuel goal state of ``goal``) for d(s, goal), then seeds a
    multi-source Dijkstra with the stations that lead on to the goal (0 < d < inf), as via_array's
    super-source does. ``settle`` on the result, with the same (weighted) graph, gives the via value.

    Args:
        goal_state: the fuel goal state of ``goal`` (advanced in place).
        indptr: CSR row pointers of the transposed relaxed graph.
        indices: CSR column indices.
        data: CSR weights (fuel).
        stations: flat cell indices of the world's stations inside the grid.
        goal: flat cell index of the goal.

    Returns:
        The via state (every ``settle`` answers inf when no station qualifies).
    """
    keep = np.zeros(len(stations), np.int64)
    offsets = np.zeros(len(stations), np.float64)
    kept = 0
    for i in range(len(stations)):
        station = stations[i]
        if station == goal:
            continue
        to_goal = settle(goal_state, indptr, indices, data, False, station)
        if 0.0 < to_goal < np.inf:
            keep[kept] = station
            offsets[kept] = to_goal
            kept += 1
    return new_multi_state(goal_state.dist.size, keep[:kept], offsets[:kept])
