"""How the fleet plan's time grows with drones and with grid size: ``python -m benchmarks.fleet --cases sweep``."""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Sequence

from planner.fleet.coordination import DroneTask, FleetPlan, check_plan, plan_fleet
from planner.search.astar import load_kernels
from planner.search.cost_to_go import clear as clear_cost_to_go
from planner.search.goal_table import clear_goal_caches
from planner.search.heuristic import clear_relaxed_graphs
from planner.world.grid import World

Case = Callable[[int, tuple[int, int, int], int, bool, tuple[int, int]], tuple[World, list[DroneTask]]]
"""benchmarks.fleet.scale_case: (drones, size, seed, calm, distance) -> (world, tasks)."""


def _plan_s(case: Case, drones: int, size: tuple[int, int, int], seed: int, calm: bool) -> tuple[float, str]:
    """Plan one sweep point; its wall time and a line of figures (reached, parked, valid)."""
    world, tasks = case(drones, size, seed, calm, (6, 14))
    # Points of one size share their world's content (the same seed), so nothing an earlier point cached serves.
    clear_goal_caches()
    clear_relaxed_graphs()
    clear_cost_to_go()
    began = time.perf_counter()
    plan: FleetPlan = plan_fleet(world, tasks, horizon=150, seed=seed)
    wall_s = time.perf_counter() - began
    problems = check_plan(world, plan, None, 150)
    reached = len(plan.routes) - len(plan.parked)
    return wall_s, (f"{reached} reached, {len(plan.parked)} parked, {len(plan.infeasible)} infeasible, "
                    f"{'valid' if not problems else 'INVALID'}")


def _growth(previous: tuple[float, float] | None, x: float, seconds: float) -> str:
    """The log-log slope from the previous point: time grows as (x ratio) ** slope."""
    if previous is None or previous[0] == x or previous[1] <= 0 or seconds <= 0:
        return "first point"
    slope = math.log(seconds / previous[1]) / math.log(x / previous[0])
    return f"x{seconds / previous[1]:.2f} for x{x / previous[0]:.2f}: slope {slope:.2f}"


def sweep(case: Case, drone_counts: Sequence[int], base_size: tuple[int, int, int], sizes: Sequence[int],
          base_drones: int, seed: int, calm: bool) -> None:
    """Print the plan time of ``drone_counts`` drones on ``base_size``, then of ``base_drones`` on n^3 for each
    n in ``sizes``, each with its growth over the previous point (the sweep's own peer)."""
    load_kernels()  # numba's cache load (or compile) is no point's planning time
    wind = "calm" if calm else "wind"
    size_text = "x".join(str(v) for v in base_size)
    print(f"\n== sweep over drones: {size_text}, {wind}, 15% obstacles ==")
    previous: tuple[float, float] | None = None
    for drones in drone_counts:
        wall_s, figures = _plan_s(case, drones, base_size, seed, calm)
        print(f"{drones:>5} drones: {wall_s:7.2f} s, {1000 * wall_s / drones:6.1f} ms a drone "
              f"({figures}); {_growth(previous, drones, wall_s)}")
        previous = (drones, wall_s)
    print(f"\n== sweep over grid size: {base_drones} drones, {wind}, 15% obstacles ==")
    previous = None
    for n in sizes:
        wall_s, figures = _plan_s(case, base_drones, (n, n, n), seed, calm)
        print(f"{n:>3}^3 = {n ** 3:>7} cells: {wall_s:7.2f} s ({figures}); {_growth(previous, n ** 3, wall_s)}")
        previous = (n ** 3, wall_s)
