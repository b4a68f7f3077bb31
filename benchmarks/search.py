"""Benchmarks: ``python -m benchmarks.search single|kernel|c|expansions`` (this module), ``heuristic``
(benchmarks.heuristic), ``fleet`` (benchmarks.fleet)."""

from __future__ import annotations

import importlib
import math
import statistics
import sys
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from functools import partial
from pathlib import Path
from typing import Any, TypeVar

import click
import numpy as np

from benchmarks.command_line import read_options
from planner.search.astar import plan_route, warm
from planner.search.goal_table import clear_goal_caches
from planner.search.heuristic import goal_table, relaxed_graph
from planner.world.grid import FuelParams, World
from planner.world.route import RouteQuery
from planner.world.types import MOVES, Cell
from planner.world.wind import seeded_schedule

T = TypeVar("T")


def _percentile(values: Sequence[float], q: float) -> float:
    ordered = sorted(values)
    return ordered[min(len(ordered) - 1, max(0, math.ceil(q * len(ordered)) - 1))]


def bench_world(seed: int, size: int = 30, density: float = 0.15, **kwargs: object) -> World:
    """A seeded cubic world with random static obstacles."""
    rng = np.random.default_rng(seed)
    blocked = rng.random((size, size, size)) < density
    return World(size=(size, size, size), blocked=blocked, **kwargs)  # type: ignore[arg-type]


def bench_pairs(world: World, count: int, seed: int) -> list[tuple[Cell, Cell]]:
    """``count`` seeded (start, goal) pairs of distinct free cells."""
    rng = np.random.default_rng(seed)
    free = [Cell(*map(int, c)) for c in np.argwhere(~world.blocked)]
    pairs: list[tuple[Cell, Cell]] = []
    while len(pairs) < count:
        a, b = (free[int(i)] for i in rng.integers(len(free), size=2))
        if a != b:
            pairs.append((a, b))
    return pairs


def nx_graph(world: World) -> Any:
    """The calm-air move graph of ``world`` as a networkx DiGraph (weight 1, or 2 with a vertical component)."""
    import networkx as nx

    graph = nx.DiGraph()
    nx_, ny, nz = world.size
    free = ~world.blocked
    for x, y, z in np.argwhere(free):
        for dx, dy, dz in MOVES:
            a, b, c = x + dx, y + dy, z + dz
            if 0 <= a < nx_ and 0 <= b < ny and 0 <= c < nz and free[a, b, c]:
                graph.add_edge((int(x), int(y), int(z)), (int(a), int(b), int(c)), weight=2.0 if dz else 1.0)
    return graph


def _timed(fn: Callable[[], T]) -> tuple[float, T]:
    t0 = time.perf_counter()
    value = fn()
    return (time.perf_counter() - t0) * 1000.0, value


def _summary(label: str, times_ms: list[float], expansions: list[int] | None, extra: str = "") -> str:
    exp = "" if expansions is None else (f"  expansions median {statistics.median(expansions):.0f} "
                                         f"p95 {_percentile(expansions, 0.95):.0f}")
    return (f"{label:<28} median {statistics.median(times_ms):8.3f} ms  p95 {_percentile(times_ms, 0.95):8.3f} ms"
            f"{exp}{extra}")


