"""The planner process: the fleet planner in a process of its own, holding the FleetReplanner between jobs.

Used by groundctl.replanning (the replan worker) and groundctl.low_fuel (the rescue planner's pool).
"""

from __future__ import annotations

import asyncio
import contextlib
import dataclasses
import multiprocessing
import os
import threading
import time
from concurrent.futures import ProcessPoolExecutor
from concurrent.futures.process import BrokenProcessPool
from typing import TYPE_CHECKING

from groundctl.errors import GroundctlError

if TYPE_CHECKING:
    from planner.fleet.coordination import DroneTask
    from planner.fleet.plan import FleetPlan
    from planner.replan.changes import Change, ReplanResult
    from planner.replan.replanner import FleetReplanner
    from planner.world.grid import World
    from planner.world.types import Objective

PLANNER_NICENESS = 5
"""The planner process runs at a lower priority than the ground station's loop (measured: at equal priority
on 2 cores, a long search plus the emulator starved the loop of 100 links for seconds)."""

ORPHAN_CHECK_S = 1.0
"""How often a planner process checks that the ground station that started it is still there."""

_child_replanner: FleetReplanner | None = None
"""The FleetReplanner living in the planner process (one per process)."""


class PlannerFailed(GroundctlError):
    """The planner process died or raised while making the initial fleet plan (the flight cannot start)."""


def _child_init() -> None:
    # Background work: the event loop and the emulator must keep real time; searches take what is left.
    with contextlib.suppress(OSError, AttributeError):
        os.nice(PLANNER_NICENESS)
    # A pool worker waits for work forever: if the ground station is killed (SIGKILL, SIGTERM without its
    # teardown), the worker must not outlive it (measured: orphaned planner processes after killed runs).
    parent = os.getppid()
    threading.Thread(target=_exit_with_parent, args=(parent,), daemon=True).start()


def _exit_with_parent(parent: int) -> None:
    while True:
        time.sleep(ORPHAN_CHECK_S)
        if os.getppid() != parent:
            os._exit(0)


def _make_child_replanner(world: World, plan: FleetPlan, horizon: int, objective: Objective) -> None:
    global _child_replanner
    from planner.replan.replanner import FleetReplanner

    # Incremental validation checks each replanned route against everybody else's reservations:
    # equivalent to the full check when unaffected routes are unchanged, and far faster.
    _child_replanner = FleetReplanner(world, plan, horizon=horizon, objective=objective,
                                      validation="incremental")


def _child_plan(world: World, tasks: list[DroneTask], horizon: int, objective: Objective) -> FleetPlan:
    from planner.fleet.coordination import plan_fleet

    plan = plan_fleet(world, tasks, horizon=horizon, objective=objective)
    _make_child_replanner(world, plan, horizon, objective)
    return plan


def _child_apply(changes: list[Change], now_step: int, lead_steps: int,
                 pinned: frozenset[str] = frozenset()) -> ReplanResult:
    """FleetReplanner.apply, with the ``pinned`` drones' routes left exactly as they are.

    A pinned drone (its link is down: nothing can be uploaded to it, it flies its last mission) is taken out
    of the plan's routes for the call, so no change selects it, no ReplanAll reaches it and nobody pushes
    it; its reservations stay in the replanner's table, so the others are planned around its route. It is
    put back into the result's plan (and the replanner's) afterwards.
    """
    replanner = _child_replanner
    if replanner is None:
        raise RuntimeError("this planner process holds no replanner (the initial plan did not run here)")
    plan = replanner.plan
    held = {d: plan.routes[d] for d in pinned if d in plan.routes}
    if not held:
        return replanner.apply(changes, now_step, lead_steps)
    replanner.plan = dataclasses.replace(plan, routes={d: r for d, r in plan.routes.items() if d not in held})
    try:
        result = replanner.apply(changes, now_step, lead_steps)
    except BaseException:
        replanner.plan = plan
        raise
    restored = dataclasses.replace(result.plan, routes={**result.plan.routes, **held})
    replanner.plan = restored
    return dataclasses.replace(result, plan=restored)


