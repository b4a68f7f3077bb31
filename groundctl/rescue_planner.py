"""The low-fuel rule's own planner process: the pad searches, one at a time, beside the busy replanner.

Why not the planner process: it runs one job at a time, and the job in it is the late one. Why not a thread:
a search holds the interpreter lock the event loop needs (on fleet100, eight pad searches in threads starve
the loop of 100 links until held drones land with empty tanks). So the rescue searches run in a process of
their own, started at launch. What is searched and what its answer means is groundctl.low_fuel's.
"""

from __future__ import annotations

import asyncio
import multiprocessing
from concurrent.futures import ProcessPoolExecutor
from concurrent.futures.process import BrokenProcessPool

from groundctl.planner_process import _child_init, stop_pool
from planner.fleet.plan import FleetPlan
from planner.replan.changes import Change, ReplanResult
from planner.replan.replanner import FleetReplanner
from planner.world.grid import World
from planner.world.types import Cell, Objective


def park_search(world: World, plan: FleetPlan, changes: list[Change], now_step: int, horizon: int,
                objective: Objective) -> ReplanResult:
    """FleetReplanner.apply of the held drones' StateChanges against ``plan`` (runs in the rescue process)."""
    replanner = FleetReplanner(world, plan, horizon=horizon, objective=objective, validation="incremental")
    return replanner.apply(changes, now_step, 0)


def _warm(world: World | None, start: Cell | None, goal: Cell | None, horizon: int, objective: Objective) -> None:
    """Imports, numba's cache and the world's search tables: paid at launch, not in an emergency."""
    from planner.fleet.coordination import DroneTask, task_query
    from planner.search.astar import plan_route

    if world is not None and start is not None and goal is not None:
        plan_route(world, task_query(DroneTask("warm-up", start, goal, 0), horizon, objective))


class RescuePlanner:
    """A one-worker planner process for the low-fuel rule, independent of the (busy) replanner process."""

    def __init__(self) -> None:
        self._pool: ProcessPoolExecutor | None = None

    def start(self, world: World | None = None, start: Cell | None = None, goal: Cell | None = None,
              horizon: int = 60, objective: Objective = "fuel") -> None:
        if self._pool is None:
            self._pool = ProcessPoolExecutor(1, mp_context=multiprocessing.get_context("spawn"),
                                             initializer=_child_init)
            self._pool.submit(_warm, world, start, goal, horizon, objective)

    async def park(self, world: World, plan: FleetPlan, changes: list[Change], now_step: int, horizon: int,
                   objective: Objective, timeout_s: float) -> ReplanResult:
        """park_search in the rescue process; a search past ``timeout_s`` is abandoned with its process."""
        self.start()
        loop = asyncio.get_running_loop()
        future = loop.run_in_executor(self._pool, park_search, world, plan, changes, now_step, horizon, objective)
        try:
            return await asyncio.wait_for(future, timeout_s)
        except (TimeoutError, BrokenProcessPool):
            self.close()  # a search still running (or a dead process) must not delay the next rescue
            raise

    def close(self) -> None:
        pool, self._pool = self._pool, None
        if pool is not None:
            stop_pool(pool)