def single(queries: int = 100, seed: int = 7, full_queries: int = 100, full_budget_s: float = 60.0) -> int:
    """The single-drone benchmark (see docs/search.md); returns a process exit code."""
    import networkx as nx

    world = bench_world(seed, fuel=FuelParams(math.inf, 0.0))
    pairs = bench_pairs(world, queries, seed + 1)
    build_ms, graph = _timed(lambda: nx_graph(world))
    warm_ms, _ = _timed(lambda: warm(world))
    rows_ms, _ = _timed(lambda: warm(world, rows=True))
    print(f"world 30^3, 15% obstacles, {queries} queries, seed {seed}; calm, unlimited fuel, cost 1 (2 if dz != 0)")
    # The first query loads the compiled kernel (numba's cache) and its typed lists: a one-off per process.
    load_ms, _ = _timed(lambda: plan_route(world, RouteQuery(pairs[0][0], pairs[0][1], horizon=10_000)))
    print(f"setup: networkx graph {build_ms:.0f} ms, planner outcome arrays {warm_ms:.0f} ms + kernel views "
          f"{rows_ms:.0f} ms + first query (kernel load) {load_ms:.0f} ms (all excluded below)")

    ours_ms: list[float] = []
    ours_exp: list[int] = []
    ours_cost: list[float | None] = []
    for start, goal in pairs:
        elapsed, result = _timed(partial(plan_route, world, RouteQuery(start, goal, horizon=10_000)))
        ours_ms.append(elapsed)
        ours_exp.append(result.expansions)
        route = result.route
        ours_cost.append(None if route is None else route.fuel_burned)

    def h(a: tuple[int, int, int], b: tuple[int, int, int]) -> float:
        calls[0] += 1
        dx, dy, dz = abs(a[0] - b[0]), abs(a[1] - b[1]), abs(a[2] - b[2])
        return 2 * dz + max(0, max(dx, dy) - dz)

    nx_ms: list[float] = []
    nx_calls: list[int] = []
    nx_cost: list[float | None] = []
    for start, goal in pairs:
        calls = [0]

        def run(s: Cell = start, g: Cell = goal) -> float | None:
            try:
                path = nx.astar_path(graph, tuple(s), tuple(g), heuristic=h, weight="weight")
            except nx.NetworkXNoPath:
                return None
            return float(sum(graph[u][v]["weight"] for u, v in zip(path, path[1:], strict=False)))

        elapsed, cost = _timed(run)
        nx_ms.append(elapsed)
        nx_calls.append(calls[0])
        nx_cost.append(cost)

    mismatches = [i for i, (a, b) in enumerate(zip(ours_cost, nx_cost, strict=True))
                  if (a is None) != (b is None) or (a is not None and b is not None and abs(a - b) > 1e-9)]
    print(_summary("planner.search.astar", ours_ms, ours_exp))
    print(_summary("networkx.astar_path", nx_ms, None,
                   f"  heuristic calls median {statistics.median(nx_calls):.0f}"))
    ratio = statistics.median(nx_ms) / statistics.median(ours_ms)
    print(f"speed-up (median networkx / median planner): {ratio:.1f}x (target >= 20x)")
    print(f"optimal costs agree on {queries - len(mismatches)}/{queries} queries "
          f"({sum(c is None for c in ours_cost)} without a path)")

    full = bench_world(seed, stations=frozenset(), wind=seeded_schedule((30, 30, 30), seed=seed, period=5, epochs=6),
                       fuel=FuelParams(20.0, 10.0))
    rng = np.random.default_rng(seed + 2)
    free = [Cell(*map(int, c)) for c in np.argwhere(~full.blocked)]
    stations = frozenset(free[int(i)] for i in rng.choice(len(free), size=150, replace=False))
    full = World(size=full.size, blocked=full.blocked, stations=stations, wind=full.wind, fuel=full.fuel)
    print("full model: 6 wind epochs of 5 steps, fuel 20, refuel 10, 150 stations, horizon 200")
    table_ms, _ = _timed(lambda: warm(full))
    graph_ms, _ = _timed(lambda: relaxed_graph(full, 0))
    goal_ms = [_timed(partial(goal_table, full, goal, "fuel", 0))[0] for _, goal in pairs[:20]]
    # Calm world, same obstacles: what a goal table would cost there (why calm queries keep the closed form).
    calm_goal_ms = [_timed(partial(goal_table, world, goal, "fuel", 0))[0] for _, goal in pairs[:5]]
    print(f"setup: outcome arrays (11 phase pairs) {table_ms:.0f} ms; relaxed graphs (all 6 epoch suffixes) "
          f"{graph_ms:.0f} ms; per-goal Dijkstra median {statistics.median(goal_ms):.1f} ms "
          f"(p95 {_percentile(goal_ms, 0.95):.1f}; calm world {statistics.median(calm_goal_ms):.1f} ms vs a calm "
          f"query's {statistics.median(ours_ms):.2f} ms)")
    clear_goal_caches()  # the queries below pay for their own tables (included in their times)
    full_ms: list[float] = []
    full_exp: list[int] = []
    verdicts: dict[str, int] = {}
    began = time.perf_counter()
    for start, goal in pairs[:full_queries]:
        if time.perf_counter() - began > full_budget_s:
            break
        elapsed, result = _timed(partial(plan_route, full, RouteQuery(start, goal, horizon=200)))
        full_ms.append(elapsed)
        full_exp.append(result.expansions)
        info = result.infeasible
        verdict = "ok" if info is None else info.reason
        verdicts[verdict] = verdicts.get(verdict, 0) + 1
    cut = "" if len(full_ms) == full_queries else f" (stopped after {full_budget_s:.0f} s)"
    print(f"full model, {len(full_ms)} of {full_queries} queries{cut}, goal tables included:")
    print(_summary("planner.search.astar (full)", full_ms, full_exp, f"  verdicts {verdicts}"))
    if mismatches:
        print(f"FAIL: optimal costs differ on queries {mismatches}", file=sys.stderr)
        return 1
    return 0


_FIRST_QUERY = """
import time
t0 = time.perf_counter()
from planner.search.astar import plan_route
from planner.world.grid import empty_world
from planner.world.route import RouteQuery
from planner.world.types import Cell
t1 = time.perf_counter()
plan_route(empty_world((6, 6, 4)), RouteQuery(Cell(0, 0, 0), Cell(5, 5, 3), horizon=50))
t2 = time.perf_counter()
print(f"{(t1 - t0) * 1000:.0f} {(t2 - t1) * 1000:.0f}")
"""


