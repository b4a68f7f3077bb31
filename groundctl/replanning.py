"""Replanning and uploads for the flight controller: one replan job at a time in a planner process, then the
changed routes go to their vehicles (a mixin of groundctl.controller.FleetController, which owns the state).
"""

from __future__ import annotations

import asyncio
import contextlib
import math
import multiprocessing
import os
import time
from concurrent.futures import ProcessPoolExecutor
from concurrent.futures.process import BrokenProcessPool
from typing import TYPE_CHECKING, Any

from groundctl import fleet_links as links
from groundctl import mission as mission_client
from groundctl.airspace import _replan
from groundctl.errors import LinkError, MissionRejected
from groundctl.report import percentile
from groundctl.vehicle_runtime import DroneRuntime, divergence_step, merge_route, seq_for_step
from planner.route import Route
from planner.types import Cell

REPLAN_ATTEMPTS = 3
"""A replan that raises is retried this many times (the last time as ReplanAll) before its changes drop."""

MAX_LEAD_STEPS = 8
"""The adaptive lead never exceeds this (nor goes below run.lead_steps)."""
PLANNER_NICENESS = 5
"""The planner process runs at a lower priority than the ground station's loop (measured: at equal priority
on 2 cores, a long search plus the emulator starved the loop of 100 links for seconds)."""

_child_replanner: Any = None
"""The FleetReplanner living in the planner process (one per process)."""


def _child_init() -> None:
    # Background work: the event loop and the emulator must keep real time; searches take what is left.
    with contextlib.suppress(OSError, AttributeError):
        os.nice(PLANNER_NICENESS)


def _make_child_replanner(world: Any, plan: Any, horizon: int, objective: str) -> None:
    global _child_replanner
    from planner.replan import FleetReplanner

    # Incremental validation checks each replanned route against everybody else's reservations:
    # equivalent to the full check when unaffected routes are unchanged, and far faster.
    _child_replanner = FleetReplanner(world, plan, horizon=horizon, objective=objective,  # type: ignore[arg-type]
                                      validation="incremental")


def _child_plan(world: Any, tasks: list[Any], horizon: int, objective: str) -> Any:
    from planner.coordination import plan_fleet

    plan = plan_fleet(world, tasks, horizon=horizon, objective=objective)  # type: ignore[arg-type]
    _make_child_replanner(world, plan, horizon, objective)
    return plan


def _child_apply(changes: list[Any], now_step: int, lead_steps: int) -> Any:
    return _child_replanner.apply(changes, now_step, lead_steps)


class ReplannerProcess:
    """The fleet planner in a process of its own, so that a long search never holds the interpreter lock
    the event loop needs (measured: a 1 s search in a thread stalled the loop of 100 links for a second).

    The initial fleet plan is made in that process too: the search's outcome and heuristic tables it builds
    stay warm there for the replans (measured on fleet100: a replanner that started cold spent the first
    seconds of the flight rebuilding them, and an announced storm arrived before any replan finished).
    It keeps the FleetReplanner's state between calls; after a crash it is started again from the last
    result it returned.
    """

    def __init__(self, world: Any, *, horizon: int, objective: str) -> None:
        self._world = world
        self._plan: Any = None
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

    async def plan(self, tasks: list[Any]) -> Any:
        """plan_fleet in the planner process; its replanner then starts from that plan."""
        loop = asyncio.get_running_loop()
        self._plan = await loop.run_in_executor(self._start(), _child_plan, self._world, tasks, self._horizon,
                                                self._objective)
        self._child_has_replanner = True
        return self._plan

    async def _ensure_replanner(self) -> None:
        """After a crash the new process has no replanner: rebuild it from the last known state."""
        if self._child_has_replanner:
            return
        await asyncio.get_running_loop().run_in_executor(self._start(), _make_child_replanner, self._world,
                                                         self._plan, self._horizon, self._objective)
        self._child_has_replanner = True

    async def apply(self, changes: list[Any], now_step: int, lead_steps: int) -> Any:
        """FleetReplanner.apply in the planner process (raises what it raises)."""
        loop = asyncio.get_running_loop()
        try:
            await self._ensure_replanner()
            result = await loop.run_in_executor(self._start(), _child_apply, changes, now_step, lead_steps)
        except BrokenProcessPool:
            self.close()
            raise
        self._world, self._plan = result.world, result.plan
        return result

    def close(self) -> None:
        pool, self._pool = self._pool, None
        self._child_has_replanner = False
        if pool is None:
            return
        processes = list((getattr(pool, "_processes", None) or {}).values())
        pool.shutdown(wait=False, cancel_futures=True)
        for process in processes:  # only our own planner child; a search in progress is not waited for
            if process.is_alive():
                process.terminate()
            process.join(timeout=2.0)


