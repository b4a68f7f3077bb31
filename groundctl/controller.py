"""The flight controller: plan, upload, launch, then every step track, learn, replan and re-upload.

One asyncio loop does all I/O; planning runs in a worker thread. Per-drone bookkeeping lives in
groundctl.vehicle_runtime, the pure parts in tracking, airspace, missionclock and report (docs/flight.md).
"""

from __future__ import annotations

import asyncio
import contextlib
import math
import statistics
import time
from collections.abc import Callable, Sequence
from pathlib import Path

from groundctl import bringup, commands, mission as mission_client
from groundctl.airspace import Airspace, _replan
from groundctl.errors import CommandFailed, GroundctlError, LinkError, MissionRejected
from groundctl.eventlog import EventLog
from groundctl.fleet_state import EventRecord, FleetSnapshot
from groundctl.missionclock import TelemetryClock, WallClock
from groundctl.report import FlightReport, percentile, write_report
from groundctl.tlog import TlogWriter
from groundctl import vehicle_runtime as runtime
from groundctl.vehicle_runtime import DroneRuntime, build_report, divergence_step, merge_route, seq_for_step
from planner.mission_model import Mission
from planner.route import Route, RouteStep
from planner.types import Cell

LAUNCH_MARGIN_S = 2.0
"""T0 lies this much wall time (at least) after the uploads: arming and AUTO must fit before it."""
LAUNCH_MARGIN_PER_LOSS_S = 15.0
"""Extra margin per unit of packet loss (20% loss: 3 s more), for the command retries."""
LAUNCH_ATTEMPTS = 3
REPLAN_ATTEMPTS = 3
"""A replan that raises is retried this many times (the last time as ReplanAll) before its changes drop."""
FINISH_GRACE_STEPS = 6
"""A lost drone is given up (its end unknown) this many steps after its plan says it lands."""


