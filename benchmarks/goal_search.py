"""Benchmark: ``python -m benchmarks.goal_search``: scipy's full goal Dijkstra vs planner.search.goal_search.

On the fleet100 world (30^3, 8 wind epochs), for the distinct goals of its first drones: scipy's full
Dijkstra over the transposed relaxed graph against the resumable numba Dijkstra run (a) to the end and
(b) only as far as the ~5k cells nearest the goal, asked in random order as an A* would. Run it with
``NUMBA_CACHE_DIR=$(mktemp -d)`` for the cold compile time, then again with the same directory for the load
time of a warm cache.
"""

from __future__ import annotations

import statistics
import sys
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from functools import partial

import click
import numba
import numpy as np

import planner.search.heuristic as heuristic
from benchmarks.command_line import read_options
from planner.search.goal_search import GoalState, new_state, new_via_state, settle, settle_all
from planner.world.grid import World
from planner.world.types import Cell


@numba.njit(cache=True)
def _settle_each(state: GoalState, indptr: np.ndarray, indices: np.ndarray, data: np.ndarray, unweighted: bool,
                 cells: np.ndarray, check_first: bool) -> float:
    """settle() for every cell in turn, from compiled code (as the search kernel calls it); the sum.

    ``check_first`` reads a settled cell's distance directly, as a hot loop should, instead of calling settle.
    """
    dist, settled = state.dist, state.settled
    total = 0.0
    for i in range(len(cells)):
        cell = cells[i]
        if check_first and settled[cell]:
            total += dist[cell]
        else:
            total += settle(state, indptr, indices, data, unweighted, cell)
    return total


def _warm_up() -> float:
    """Call every kernel once on a 2-node graph (numba compiles, or loads its cache); the seconds taken."""
    began = time.perf_counter()
    graph = np.array([0, 1, 1], np.int32), np.array([1], np.int32), np.array([1.0])
    for unweighted in (False, True):
        settle(new_state(2, 0), *graph, unweighted, 1)
        settle_all(new_state(2, 0), *graph, unweighted)
    via = new_via_state(new_state(2, 0), *graph, np.array([1], np.int64), 0)
    _settle_each(via, *graph, False, np.array([1], np.int64), True)
    return time.perf_counter() - began


def _best_ms(fn: Callable[[], object], repeats: int) -> float:
    """The fastest of ``repeats`` runs in ms (the least disturbed by the other jobs on the machine)."""
    best = float("inf")
    for _ in range(repeats):
        began = time.perf_counter()
        fn()
        best = min(best, time.perf_counter() - began)
    return best * 1e3


CSR = tuple[np.ndarray, np.ndarray, np.ndarray]


def _fresh_all(count: int, source: int, csr: CSR, unweighted: bool) -> int:
    return settle_all(new_state(count, source), *csr, unweighted)


def _fresh_each(count: int, source: int, csr: CSR, cells: np.ndarray, check_first: bool) -> float:
    return float(_settle_each(new_state(count, source), *csr, False, cells, check_first))


def _via_all(goal_state: GoalState, csr: CSR, stations: np.ndarray, source: int) -> int:
    return settle_all(new_via_state(goal_state, *csr, stations, source), *csr, False)


def _via_scipy(world: World, goal: Cell) -> None:
    heuristic.VIA_TABLES.clear()  # time the super-source Dijkstra, not a cache hit
    heuristic.via_array(world, goal, 0)


LABELS = {
    "scipy": "scipy full dijkstra (fuel)",
    "all": "(a) settle all cells (fuel)",
    "near": "(b) ask the nearest cells, settled[] checked first",
    "near_calls": "(b) ask the nearest cells, settle() every time",
    "near_one": "(b) one settle() of the farthest of them",
    "steps_scipy": "scipy full dijkstra (steps, unweighted)",
    "steps_all": "(a) settle all cells (steps)",
    "via_scipy": "scipy via_array (super-source dijkstra)",
    "via_all": "(a) via state, all cells",
}
PEERS = {"all": "scipy", "near": "scipy", "near_calls": "scipy", "near_one": "scipy", "steps_all": "steps_scipy",
         "via_all": "via_scipy"}


@dataclass(frozen=True)
class GoalSearchOptions:
    """The command line, as click read it."""

    mission: str
    goals: int
    near: int
    repeats: int