def kernel_load() -> int:
    """Time a fresh process's first query with an empty numba cache (compile) and then a warm one (load)."""
    import os
    import subprocess
    import tempfile

    with tempfile.TemporaryDirectory() as cache_dir:
        env = {**os.environ, "NUMBA_CACHE_DIR": cache_dir}
        for label in ("cold cache (compiles)", "warm cache (loads)", "warm cache again"):
            out = subprocess.run([sys.executable, "-c", _FIRST_QUERY], env=env, capture_output=True, text=True,
                                 check=True).stdout.split()
            print(f"{label:<24} import planner.search.astar {out[0]:>6} ms, first query {out[1]:>6} ms")
    return 0


def warm_expansions(mission_path: Path | None = None, repeats: int = 3) -> int:
    """fleet100's independent queries (as ``benchmarks.search heuristic`` builds them) searched with every table
    already built: the search's own cost per expansion, for the relaxed goal tables and for the cost-to-go.

    A first pass builds and settles the tables; then the least process time (CPU, which the other processes on a
    shared machine move less than wall time) of ``repeats`` passes, over the pass's expansions.
    """
    import planner.search.astar as astar
    from planner.fleet.plan import DroneTask, task_query
    from planner.missionfile.loader import load_mission

    path = mission_path or Path(__file__).resolve().parent.parent / "missions" / "fleet100.yaml"
    mission = load_mission(path)
    world = mission.world
    queries = [task_query(DroneTask(d.id, d.start, d.goal, d.start_step), mission.options.horizon, "fuel")
               for d in mission.drones]
    warm(world, rows=True)
    astar.load_kernels()
    print(f"{path.name}: {len(queries)} independent queries, tables warm, least CPU time of {repeats} passes")
    saved = astar.USE_COST_TO_GO
    try:
        for guide in ("relaxed goal tables", "cost-to-go"):
            astar.USE_COST_TO_GO = guide == "cost-to-go"
            if astar.USE_COST_TO_GO:
                astar.prepare_heuristic(world, queries)
            for query in queries:
                astar.plan_route(world, query)
            best_s, expansions = math.inf, 0
            for _ in range(repeats):
                began = time.process_time()
                expansions = sum(astar.plan_route(world, query).expansions for query in queries)
                best_s = min(best_s, time.process_time() - began)
            print(f"{guide:<20} expansions {expansions:>7}, CPU {best_s:6.3f} s, "
                  f"{best_s / max(1, expansions) * 1e6:5.2f} us per expansion")
    finally:
        astar.USE_COST_TO_GO = saved
    return 0


@dataclass(frozen=True)
class SearchOptions:
    """The command line, as click read it."""

    which: str
    rest: tuple[str, ...]


def parse_command_line(argv: Sequence[str] | None = None) -> SearchOptions:
    """Read ``argv`` (None: the process's arguments); a usage error exits 2 with one line, --help exits 0."""
    context: dict[str, object] = {"help_option_names": ["-h", "--help"]}
    context.update(ignore_unknown_options=True, allow_interspersed_args=False)

    @click.command(help=__doc__, context_settings=context)
    @click.argument("which", type=click.Choice(("single", "fleet", "kernel", "heuristic", "c", "expansions")))
    @click.argument("rest", nargs=-1, type=click.UNPROCESSED)
    def read(which: str, rest: tuple[str, ...]) -> SearchOptions:
        return SearchOptions(which, rest)

    return read_options(read, argv, "python -m benchmarks.search", SearchOptions)


def main(argv: Sequence[str] | None = None) -> int:
    """Dispatch ``single`` here and ``fleet`` to benchmarks.fleet.main (if that module exists)."""
    args = parse_command_line(argv)
    if args.which == "single":
        return single()
    if args.which == "kernel":
        return kernel_load()
    if args.which == "c":
        from benchmarks.search_c import compare_with_c

        calm = bench_world(7, fuel=FuelParams(float("inf"), 0.0))
        return compare_with_c(calm, bench_pairs(calm, 100, 8))
    if args.which == "expansions":
        return warm_expansions()
    if args.which == "heuristic":
        from benchmarks.heuristic import main as heuristic_main

        return heuristic_main(args.rest)
    try:
        module = importlib.import_module("benchmarks.fleet")
    except ModuleNotFoundError as exc:
        if exc.name != "benchmarks.fleet":
            raise
        print("benchmarks.fleet is not there yet", file=sys.stderr)
        return 2
    return int(module.main(args.rest) or 0)


if __name__ == "__main__":
    sys.exit(main())
