"""Heuristic benchmark: ``python -m benchmarks.search heuristic`` (expansions and time per guide, threads speed-up).

The fleet100 drones' independent queries (full model: wind, fuel 20, refuel 10, 3 stations) searched four
ways in one process, each with cold tables: the relaxed goal tables and station bound (the old heuristic),
the time-dependent cost-to-go as plan_fleet uses it on this grid (planner.search.cost_to_go, windows and all
goals prepared at once), the focused cost-to-go each query builds for itself (planner.search.focused, what
plan_fleet uses on grids past cost_to_go.PREPARE_MAX_CELLS), and the exact cost-to-go (whole grid, every step
to the last change, sweeps to convergence: the issue's peer for "at most 2x the expansions"). Then the
cost-to-go build on one core against all of them.
"""

from __future__ import annotations

import time
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import click
import numba

import planner.search.astar as astar
import planner.search.cost_to_go as ctg
from benchmarks.command_line import read_options
from planner.fleet.plan import DroneTask, task_query
from planner.missionfile.loader import load_mission
from planner.search.goal_table import clear_goal_states
from planner.search.heuristic import clear_goal_tables
from planner.search.tables import warm
from planner.world.route import RouteQuery


def _run(world: object, queries: list[RouteQuery], guide: str) -> tuple[float, float, int, list[object]]:
    """(table build s, search s, expansions, answers) for one guide, its caches cleared first."""
    astar.USE_COST_TO_GO = guide != "old"
    ctg.EXACT = guide == "exact"
    ctg.clear()
    clear_goal_tables()
    clear_goal_states()
    began = time.perf_counter()
    if guide not in ("old", "focused"):
        astar.prepare_heuristic(world, queries)  # type: ignore[arg-type]
    built = time.perf_counter() - began
    began = time.perf_counter()
    expansions = 0
    answers: list[object] = []
    for query in queries:
        result = astar.plan_route(world, query)  # type: ignore[arg-type]
        expansions += result.expansions
        route = result.route
        answers.append(None if route is None else (round(route.fuel_burned, 6), route.length))
    return built, time.perf_counter() - began, expansions, answers


@dataclass(frozen=True)
class HeuristicOptions:
    """The command line, as click read it."""

    mission: str
    runs: int


def parse_command_line(argv: Sequence[str] | None = None) -> HeuristicOptions:
    """Read ``argv`` (None: the process's arguments); a usage error exits 2 with one line, --help exits 0."""
    context: dict[str, object] = {"help_option_names": ["-h", "--help"]}

    @click.command(help=__doc__, context_settings=context)
    @click.option("--mission", default=str(Path(__file__).resolve().parent.parent / "missions" / "fleet100.yaml"),
                  show_default=True)
    @click.option("--runs", type=int, default=1, show_default=True, help="rounds of the three guides")
    def read(mission: str, runs: int) -> HeuristicOptions:
        return HeuristicOptions(mission, runs)

    return read_options(read, argv, "python -m benchmarks.search heuristic", HeuristicOptions)


def main(argv: Sequence[str] | None = None) -> int:
    """Print the figures; exit 1 if any guide's optimal costs differ from the old heuristic's."""
    args = parse_command_line(argv)
    mission = load_mission(Path(args.mission))
    world = mission.world
    queries = [task_query(DroneTask(d.id, d.start, d.goal, d.start_step), mission.options.horizon, "fuel")
               for d in mission.drones]
    warm(world, rows=True)
    astar.load_kernels()  # numba's compile or cache load: not planning time
    print(f"{Path(args.mission).name}: {len(queries)} independent queries, {world.size}, last change step "
          f"{world.last_change_step}; numba threads {numba.get_num_threads()}")
    failed = False
    for run in range(args.runs):
        figures = {guide: _run(world, queries, guide) for guide in ("old", "cost-to-go", "focused", "exact")}
        reference = figures["old"][3]
        for guide, (built, searched, expansions, answers) in figures.items():
            same = sum(a == b for a, b in zip(answers, reference, strict=True))
            failed |= same != len(queries)
            print(f"run {run + 1} {guide:<10} tables {built:6.2f} s, searches {searched:6.2f} s, total "
                  f"{built + searched:6.2f} s, expansions {expansions:>7}, costs equal to old {same}/{len(queries)}")
        for guide in ("cost-to-go", "focused"):
            ratio = figures[guide][2] / max(1, figures["exact"][2])
            print(f"run {run + 1} expansions {guide} / exact cost-to-go: {ratio:.2f} (target <= 2)")
    astar.USE_COST_TO_GO, ctg.EXACT = False, False
    available = int(numba.config.NUMBA_NUM_THREADS)  # type: ignore[attr-defined]
    timings = {}
    for threads in sorted({1, available}):
        ctg.PREPARE_THREADS = threads
        ctg.clear()
        began = time.perf_counter()
        ctg.prepare(world, [(q.start, q.start_step, q.goal, q.objective) for q in queries])
        timings[threads] = time.perf_counter() - began
        print(f"cost-to-go tables of all {len(queries)} goals on {threads} thread(s): {timings[threads]:.2f} s")
    ctg.PREPARE_THREADS = 1
    if len(timings) > 1:
        print(f"speed-up {available} threads vs 1: {timings[1] / timings[available]:.2f}x")
    return 1 if failed else 0


if __name__ == "__main__":
    raise SystemExit(main())