def parse_command_line(argv: Sequence[str] | None = None) -> GoalSearchOptions:
    """Read ``argv`` (None: the process's arguments); a usage error exits 2 with one line, --help exits 0."""
    context: dict[str, object] = {"help_option_names": ["-h", "--help"]}

    @click.command(help=__doc__.splitlines()[0] if __doc__ else None, context_settings=context)
    @click.option("--mission", default="missions/fleet100.yaml", show_default=True)
    @click.option("--goals", type=int, default=10, show_default=True, help="distinct goals measured")
    @click.option("--near", type=int, default=5000, show_default=True, help="cells nearest the goal for case (b)")
    @click.option("--repeats", type=int, default=5, show_default=True)
    def read(mission: str, goals: int, near: int, repeats: int) -> GoalSearchOptions:
        return GoalSearchOptions(mission, goals, near, repeats)

    return read_options(read, argv, "python -m benchmarks.goal_search", GoalSearchOptions)


def main(argv: Sequence[str] | None = None) -> int:
    """Run the benchmark and print figures; returns the exit code (1 if any distance disagrees)."""
    args = parse_command_line(argv)
    first_call_s = _warm_up()  # before scipy or the mission loader touch the caches

    from scipy.sparse.csgraph import dijkstra

    from planner.missionfile.loader import load_mission

    mission = load_mission(args.mission)
    world = mission.world
    graph = heuristic.relaxed_graph(world, 0).fuel
    csr = graph.indptr, graph.indices, graph.data
    count = world.blocked.size
    _, ny, nz = world.size
    goals = list(dict.fromkeys(Cell(*d.goal) for d in mission.drones))[:args.goals]
    stations = np.array(sorted((s[0] * ny + s[1]) * nz + s[2] for s in world.stations if world.in_bounds(s)),
                        np.int64)
    print(f"{args.mission}: {count} cells, {len(csr[2])} edges, {len(goals)} goals, {len(stations)} stations; "
          f"best of {args.repeats} runs per figure")
    print(f"first kernel calls (numba compile, or load from a warm cache): {first_call_s * 1e3:.0f} ms")

    rng = np.random.default_rng(5)
    rows: dict[str, list[float]] = {key: [] for key in LABELS}
    settled_near: list[int] = []
    close = exact = via_exact = 0
    for goal in goals:
        source = (goal[0] * ny + goal[1]) * nz + goal[2]
        reference = dijkstra(graph, directed=True, indices=source)
        nearest = np.argsort(reference, kind="stable")[:args.near]
        asked = rng.permutation(nearest).astype(np.int64)  # (b): in random order, as an A* would ask
        full = new_state(count, source)
        settle_all(full, *csr, False)

        runs: dict[str, Callable[[], object]] = {
            "scipy": partial(dijkstra, graph, directed=True, indices=source),
            "all": partial(_fresh_all, count, source, csr, False),
            "near": partial(_fresh_each, count, source, csr, asked, True),
            "near_calls": partial(_fresh_each, count, source, csr, asked, False),
            "near_one": partial(_fresh_each, count, source, csr, nearest[-1:].astype(np.int64), False),
            "steps_scipy": partial(dijkstra, graph, directed=True, indices=source, unweighted=True),
            "steps_all": partial(_fresh_all, count, source, csr, True),
            "via_scipy": partial(_via_scipy, world, goal),
            # The goal state is settled already, as via_array's goal table is cached: only the via Dijkstra.
            "via_all": partial(_via_all, full, csr, stations, source),
        }
        for key, run in runs.items():
            rows[key].append(_best_ms(run, args.repeats))

        finite = np.isfinite(reference)
        close += bool(np.array_equal(np.isfinite(full.dist), finite)
                      and np.abs(full.dist[finite] - reference[finite]).max() <= 1e-9)
        exact += bool(np.array_equal(full.dist, reference))
        asked_state = new_state(count, source)
        _settle_each(asked_state, *csr, False, asked, True)
        settled_near.append(int(asked_state.counters[1]))
        via = new_via_state(full, *csr, stations, source)
        settle_all(via, *csr, False)
        via_exact += bool(np.array_equal(via.dist, np.frombuffer(heuristic.via_array(world, goal, 0))))

    for key, label in LABELS.items():
        peer = rows[PEERS.get(key, key)]
        ratio = statistics.median(p / t for p, t in zip(peer, rows[key], strict=True))
        print(f"  {label:<52} median {statistics.median(rows[key]):7.3f} ms   scipy / this {ratio:5.1f}x")
    print(f"(b) asks the {args.near} cells nearest each goal; cells settled: median "
          f"{statistics.median(settled_near):.0f}")
    print(f"full tables within 1e-9 of scipy's: {close}/{len(goals)}; bit-identical: {exact}/{len(goals)}; "
          f"via arrays bit-identical: {via_exact}/{len(goals)}")
    return 0 if close == len(goals) == exact else 1


if __name__ == "__main__":
    sys.exit(main())