class ReplanningMixin:
    """The replan worker, the application of its results and the uploads (state lives in FleetController)."""

    if TYPE_CHECKING:  # provided by FleetController
        def __getattr__(self, name: str) -> Any: ...

    def effective_lead(self) -> int:
        """The lead used for replans: run.lead_steps, or more when replanning plus uploading has been slower.

        A route may change only after the vehicle can have it: the lead must cover the replan and the
        upload. The recent p90 of both (in steps, plus one for the step in progress) raises it when needed.
        """
        recent = self.replan_latency_ms[-20:]
        uploads = self.upload_latency_ms[-20:]
        if not recent and not uploads:
            return self.lead
        need_s = ((percentile(recent, 90) if recent else 0.0) + (percentile(uploads, 90) if uploads else 0.0)) / 1000.0
        # Capped: a prediction much longer than that drifts (holds burning fuel, stale items); a late upload
        # is caught by the deviation check anyway.
        return max(self.lead, min(MAX_LEAD_STEPS, math.ceil(need_s / self._wall_step_s()) + 1))

    # --- replanning ------------------------------------------------------------------------------------

    async def _replan_worker(self) -> None:
        while True:
            await self._replan_wakeup.wait()
            self._replan_wakeup.clear()
            deviating = any(d.deviation is not None and not d.deviation_sent for d in self.drones.values())
            if not (self._changes or deviating) or self.paused or self.replanner is None:
                continue
            # A breath (a quarter step) so the battery reading of a deviating step and the other reports of
            # this step join the same job.
            await asyncio.sleep(min(0.05, self._wall_step_s() / 4))
            now = max(self.clock.step(), 0)
            batch, self._changes = self._changes, []
            changes = [c for _, c, _ in batch]
            # Deviating drones are predicted in the world as this job will leave it (a closure just
            # reported is where the vehicle holds).
            preview = self.airspace.preview(changes)
            changes += [d.state_change(self, now, preview) for d in self.drones.values() if d.deviation is not None]
            changes = [c for c in changes if c is not None]
            began = time.perf_counter()
            try:
                result = await self.replanner.apply(changes, now, self.effective_lead())
            except Exception as exc:  # a planner bug must not crash the flight: report it, try again
                self._replan_failed(batch, exc)
                continue
            self._replan_failures = 0
            self.replan_latency_ms.append((time.perf_counter() - began) * 1000.0)
            self._apply_result(result, batch, now)

    def _replan_failed(self, batch: list[tuple[str, object, str]], exc: Exception) -> None:
        """Keep what was learnt for the next attempt (a step later, deviations re-predicted); give up after 3."""
        self._replan_failures += 1
        text = str(exc)[:200]
        for drone in self.drones.values():
            if drone.deviation is not None:
                drone.deviation_sent = False
        if self._replan_failures <= REPLAN_ATTEMPTS:
            self._emit("error", None, f"replan failed ({type(exc).__name__}: {text}); retrying")
            self._changes = batch + self._changes
            if self._replan_failures == REPLAN_ATTEMPTS:  # last try: replan everybody from where they are
                self._changes.append(("replan", _replan().ReplanAll(), "retry after a failed replan"))
            loop = asyncio.get_running_loop()
            loop.call_later(self._wall_step_s(), self._replan_wakeup.set)
        else:
            self._replan_failures = 0
            self._emit("error", None, f"replan failed {REPLAN_ATTEMPTS + 1} times, changes dropped: {text}")

    def _apply_result(self, result: object, batch: list[tuple[str, object, str]], now: int) -> None:
        self.airspace.adopt(result.world)  # type: ignore[attr-defined]
        why = "; ".join(text for _, _, text in batch if text)[:160]
        if not result.replanned and why:  # type: ignore[attr-defined]
            self._emit("airspace", None, f"learnt, no route affected: {why}")
        for drone_id, reason in result.replanned.items():  # type: ignore[attr-defined]
            drone = self.drones.get(drone_id)
            new = result.plan.routes.get(drone_id)  # type: ignore[attr-defined]
            if drone is None or new is None or drone.ended:
                continue
            prefix = drone.take_prefix(new.start.step)
            merged = merge_route(drone.route, prefix, new)
            self.replans_by_reason[reason] = self.replans_by_reason.get(reason, 0) + 1
            drone.replans += 1
            goal = result.plan.goals.get(drone_id)  # type: ignore[attr-defined]
            if goal is not None:
                drone.goal = Cell(*goal)
            drone.parked = drone_id in result.plan.parked  # type: ignore[attr-defined]
            if reason in ("traffic", "conflict"):
                what = "traffic" if reason == "traffic" else "a higher-priority drone's new route"
                self._emit("conflict", drone_id, f"predicted conflict with {what}; rerouted")
            self._emit("replan", drone_id, f"{reason}: {len(merged.steps) - 1} steps to "
                       f"{tuple(merged.end.cell)}" + (f" ({why})" if why and reason != "deviation" else ""),
                       reason=reason, from_step=new.start.step)
            if drone_id in result.parked:  # type: ignore[attr-defined]
                self._emit("parked", drone_id, f"cannot reach its goal: sent to pad {tuple(merged.end.cell)}")
            # After a deviation the old mission is flown along the predicted prefix: the new route only
            # differs from what the vehicle does from the end of that prefix on.
            self._diverge[id(merged)] = prefix[-1].step if prefix else None
            self._start_upload(drone, merged, fresh=reason == "deviation")
        for drone_id, infeasible in result.failed.items():  # type: ignore[attr-defined]
            drone = self.drones.get(drone_id)
            if drone is None or drone.ended:
                continue
            if drone_id not in result.replanned:  # type: ignore[attr-defined]
                # e.g. a goal change for a drone that lands before it could take effect: it flies on.
                self._emit("info", drone_id, f"change not applied ({infeasible.reason}: {infeasible.detail})")
                continue
            self._emit("failed", drone_id, f"no safe route ({infeasible.reason}: {infeasible.detail}): "
                       "landing where it is")
            self.land(drone_id)

    def _start_upload(self, drone: DroneRuntime, route: Route, fresh: bool = False) -> None:
        """Upload ``route`` now, or right after the upload in flight (a newer plan supersedes a queued one).

        An upload in flight is not cancelled: under packet loss an upload takes seconds, and cancelling it
        for every newer plan could starve the vehicle of any new mission at all. Only a replan after a
        deviation (``fresh``) cancels it: the plan in flight starts from where the vehicle is not.
        """
        drone.route = route
        if drone.upload is not None and not drone.upload.done():
            if not fresh:
                drone.queued = route
                return
            drone.upload.cancel()  # it deviated: the plan in flight starts from where it is not
        drone.queued = None
        drone.upload = asyncio.get_running_loop().create_task(self._upload_then_next(drone, route))

    async def _upload_then_next(self, drone: DroneRuntime, route: Route) -> None:
        await self._upload(drone, route)
        while drone.queued is not None and not drone.ended:
            route, drone.queued = drone.queued, None
            await self._upload(drone, route)

    async def _upload(self, drone: DroneRuntime, route: Route, initial: bool = False) -> None:
        items = mission_client.route_to_items(route, self.world.frame, step_s=self.step_s)
        previous = drone.flying
        began = time.perf_counter()
        try:
            if initial:
                drone.state = "uploading"
            await links.upload(drone, items)
            if not initial:
                seq = seq_for_step(route, self.clock.step() + 1, len(items))
                await links.set_current(drone, seq)
        except asyncio.CancelledError:
            raise
        except (LinkError, MissionRejected) as exc:
            self._emit("error", drone.id, f"upload failed: {exc}")
            drone.unsent = route
            if initial:
                drone.state, drone.ended = "failed", True
            return
        took_ms = (time.perf_counter() - began) * 1000.0
        # The initial uploads count too: they measure the link (loss, latency) before the first replan.
        self.upload_latency_ms.append(took_ms)
        drone.flying = route
        drone.unsent = None
        drone.deviation = None
        late = 0
        if previous is not None and not initial:
            landed_at = self.clock.step()
            diverge = self._diverge.pop(id(route), None) or divergence_step(previous, route)
            if diverge is not None and landed_at >= diverge:
                late = landed_at - diverge + 1
                self.stale_steps += late
        self._emit("upload", drone.id, f"{len(items)} items in {took_ms:.0f} ms"
                   + (f", {late} step(s) late" if late else ""), items=len(items), late_steps=late, ms=round(took_ms))
