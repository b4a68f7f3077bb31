"""The low-fuel rule: a drone off its plan whose replan is late is routed to the nearest pad it can reach.

A mixin of groundctl.controller.FleetController. When a drone that is off its plan (deviating, or held by the
safety rules) has less fuel than it needs to reach the nearest pad (``pad_reserve``) and still no new route,
it is held (LOITER) and a planner.FleetReplanner built from the replanner's last plan (every other
drone's route reserved) is asked, in a worker thread, to replan it from the hold: the replanner's own pad
parking sends it to the nearest pad it can reach and stay on (or to its goal if that is still within reach).
Only when no pad is reachable does it land where it is (and, with the tank nearly dry, always:
groundctl.vehicle_runtime.EMERGENCY_RESERVE_FUEL).

Why not the planner process: it runs one job at a time, and the job in it is the late one. Why not a thread:
a search holds the interpreter lock the event loop needs (on fleet100, eight pad searches in threads starve
the loop of 100 links until held drones land with empty tanks). So the rescue searches run in a
process of their own (RescuePlanner), one at a time, started at launch.
"""

from __future__ import annotations

import asyncio
import dataclasses
import math
import multiprocessing
from concurrent.futures import ProcessPoolExecutor
from concurrent.futures.process import BrokenProcessPool

from groundctl.controller_host import ControllerMixin
from groundctl.planner_process import _child_init, stop_pool
from groundctl.report import percentile
from groundctl.vehicle_runtime import EMERGENCY_RESERVE_FUEL, DroneRuntime, merge_route
from planner.fleet.plan import FleetPlan
from planner.replan.changes import Change, ReplanResult, StateChange
from planner.replan.replanner import FleetReplanner
from planner.world.autopilot import hold_burn
from planner.world.grid import World
from planner.world.route import RouteStep
from planner.world.types import WAIT, Cell, Objective

PAD_FUEL_PER_CELL = 1.5
"""Fuel assumed per cell of (Chebyshev) distance to the nearest pad when judging whether it is still in reach."""
PARK_LEAD_STEPS = 3
"""The pad route starts at least this many steps after the question (it holds meanwhile: the search and the
upload; more when they have been measured slower)."""
RESCUE_AFTER_S = 2.0
"""The rescue planner is asked only when the replanner process is down, or its job has run this long."""
PARK_TIMEOUT_S = 3.0
"""Wall time the pad search may take before the drone lands where it is instead (the landing reserve still
lands it earlier if the tank runs that low meanwhile)."""


def nearest_pad_distance(world: World, cell: Cell) -> int | None:
    """Chebyshev distance from ``cell`` to the nearest station or safe zone (None: no pads)."""
    pads = world.stations | world.safe_zones
    if not pads:
        return None
    return min(max(abs(p[0] - cell[0]), abs(p[1] - cell[1]), abs(p[2] - cell[2])) for p in pads)


def pad_reserve(world: World, cell: Cell) -> float:
    """Fuel below which a drone at ``cell`` waiting for a route is sent to a pad rather than waiting on."""
    distance = nearest_pad_distance(world, cell)
    if distance is None:
        return EMERGENCY_RESERVE_FUEL
    return EMERGENCY_RESERVE_FUEL + PAD_FUEL_PER_CELL * max(1, distance)


def park_search(world: World, plan: FleetPlan, changes: list[Change], now_step: int, horizon: int,
                objective: Objective) -> ReplanResult:
    """FleetReplanner.apply of the held drones' StateChanges against ``plan`` (runs in the rescue process)."""
    replanner = FleetReplanner(world, plan, horizon=horizon, objective=objective,
                                         validation="incremental")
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