class ReplannerProcess:
    """The fleet planner in a process of its own, so that a long search never holds the interpreter lock
    the event loop needs (a 1 s search in a thread stalls the loop of 100 links for a second).

    The initial fleet plan is made in that process too: the search's outcome and heuristic tables it builds
    stay warm there for the replans (on fleet100 a replanner that starts cold spends the first seconds of the
    flight rebuilding them, and an announced storm arrives before any replan finishes).
    It keeps the FleetReplanner's state between calls; after a crash it is started again from the last
    result it returned.
    """

    def __init__(self, world: World, *, horizon: int, objective: Objective) -> None:
        self._world = world
        self._plan: FleetPlan | None = None
        self._horizon = horizon
        self._objective = objective
        self._pool: ProcessPoolExecutor | None = None
        self._child_has_replanner = False
        """Whether the current planner process holds a FleetReplanner (a new process after a crash does not)."""

    def _start(self) -> ProcessPoolExecutor:
        if self._pool is None:
            self._pool = ProcessPoolExecutor(1, mp_context=multiprocessing.get_context("spawn"),
                                             initializer=_child_init)
        return self._pool

    @property
    def last_plan(self) -> FleetPlan | None:
        """The fleet plan of the last result (or the initial plan); None before the first."""
        return self._plan

    @property
    def horizon(self) -> int:
        return self._horizon

    @property
    def objective(self) -> Objective:
        return self._objective

    @property
    def pid(self) -> int | None:
        """The planner process's id while it runs (for tests and diagnostics)."""
        processes = list((getattr(self._pool, "_processes", None) or {}).values())
        return processes[0].pid if processes else None

    async def plan(self, tasks: list[DroneTask]) -> FleetPlan:
        """plan_fleet in the planner process; its replanner then starts from that plan.

        Raises:
            PlannerFailed: the process died (BrokenProcessPool) or plan_fleet raised; the process is closed.
        """
        loop = asyncio.get_running_loop()
        try:
            plan: FleetPlan = await loop.run_in_executor(self._start(), _child_plan, self._world, tasks, self._horizon,
                                                         self._objective)
        except asyncio.CancelledError:
            self.close()
            raise
        except BrokenProcessPool as exc:
            self.close()
            raise PlannerFailed(f"the planner process died during the initial plan ({exc or 'killed'})") from None
        except Exception as exc:  # whatever plan_fleet raised: the flight cannot start without a plan
            self.close()
            text = str(exc).splitlines()[0][:200] if str(exc) else ""
            raise PlannerFailed(f"the initial plan failed ({type(exc).__name__}: {text})") from None
        self._plan = plan
        self._child_has_replanner = True
        return plan

    async def _ensure_replanner(self) -> None:
        """After a crash the new process has no replanner: rebuild it from the last known state."""
        if self._child_has_replanner:
            return
        if self._plan is None:
            raise PlannerFailed("no plan to rebuild the replanner from (the initial plan has not returned)")
        await asyncio.get_running_loop().run_in_executor(self._start(), _make_child_replanner, self._world,
                                                         self._plan, self._horizon, self._objective)
        self._child_has_replanner = True

    async def apply(self, changes: list[Change], now_step: int, lead_steps: int,
                    pinned: frozenset[str] = frozenset()) -> ReplanResult:
        """FleetReplanner.apply in the planner process (raises what it raises), ``pinned`` drones untouched.

        A dead process (BrokenProcessPool) is closed here; the next call starts a new one from the last result.
        """
        loop = asyncio.get_running_loop()
        try:
            await self._ensure_replanner()
            result: ReplanResult = await loop.run_in_executor(self._start(), _child_apply, changes, now_step,
                                                              lead_steps, frozenset(pinned))
        except BrokenProcessPool:
            self.close()
            raise
        self._world, self._plan = result.world, result.plan
        return result

    def close(self) -> None:
        pool, self._pool = self._pool, None
        self._child_has_replanner = False
        if pool is not None:
            stop_pool(pool)


def stop_pool(pool: ProcessPoolExecutor) -> None:
    """Shut a planner pool down without waiting for a search in progress (its own children only)."""
    processes = list((getattr(pool, "_processes", None) or {}).values())
    pool.shutdown(wait=False, cancel_futures=True)
    for process in processes:
        if process.is_alive():
            process.terminate()
        process.join(timeout=2.0)


