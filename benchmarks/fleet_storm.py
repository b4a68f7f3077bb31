"""The storm of ``python -m benchmarks.flight``, replanned in process: its latency and who is left without a route."""

from __future__ import annotations

import time

import planner.replan.replanner as replanner
from planner.fleet.plan import FleetPlan
from planner.replan.changes import ClosureChange
from planner.world.grid import Closure, World
from planner.world.types import Cell

STORM_STEPS = (12, 30)
"""benchmarks.flight's storm: a 3x3 column through the grid centre, the whole height, steps 12 to 29."""
KNOWN_STEP = 2
"""It is announced 10 steps ahead (1 s at the flight's 10 steps/s): the ground station learns it at step 2."""


def storm_change(world: World) -> ClosureChange:
    nx, ny, nz = world.size
    cx, cy = nx // 2, ny // 2
    cells = frozenset(Cell(x, y, z) for x in range(cx - 1, cx + 2) for y in range(cy - 1, cy + 2) for z in range(nz))
    return ClosureChange(Closure(STORM_STEPS[0], STORM_STEPS[1], cells, "storm"))


def bench_storm(name: str, world: World, plan: FleetPlan, horizon: int, budgets: tuple[int, ...] = (40_000, 20_000),
                rounds: int = 2) -> None:
    """Print the storm replan's latency under each per-search budget (the first is REPLAN_BUDGET, the second the
    peer), ``rounds`` times in alternating order after an untimed warm-up, with the drones each leaves without a
    route."""
    change = storm_change(world)
    saved = replanner.REPLAN_BUDGET
    try:
        # Untimed: the storm world's tables are built once, by whichever budget would come first.
        replanner.FleetReplanner(world, plan, horizon=horizon, validation="incremental").apply(
            [change], now_step=KNOWN_STEP, lead_steps=2)
        for round_ in range(rounds):
            for budget in budgets if round_ % 2 == 0 else budgets[::-1]:
                replanner.REPLAN_BUDGET = budget
                fleet = replanner.FleetReplanner(world, plan, horizon=horizon, validation="incremental")
                began = time.perf_counter()
                result = fleet.apply([change], now_step=KNOWN_STEP, lead_steps=2)
                elapsed_ms = (time.perf_counter() - began) * 1000.0
                print(f"{name} storm replan (known at step {KNOWN_STEP}), round {round_ + 1}, "
                      f"search budget {budget}: {elapsed_ms:.0f} ms (notice 1000 ms at 10 steps/s), "
                      f"{len(result.replanned)} drones replanned, without a route: {sorted(result.failed) or 'none'}, "
                      f"parked: {sorted(result.parked) or 'none'}")
    finally:
        replanner.REPLAN_BUDGET = saved
