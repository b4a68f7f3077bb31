"""The scale sweep of ``python -m benchmarks.fleet --cases scale-sweep``: plan time against drones and grid size.

Every point is planned in a child process of its own (``python -m benchmarks.fleet_scale D X Y Z``), so it starts
with empty caches, its peak RSS is its own, and a point that runs past the timeout is killed and reported as
"no result in N s" while the sweep goes on.
"""

from __future__ import annotations

import json
import math
import os
import resource
import subprocess
import sys
import time
from collections.abc import Sequence
from dataclasses import asdict, dataclass

DRONE_POINTS = ((10, (64, 64, 32)), (30, (64, 64, 32)), (100, (64, 64, 32)), (300, (64, 64, 32)),
                (1000, (64, 64, 32)))
"""The drone half: 10 to 1000 drones on the issue's 64x64x32 grid."""
GRID_POINTS = ((100, (30, 30, 30)), (100, (64, 64, 64)), (100, (100, 100, 30)))
"""The grid half: 100 drones on 30^3 (the paper's grid), 64^3 and 100x100x30."""
RESULT_TAG = "SCALE-POINT "
"""The child's one result line starts with this, followed by JSON."""


@dataclass(frozen=True)
class Point:
    """One sweep point: ``drones`` drones on a grid of ``size``."""

    drones: int
    size: tuple[int, int, int]

    def label(self) -> str:
        return f"{self.drones:>5} drones on {'x'.join(str(v) for v in self.size):>10}"


@dataclass(frozen=True)
class Figures:
    """What a point's child measured."""

    wall_s: float
    """plan_fleet's wall time (numba's cache load excluded)."""
    expansions: int
    """Search expansions over every drone and pass (planner.fleet.plan.FleetPlan.expansions)."""
    rss_mb: float
    """The child's peak resident set after the plan."""
    rss_before_mb: float
    """... and before it (imports, the world, numba's kernels)."""
    reached: int
    parked: int
    infeasible: int
    ratio: float
    """Optimality ratio: the fleet's cost over the independent optima's (goal routes)."""
    valid: bool
    """The validator's verdict (planner.fleet.plan.check_plan)."""
    restarts: int
    slowest_drone_s: float
    """The largest per-drone search and check time (FleetPlan.planning_ms)."""


def _rss_mb() -> float:
    """This process's peak resident set so far, in MB (ru_maxrss is in kB on Linux)."""
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0


def measure(point: Point, seed: int, calm: bool, cost_to_go: bool, workers: int = 1) -> Figures:
    """Plan ``point`` in this process and return its figures (see ``format_figures``)."""
    import planner.search.astar as astar
    from benchmarks.fleet import scale_case
    from planner.fleet.coordination import check_plan, plan_fleet
    from planner.fleet.metrics import compute_metrics

    astar.USE_COST_TO_GO = cost_to_go
    world, tasks = scale_case(point.drones, point.size, seed, calm, (6, 14))
    astar.load_kernels()  # numba's cache load (or compile) is no point's planning time
    before_mb = _rss_mb()
    began = time.perf_counter()
    plan = plan_fleet(world, tasks, horizon=150, seed=seed, workers=workers)
    wall_s = time.perf_counter() - began
    peak_mb = _rss_mb()
    problems = check_plan(world, plan, None, 150)
    metrics = compute_metrics(plan, problems=problems)
    slowest = max(plan.planning_ms.items(), key=lambda item: item[1], default=("-", 0.0))
    return Figures(wall_s, sum(plan.expansions.values()), peak_mb, before_mb, metrics.reached_goal, metrics.parked,
                   metrics.infeasible, metrics.optimality_ratio, metrics.valid, plan.restarts, slowest[1] / 1000.0)


def format_figures(point: Point, figures: Figures) -> str:
    """One line of the sweep's table for a point that finished."""
    f = figures
    return (f"{point.label()}: {f.wall_s:7.2f} s, {1000 * f.wall_s / point.drones:7.1f} ms a drone, "
            f"{f.expansions:>9} expansions, peak RSS {f.rss_mb:6.0f} MB (before the plan {f.rss_before_mb:.0f}), "
            f"{f.reached} reached / {f.parked} parked / {f.infeasible} infeasible, ratio {f.ratio:.4f}, "
            f"{'valid' if f.valid else 'INVALID'}, {f.restarts} restarts, slowest drone {f.slowest_drone_s:.2f} s")