class LowFuelMixin(ControllerMixin):
    """The low-fuel rule (state lives in FleetController)."""

    def low_fuel(self, drone: DroneRuntime, fuel: float) -> None:
        """Called every step for a drone off its plan with no new route yet (fuel above the landing reserve)."""
        cell = drone.hold_cell or drone.track.last_cell
        if drone.pad_asked or cell is None or self.replanner is None or self.replanner.last_plan is None:
            return
        if drone.upload is not None and not drone.upload.done():
            return  # a new route is on its way (under packet loss an upload takes seconds): not late yet
        busy_s = self._clock() - self.replan_started_s if self.replan_running else 0.0
        if self.planner_state == "ok" and busy_s < RESCUE_AFTER_S:
            # The replanner will answer soon: a second search now would only slow it down (2 cores; measured
            # on fleet100's storm: with the rescue searching too, the storm replan did not finish in the flight,
            # without it it came 1.4 s after the announcement).
            return
        if fuel >= pad_reserve(self.world, cell):
            return
        drone.pad_asked = True
        self._emit("safety", drone.id, f"fuel {fuel:.1f} and no new route yet: looking for the nearest pad")
        self._rescue_queue.append(drone)
        if self._rescue_task is None or self._rescue_task.done():
            self._rescue_task = asyncio.get_running_loop().create_task(self._rescue_worker())
            self._tasks.add(self._rescue_task)
            self._rescue_task.add_done_callback(self._tasks.discard)

    async def _rescue_worker(self) -> None:
        """Every drone waiting for a pad route, in one search job at a time (they are planned together)."""
        while self._rescue_queue:
            batch, self._rescue_queue = self._rescue_queue, []
            waiting = [d for d in batch if d.state != "holding" and not d.ended]
            # Held where they are, so that the pad routes can start from there.
            await asyncio.gather(*(self._hold(d, None) for d in waiting), return_exceptions=True)
            held = [d for d in batch if d.state == "holding" and d.hold_cell is not None and not d.ended]
            if held:
                await self._park(held)

    def _park_lead(self) -> int:
        """Steps the drone holds before its pad route starts: the rescue search and the upload, as measured."""
        need_s = ((percentile(self.rescue_latency_ms[-10:], 90) if self.rescue_latency_ms else 0.0)
                  + (percentile(self.upload_latency_ms[-20:], 90) if self.upload_latency_ms else 0.0)) / 1000.0
        return max(PARK_LEAD_STEPS, math.ceil(need_s / self._wall_step_s()) + 1)

    async def _park(self, drones: list[DroneRuntime]) -> None:
        world = self.guard_world()
        now = max(self.clock.step(), 0)
        prefixes: dict[str, list[RouteStep]] = {}
        changes: list[Change] = []
        for drone in drones:
            cell = Cell(*drone.hold_cell)  # type: ignore[misc]
            fuel = drone.track.last_fuel if drone.track.last_fuel is not None else 0.0
            prefix = [RouteStep(now, cell, fuel)]
            for _ in range(self._park_lead()):  # it holds while the route is planned and uploaded
                last = prefix[-1]
                burn = hold_burn(world, cell)
                prefix.append(RouteStep(last.step + 1, cell, max(0.0, round(last.fuel - burn, 9)), WAIT, (0, 0, 0),
                                        burn))
            prefixes[drone.id] = prefix
            changes.append(StateChange(drone.id, cell, prefix[-1].fuel, prefix[-1].step))
        process = self.replanner
        assert process is not None  # low_fuel asks only when there is one (it is never dropped in flight)
        plan = process.last_plan
        assert plan is not None  # low_fuel asks only once there is one (a plan is never dropped)
        if self.rescued:  # the pad routes given so far are reserved too
            plan = dataclasses.replace(plan, routes={**plan.routes, **self.rescued},
                                       parked={**plan.parked, **{d: r.end.cell for d, r in self.rescued.items()}})
        began = self._clock()
        try:
            result = await self.rescue.park(world, plan, changes, now, process.horizon, process.objective,
                                            PARK_TIMEOUT_S)
        except Exception as exc:  # a timeout, a dead process, a planner error: they must come down somewhere
            self._emit("error", None, f"pad search failed ({type(exc).__name__}: {str(exc)[:120]})")
            result = None
        took_ms = (self._clock() - began) * 1000.0
        self.rescue_latency_ms.append(took_ms)
        for drone in drones:
            self._take_rescue(drone, result, prefixes[drone.id], took_ms)

    def _take_rescue(self, drone: DroneRuntime, result: ReplanResult | None, prefix: list[RouteStep],
                     took_ms: float) -> None:
        if drone.ended or drone.state != "holding":
            return
        route = result.plan.routes.get(drone.id) if result is not None else None
        if result is None or route is None or drone.id in result.failed:
            self.land_now(drone.id, "safety", "low on fuel and no pad within reach: landing where it is")
            return
        merged = merge_route(drone.route, prefix, route)
        drone.parked = drone.id in result.plan.parked
        # Its route now comes from the rescue: the replanner's answers for it (planned from an older state)
        # are not applied, and it is pinned there (its old route stays reserved; see docs/flight.md).
        self.rescued[drone.id] = route
        drone.hold_plan = merged  # AUTO again once it is on the vehicle
        drone.hold_until = prefix[-1].step
        if drone.parked:
            self._emit("parked", drone.id, f"low on fuel: sent to pad {tuple(merged.end.cell)} "
                       f"(found in {took_ms:.0f} ms)")
        else:
            self._emit("replan", drone.id, f"low fuel: {len(merged.steps) - 1} steps to its goal "
                       f"(found in {took_ms:.0f} ms)", reason="fuel")
            self.replans_by_reason["fuel"] = self.replans_by_reason.get("fuel", 0) + 1
        drone.replans += 1
        self._start_upload(drone, merged, fresh=True)
