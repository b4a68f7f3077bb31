"""The independent optima of many drones on several cores: forked worker processes, each a share of the drones.

The drones' independent searches share nothing but the world and its caches, so each worker plans every
``workers``-th drone with the caches it inherits at the fork (the goal tables prepared before it, the outcome
arrays) and sends back routes, verdicts and counts. The searches are deterministic, so the routes are the
ones a single process finds.
"""

from __future__ import annotations

import multiprocessing
import time
from collections.abc import Sequence
from concurrent.futures import ProcessPoolExecutor

from planner.search.astar import plan_route, warm
from planner.world.grid import World
from planner.world.route import RouteQuery, RouteResult

_JOB: list[tuple[World, Sequence[RouteQuery]]] = []
"""The world and queries of the running call, read by the forked workers (a fork copies it, nothing is pickled)."""


def _share(part: int, parts: int) -> list[tuple[int, RouteResult, float]]:
    """Worker: plan queries part, part + parts, ...; (index, result, ms) for each."""
    world, queries = _JOB[0]
    out = []
    for index in range(part, len(queries), parts):
        began = time.perf_counter()
        result = plan_route(world, queries[index])
        out.append((index, result, (time.perf_counter() - began) * 1000.0))
    return out


def can_fork() -> bool:
    """Whether this platform starts processes by fork (the workers need the parent's caches)."""
    return "fork" in multiprocessing.get_all_start_methods()


def plan_routes(world: World, queries: Sequence[RouteQuery], workers: int) -> list[tuple[RouteResult, float]]:
    """``plan_route(world, q)`` for every query, on ``workers`` forked processes; (result, search ms) in order.

    Args:
        world: the world of every query.
        queries: the queries (no reservations: independent optima).
        workers: processes to use; 1 (or a platform without fork) plans them here, one after the other.
    """
    if workers <= 1 or len(queries) < 2 or not can_fork():
        timed = []
        for query in queries:
            began = time.perf_counter()
            result = plan_route(world, query)
            timed.append((result, (time.perf_counter() - began) * 1000.0))
        return timed
    parts = min(workers, len(queries))
    # Every worker needs most of the outcome arrays: built here once, they are shared by the fork (copy on write)
    # instead of being built again in each worker.
    warm(world, rows=True)
    _JOB[:] = [(world, queries)]
    try:
        with ProcessPoolExecutor(parts, mp_context=multiprocessing.get_context("fork")) as pool:
            shares = list(pool.map(_share, range(parts), [parts] * parts))
    finally:
        _JOB.clear()
    found: dict[int, tuple[RouteResult, float]] = {}
    for share in shares:
        for index, result, ms in share:
            found[index] = (result, ms)
    return [found[i] for i in range(len(queries))]
