"""Goal tables on demand for the search kernel: cached resumable reverse Dijkstras (planner.search.goal_search).

The search asks for h(c) only at the cells it reaches, so instead of a full Dijkstra per (relaxed graph,
goal, objective) it keeps a paused one (Silver's Reverse Resumable A*) and settles cells as they are asked
for; every settled value is the full table's (tests/planner/test_goal_search.py), so plans are unchanged.
The paused states are cached like the full tables were, so the next query with the same relaxed graph,
goal and objective (a replan of the same drone, another drone with the same goal) resumes where the last
one stopped. ``planner.search.heuristic.goal_table`` / ``via_array`` still compute full arrays for other callers.
"""

from __future__ import annotations

from collections import OrderedDict
from weakref import WeakKeyDictionary

import numpy as np

from planner.search.goal_search import GoalState, new_state, new_via_state
from planner.search.heuristic import RelaxedGraph, clear_goal_tables, relaxed_graph, relaxed_key
from planner.search.jit_cache import ensure_fresh
from planner.world.grid import World
from planner.world.types import Cell

KernelGraph = tuple[np.ndarray, np.ndarray, np.ndarray]
"""The transposed relaxed graph as CSR arrays (int32 indptr, int32 indices, float64 data)."""

_STATE_BUDGET_CELLS = 12_000_000
"""Cached paused states hold at most this many cells in total (33 bytes each: 396 MB at most).

fleet100 (30^3) keeps ~400 states alive (its drones' goals times their epoch suffixes); at 4 M cells (148
states) a replan of a drone planned long ago found its states evicted and re-settled them (49 of 103
goal states new over 40 closure replans; 8 at 12 M). Measured peak RSS of a fleet100 plan plus 40 closure
replans: 662 MB at 4 M, 808 MB at 12 M (the states are filled only as far as the searches ask)."""

_GRAPHS: WeakKeyDictionary[RelaxedGraph, KernelGraph] = WeakKeyDictionary()
_STATES: OrderedDict[tuple[object, ...], GoalState] = OrderedDict()
_VIA_STATES: OrderedDict[tuple[object, ...], GoalState] = OrderedDict()


def kernel_graph(graph: RelaxedGraph) -> KernelGraph:
    """The CSR arrays of ``graph`` in the types the kernel is compiled for (no copy when they already are)."""
    found = _GRAPHS.get(graph)
    if found is None:
        matrix = graph.fuel
        found = (np.ascontiguousarray(matrix.indptr, dtype=np.int32),
                 np.ascontiguousarray(matrix.indices, dtype=np.int32),
                 np.ascontiguousarray(matrix.data, dtype=np.float64))
        _GRAPHS[graph] = found
    return found


def _remember(cache: OrderedDict[tuple[object, ...], GoalState], key: tuple[object, ...], state: GoalState) -> None:
    cache[key] = state
    limit = max(4, _STATE_BUDGET_CELLS // max(1, state.dist.size))
    while len(cache) > limit:
        cache.popitem(last=False)


def goal_state(world: World, goal: Cell, objective: str, from_step: int) -> tuple[GoalState, KernelGraph] | None:
    """The paused reverse Dijkstra of ``goal_table(world, goal, objective, from_step)`` and its graph.

    Args:
        world: the world searched.
        goal: the goal cell.
        objective: "fuel" (weighted) or "steps" (every edge counts 1).
        from_step: the earliest step a transition may be taken at.

    Returns:
        (state, graph) to pass to planner.search.goal_search.settle, or None where goal_table is None (the relaxed
        graph has zero-cost edges).
    """
    ensure_fresh()  # before the first kernel call reads numba's cache
    key = (relaxed_key(world, from_step), tuple(goal), objective)
    graph = relaxed_graph(world, from_step)
    if not graph.positive:
        return None
    found = _STATES.get(key)
    if found is None:
        _, ny, nz = world.size
        found = new_state(graph.fuel.shape[0], (goal[0] * ny + goal[1]) * nz + goal[2])
        _remember(_STATES, key, found)
    else:
        _STATES.move_to_end(key)
    return found, kernel_graph(graph)


def via_state(world: World, goal: Cell, from_step: int, fuel_state: GoalState) -> GoalState:
    """The paused Dijkstra of ``via_array(world, goal, from_step)``, seeded from ``fuel_state`` (the fuel goal
    state of the same goal and step), which it advances to settle the stations."""
    ensure_fresh()
    key = (relaxed_key(world, from_step), tuple(goal))
    found = _VIA_STATES.get(key)
    if found is None:
        _, ny, nz = world.size
        stations = np.asarray([(c[0] * ny + c[1]) * nz + c[2] for c in sorted(world.stations)
                               if world.in_bounds(c)], dtype=np.int64)
        indptr, indices, data = kernel_graph(relaxed_graph(world, from_step))
        found = new_via_state(fuel_state, indptr, indices, data, stations, (goal[0] * ny + goal[1]) * nz + goal[2])
        _remember(_VIA_STATES, key, found)
    else:
        _VIA_STATES.move_to_end(key)
    return found


def clear_goal_states() -> None:
    """Forget every paused goal and station state (benchmarks)."""
    _STATES.clear()
    _VIA_STATES.clear()


def clear_goal_caches() -> None:
    """Forget every cached goal table and station array, full or paused (benchmarks; the relaxed graphs are
    kept)."""
    clear_goal_tables()
    clear_goal_states()