def growth(previous: tuple[Point, float] | None, point: Point, wall_s: float) -> str:
    """How the plan time grew from the previous point: with drones on one grid, or with cells at one drone count,
    as ``xT for xN: slope S`` (time grows as N ** S on a log-log line); the first point of a half says so."""
    if previous is None or wall_s <= 0 or previous[1] <= 0:
        return "first point"
    before, before_s = previous
    if before.size == point.size and before.drones != point.drones:
        ratio = point.drones / before.drones
    elif before.drones == point.drones and before.size != point.size:
        ratio = math.prod(point.size) / math.prod(before.size)
    else:
        return "first point"
    return f"x{wall_s / before_s:.2f} for x{ratio:.2f}: slope {math.log(wall_s / before_s) / math.log(ratio):.2f}"


def run_point(point: Point, seed: int, calm: bool, cost_to_go: bool, timeout_s: float,
              workers: int = 1) -> tuple[str, Figures | None]:
    """Plan ``point`` in a child process: its line ("no result in N s" past ``timeout_s``) and figures (None)."""
    command = [sys.executable, "-m", "benchmarks.fleet_scale", str(point.drones), *(str(v) for v in point.size),
               "--seed", str(seed), "--workers", str(workers)] + (["--calm"] if calm else []) + (
                   [] if cost_to_go else ["--old-heuristic"])
    label = point.label() + (f" ({workers} workers)" if workers != 1 else "")
    try:
        done = subprocess.run(command, capture_output=True, text=True, timeout=timeout_s, env=os.environ.copy(),
                              check=False)
    except subprocess.TimeoutExpired:
        return f"{label}: no result in {timeout_s:g} s", None
    for line in done.stdout.splitlines():
        if line.startswith(RESULT_TAG):
            figures = Figures(**json.loads(line[len(RESULT_TAG):]))
            return format_figures(point, figures).replace(point.label(), label, 1), figures
    last = (done.stderr.strip().splitlines() or ["no output"])[-1]
    return f"{label}: failed (exit {done.returncode}: {last})", None


def sweep(points: Sequence[Point], seed: int, calm: bool, cost_to_go: bool, timeout_s: float,
          workers: Sequence[int] = (1,)) -> list[str]:
    """Run every point (each in its own process, at most ``timeout_s``) and print its line as it ends.

    With several ``workers`` counts each point runs once per count, one after the other, and a line gives the
    speed-up of each count over the first (the independent searches on several cores, planner.fleet.parallel).
    """
    guide = "cost-to-go" if cost_to_go else "relaxed goal tables (old)"
    print(f"\n== scale sweep: {'calm' if calm else 'wind'}, 15% obstacles, heuristic {guide}, "
          f"{timeout_s:g} s a point ==")
    lines = []
    previous: tuple[Point, float] | None = None
    for point in points:
        timed: list[tuple[int, Figures | None]] = []
        for count in workers:
            line, figures = run_point(point, seed, calm, cost_to_go, timeout_s, count)
            if count == workers[0]:
                line += f"; {growth(previous, point, figures.wall_s)}" if figures is not None else ""
                previous = (point, figures.wall_s) if figures is not None else None
            print(line, flush=True)
            lines.append(line)
            timed.append((count, figures))
        first = timed[0][1]
        for count, figures in timed[1:]:
            if first is not None and figures is not None:
                line = (f"{point.label()}: {count} workers {first.wall_s / figures.wall_s:.2f}x the speed of "
                        f"{timed[0][0]}")
                print(line, flush=True)
                lines.append(line)
    return lines


def default_points() -> list[Point]:
    return [Point(d, s) for d, s in (*DRONE_POINTS, *GRID_POINTS)]


def main(argv: Sequence[str] | None = None) -> int:
    """The child: plan one point and print its figures as one JSON line."""
    args = list(sys.argv[1:] if argv is None else argv)
    calm = "--calm" in args
    cost_to_go = "--old-heuristic" not in args
    seed = int(args[args.index("--seed") + 1]) if "--seed" in args else 7
    workers = int(args[args.index("--workers") + 1]) if "--workers" in args else 1
    numbers = [int(a) for a in args[:4]]
    point = Point(numbers[0], (numbers[1], numbers[2], numbers[3]))
    print(RESULT_TAG + json.dumps(asdict(measure(point, seed, calm, cost_to_go, workers))), flush=True)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