class FleetController:
    """Flies one mission; implements groundctl.fleet_state.OperatorCommands for the front ends."""

    def __init__(self, mission: Mission, *, out_dir: Path, rate: float | None = None,
                 lead_steps: int | None = None, loss: float = 0.0, clock: Callable[[], float] = time.monotonic,
                 timeout_s: float | None = None, emulator_args: Sequence[str] = (), boot_s: float | None = None
                 ) -> None:
        self.mission = mission
        self.out_dir = Path(out_dir)
        self.rate = rate if rate is not None else mission.options.rate
        self.lead = lead_steps if lead_steps is not None else mission.options.lead_steps
        self.loss = loss
        self.timeout_s = timeout_s if timeout_s is not None else 1800.0
        self.emulator_args = tuple(emulator_args)
        self.boot_s = boot_s
        self._clock = clock
        self.step_s = mission.options.step_s
        self.world = mission.world
        self.use_emulator = any(d.endpoint is None for d in mission.drones)
        self.clock: TelemetryClock | WallClock = (TelemetryClock(self.step_s, self.rate, clock) if self.use_emulator
                                                  else WallClock(self.step_s, clock))
        self.airspace = Airspace(mission)
        self.drones: dict[str, DroneRuntime] = {}
        self.events = EventLog(None, clock)
        self._snapshot_listeners: list[Callable[[FleetSnapshot], None]] = []
        self._event_listeners: list[Callable[[EventRecord], None]] = []
        self.replanner: object | None = None
        self._changes: list[tuple[str, object, str]] = []
        self._replan_wakeup = asyncio.Event()
        self._stop = asyncio.Event()
        self._land_all = False
        self.paused = False
        self.finished = False
        self.step = -1
        self.initial_planning_ms = 0.0
        self.replan_latency_ms: list[float] = []
        self._replan_failures = 0
        self._diverge: dict[int, int | None] = {}
        self.upload_latency_ms: list[float] = []
        self.replans_by_reason: dict[str, int] = {}
        self.lag_ms: list[float] = []
        self.stale_steps = 0
        self.referee: dict[str, object] | None = None
        self._emulator: object | None = None
        self._tlog: TlogWriter | None = None
        self._started_s = clock()
        self._tasks: set[asyncio.Task[object]] = set()
        self._message = ""

    # --- front-end API ---------------------------------------------------------------------------------

    def add_listener(self, on_event: Callable[[EventRecord], None],
                     on_snapshot: Callable[[FleetSnapshot], None] | None = None) -> None:
        self._event_listeners.append(on_event)
        self.events.add_listener(on_event)
        if on_snapshot is not None:
            self._snapshot_listeners.append(on_snapshot)

    def snapshot(self) -> FleetSnapshot:
        from groundctl.vehicle_runtime import make_snapshot
        return make_snapshot(self)

    def pause(self) -> None:
        self.paused = True
        self._spawn(self._all(lambda d: runtime.set_mode(d, "LOITER")), "pause")
        self._emit("operator", None, "pause: every drone holds (LOITER)")

    def resume(self) -> None:
        self.paused = False
        # They held while paused: every flying drone is replanned from where it was last seen (a deviation
        # each, so the prediction covers the steps until the new route is on board).
        for drone in self.drones.values():
            track = drone.track
            if drone.state == "flying" and track.last_cell is not None and track.last_step is not None:
                drone.deviation = RouteStep(track.last_step, track.last_cell, track.last_fuel or 0.0)
                drone.deviation_sent = False
                drone.deviation_seq = drone.telemetry.mission_seq
        self._spawn(self._all(lambda d: runtime.set_mode(d, "AUTO")), "resume")
        self._emit("operator", None, "resume: AUTO again, replanning from where they are")
        self._replan_wakeup.set()

    def replan_all(self) -> None:
        self._changes.append(("operator", _replan().ReplanAll(), "operator asked to replan all"))
        self._replan_wakeup.set()

    def reassign_goal(self, drone_id: str, goal: Cell) -> str | None:
        drone = self.drones.get(drone_id)
        if drone is None:
            return f"unknown drone {drone_id!r}"
        if not self.world.in_bounds(goal):
            return f"goal {tuple(goal)} is outside the {'x'.join(map(str, self.world.size))} grid"
        if not self.airspace.world.is_open(Cell(*goal), max(self.step, 0)):
            return f"goal {tuple(goal)} is an obstacle or closed"
        if drone.ended:
            return f"{drone_id} has already {drone.state}"
        self._changes.append(("goal", _replan().GoalChange(drone_id, Cell(*goal)), f"operator: goal {tuple(goal)}"))
        self._replan_wakeup.set()
        return None

    def land(self, drone_id: str) -> None:
        drone = self.drones.get(drone_id)
        if drone is not None:
            self._spawn(commands.land(drone.link), f"land {drone_id}")
            drone.state = "landing"
            self._emit("operator", drone_id, "land now")

    def shutdown(self, land_all: bool) -> None:
        self._land_all = land_all
        self._message = "shut down by the operator" + (" (landing every drone)" if land_all else "")
        self._stop.set()

    # --- the flight ------------------------------------------------------------------------------------

    async def run(self) -> FlightReport:
        """The whole flight; returns the report when every drone is done, at shutdown or at the timeout."""
        self.out_dir.mkdir(parents=True, exist_ok=True)
        self.events = EventLog(self.out_dir / "events.jsonl", self._clock)
        for listener in self._event_listeners:
            self.events.add_listener(listener)
        self._tlog = TlogWriter(self.out_dir / "flight.tlog")
        self._started_s = self._clock()
        timed_out = False
        try:
            async with asyncio.timeout(self.timeout_s):
                await self._connect()
                await self._plan()
                await self._launch()
        except TimeoutError:
            timed_out = True
            self._message = f"flight timed out after {self.timeout_s:.0f} s wall time"
            self._emit("error", None, self._message)
        except (GroundctlError, OSError, ValueError) as exc:
            self._message = f"flight aborted: {exc}"
            self._emit("error", None, self._message)
        finally:
            await self._teardown()
        report = build_report(self, timed_out)
        write_report(self.out_dir / "report.json", report)
        self._emit("finish", None, f"report written; exit code {report.exit_code()}")
        self.events.close()
        return report

    async def _connect(self) -> None:
        from groundctl.vehicle_runtime import open_links
        await open_links(self)

    async def _plan(self) -> None:
        from planner.coordination import DroneTask, plan_fleet

        options = self.mission.options
        # A vehicle that did not come up stays on the ground: it takes no airspace.
        tasks = [DroneTask(d.id, d.start, d.goal, d.start_step) for d in self.mission.drones
                 if not self.drones[d.id].ended]
        began = time.perf_counter()
        plan = await asyncio.to_thread(plan_fleet, self.world, tasks, horizon=options.horizon,
                                       objective=options.objective)
        self.initial_planning_ms = (time.perf_counter() - began) * 1000.0
        try:
            replan = _replan()
        except ImportError:
            self._emit("error", None, "planner.replan is not available: flying the initial plan without replans")
        else:
            # Incremental validation checks each replanned route against everybody else's reservations:
            # equivalent to the full check when unaffected routes are unchanged, and far faster.
            self.replanner = replan.FleetReplanner(self.world, plan, horizon=options.horizon,
                                                   objective=options.objective, validation="incremental")
        for drone in self.drones.values():
            if drone.ended:
                continue
            route = plan.routes.get(drone.id)
            independent = plan.independent.get(drone.id)
            drone.optimal = independent
            drone.planning_ms = plan.planning_ms.get(drone.id, 0.0)
            if route is None:
                reason = plan.infeasible.get(drone.id)
                drone.state = "failed"
                drone.ended = True
                self._emit("failed", drone.id, f"no route: {reason.reason if reason else 'unknown'}")
                continue
            drone.route = route
            drone.parked = drone.id in plan.parked
            self._emit("plan", drone.id, f"{route.length} steps, fuel {route.fuel_burned:.1f}"
                       + (f", parked at {tuple(route.end.cell)}" if drone.parked else ""),
                       steps=route.length, fuel=route.fuel_burned)
        self._emit("plan", None, f"fleet planned in {self.initial_planning_ms:.0f} ms "
                   f"({plan.conflicts_resolved} conflicts resolved)")

    async def _launch(self) -> None:
        """Upload every route, fix T0, then fly: the step loop runs while the vehicles take off."""
        flying = [d for d in self.drones.values() if d.route is not None and not d.ended]
        await asyncio.gather(*(self._prepare(d) for d in flying))
        # Arming and AUTO are a few command round trips per vehicle; each lost datagram costs a 1 s retry.
        margin_s = LAUNCH_MARGIN_S + LAUNCH_MARGIN_PER_LOSS_S * self.loss
        if isinstance(self.clock, TelemetryClock):
            t0 = self.clock.emulator_step() + max(3, math.ceil(margin_s * self.rate / self.step_s))
            await self._set_t0(t0)
            self.clock.set_t0(t0)
        else:
            self.clock.start_at(self._clock() + margin_s + 2.0)
        self._emit("launch", None, f"mission step 0 in {-self.clock.step()} steps")
        loop = asyncio.get_running_loop()
        fly = loop.create_task(self._fly())
        try:
            await asyncio.gather(*(self._takeoff(d) for d in flying if d.flying is not None))
            await fly
        finally:
            if not fly.done():
                fly.cancel()
                with contextlib.suppress(asyncio.CancelledError):
                    await fly

    async def _prepare(self, drone: DroneRuntime) -> None:
        try:
            await runtime.start_streams(self, drone)
        except (LinkError, GroundctlError) as exc:
            self._emit("error", drone.id, f"telemetry streams not confirmed: {exc}")
        await self._upload(drone, drone.route, initial=True)  # type: ignore[arg-type]

    async def _set_t0(self, t0: int) -> None:
        """PARAM_SET SIM_T0 on every vehicle at once (it applies to the whole world; the first answer wins)."""
        async def one(drone: DroneRuntime) -> bool:
            try:
                await commands.param_set(drone.link, "SIM_T0", float(t0))
                return True
            except (LinkError, GroundctlError):
                return False

        pending = {asyncio.ensure_future(one(d)) for d in self.drones.values() if not d.ended}
        try:
            while pending:
                done, pending = await asyncio.wait(pending, return_when=asyncio.FIRST_COMPLETED)
                if any(task.result() for task in done):
                    return
        finally:
            for task in pending:
                task.cancel()
        raise GroundctlError("no vehicle accepted SIM_T0")

    async def _takeoff(self, drone: DroneRuntime) -> None:
        route = drone.route
        assert route is not None
        alt_m = self.world.frame.cell_to_local_m(route.start.cell)[2]
        speed = self.world.frame.cell_m / self.step_s
        drone.state = "takeoff"
        for attempt in range(1, LAUNCH_ATTEMPTS + 1):
            try:
                if drone.spec.endpoint is None:
                    # The emulator takes off by item 1 when AUTO comes while armed on the ground: no hovering
                    # in GUIDED (burning fuel the plan does not know of) between takeoff and AUTO.
                    await runtime.set_mode(drone, "GUIDED")
                    await runtime.arm(drone)
                else:
                    await bringup.launch(drone.link, drone.telemetry, alt_m)
                    if isinstance(self.clock, WallClock):
                        await asyncio.sleep(max(0.0, self.clock.wall_time_of_step(0) - self._clock()))
                await runtime.set_mode(drone, "AUTO")
                drone.state = "flying"
                self._spawn(runtime.change_speed(drone, speed), f"{drone.id} speed")
                if self.clock.step() > route.start.step:
                    self._emit("launch", drone.id, f"in AUTO late, at step {self.clock.step()}")
                return
            except (LinkError, CommandFailed) as exc:
                self._emit("error", drone.id, f"launch attempt {attempt} failed: {exc}")
        drone.state = "failed"
        drone.ended = True
        drone.status = "failed"
        self._emit("failed", drone.id, "could not be launched")

    async def _fly(self) -> None:
        worker = asyncio.get_running_loop().create_task(self._replan_worker())
        try:
            now = self.clock.step()
            last = min(now, 0) - 1  # events known at step 0 count even if the loop starts late
            while not self._stop.is_set():
                now = self.clock.step()
                if now > last:
                    began = self._clock()
                    for step in range(last + 1, now + 1):
                        self._on_step(step)
                    last = now
                    self._record_lag(now, began)
                    if now >= 0 and self._all_done(now):
                        break
                with contextlib.suppress(TimeoutError):
                    await asyncio.wait_for(self._stop.wait(), self._wall_step_s() / 4)
        finally:
            worker.cancel()
            with contextlib.suppress(asyncio.CancelledError):
                await worker
        if self._land_all:
            await self._all(lambda d: commands.land(d.link))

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
        return max(self.lead, math.ceil(need_s / self._wall_step_s()) + 1)

    def _wall_step_s(self) -> float:
        return self.step_s / self.rate if isinstance(self.clock, TelemetryClock) else self.step_s

    def _record_lag(self, step: int, processed_s: float) -> None:
        if isinstance(self.clock, TelemetryClock):
            into_step_s = (self.clock.time_s() / self.step_s - step) * self._wall_step_s()
            self.lag_ms.append(max(0.0, into_step_s) * 1000.0)

    def _on_step(self, step: int) -> None:
        self.step = step
        for event in self.airspace.events_due(step):
            self._emit("airspace", event.drone, f"announced {event.kind} for step {event.step}"
                       + (f" (cells {len(event.cells)})" if event.cells else ""))
        for drone in self.drones.values():
            drone.on_step(self, step)
        self._changes.extend(self.airspace.take_changes())
        if self._changes and not self.paused:
            self._replan_wakeup.set()
        snap = self.snapshot()
        for listener in self._snapshot_listeners:
            listener(snap)

    def _all_done(self, step: int) -> bool:
        pending = [d for d in self.drones.values() if not d.ended]
        for drone in pending:
            if not drone.link.is_up and drone.route is not None and step > drone.route.end.step + FINISH_GRACE_STEPS:
                drone.state = "lost"
                drone.ended = True
                self._emit("link-lost", drone.id, "given up: silent past its planned landing")
        return all(d.ended for d in self.drones.values())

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
                result = await asyncio.to_thread(self.replanner.apply, changes, now,  # type: ignore[attr-defined]
                                                 self.effective_lead())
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
            if drone is not None and not drone.ended:
                self._emit("failed", drone_id, f"no safe route ({infeasible.reason}): landing where it is")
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
            await runtime.upload(drone, items)
            if not initial:
                seq = seq_for_step(route, self.clock.step() + 1, len(items))
                await runtime.set_current(drone, seq)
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

    # --- helpers ---------------------------------------------------------------------------------------

    def _emit(self, kind: str, drone: str | None, message: str, **data: object) -> None:
        self.events.emit(max(self.step, -1), kind, drone, message, **data)

    def _spawn(self, coro: object, what: str) -> None:
        async def guarded() -> None:
            try:
                await coro  # type: ignore[misc]
            except (GroundctlError, OSError) as exc:
                self._emit("error", None, f"{what}: {exc}")

        task = asyncio.get_running_loop().create_task(guarded())
        self._tasks.add(task)  # type: ignore[arg-type]
        task.add_done_callback(self._tasks.discard)  # type: ignore[arg-type]

    async def _all(self, action: Callable[[DroneRuntime], object]) -> None:
        results = await asyncio.gather(*(action(d) for d in self.drones.values() if not d.ended),  # type: ignore[misc]
                                       return_exceptions=True)
        for result in results:
            if isinstance(result, BaseException) and not isinstance(result, GroundctlError):
                raise result

    async def _teardown(self) -> None:
        from groundctl.vehicle_runtime import close_links
        self.finished = True
        for task in list(self._tasks):
            task.cancel()
        for drone in self.drones.values():
            if drone.upload is not None and not drone.upload.done():
                drone.upload.cancel()
        self.referee = await close_links(self)
        if self._tlog is not None:
            self._tlog.close()
        snap = self.snapshot()
        for listener in self._snapshot_listeners:
            listener(snap)

    def loop_figures(self) -> dict[str, float]:
        """Lag behind the emulator per step (p50/p95 ms), stale-plan steps, replan latency."""
        lag = self.lag_ms
        return {"lag_p50_ms": round(statistics.median(lag), 3) if lag else 0.0,
                "lag_p95_ms": round(percentile(lag, 95), 3), "stale_plan_steps": float(self.stale_steps),
                "replan_p50_ms": round(statistics.median(self.replan_latency_ms), 3) if self.replan_latency_ms else 0.0,
                "replan_p95_ms": round(percentile(self.replan_latency_ms, 95), 3)}

