"""The flight controller: plan, upload, launch, then every step track, learn, replan and re-upload.

One asyncio loop does all I/O; planning runs in a worker thread. Replans and uploads are in
groundctl.replanning, per-drone bookkeeping in groundctl.vehicle_runtime, links in groundctl.fleet_links, the
pure parts in tracking, airspace, missionclock and report (docs/flight.md).
"""

from __future__ import annotations

import asyncio
import contextlib
import math
import statistics
import time
from collections.abc import Awaitable, Callable, Mapping, Sequence
from pathlib import Path

from groundctl import commands
from groundctl import fleet_links as links
from groundctl.airspace import Airspace, PendingChange
from groundctl.ardupilot_flight import ArdupilotFleet, sitl_options
from groundctl.deviation import DeviationPolicy, GridDeviation
from groundctl.drone_life import Phase
from groundctl.errors import GroundctlError
from groundctl.event_recorder import EventRecorder
from groundctl.fleet_state import EventRecord, FleetSnapshot
from groundctl.guard import GuardMixin
from groundctl.launch import LAUNCH_ATTEMPTS, LaunchMixin  # noqa: F401  (re-exported)
from groundctl.low_fuel import LowFuelMixin, RescuePlanner
from groundctl.missionclock import MissionClock, MissionClockError, TelemetryClock, VehicleClock, WallClock
from groundctl.operator_commands import OperatorMixin
from groundctl.planner_process import PlannerFailed, ReplannerProcess
from groundctl.replanning import ReplanningMixin
from groundctl.report import FlightReport, build_report, percentile, write_report
from groundctl.tlog import TlogWriter
from groundctl.vehicle_runtime import DroneRuntime
from planner.fleet.coordination import DroneTask
from planner.missionfile.model import Mission
from planner.world.grid import Closure, World
from planner.world.route import Route

LAUNCH_MARGIN_S = 2.0
"""T0 lies this much wall time (at least) after the uploads: arming and AUTO must fit before it."""
LAUNCH_MARGIN_PER_LOSS_S = 15.0
"""Extra margin per unit of packet loss (20% loss: 3 s more), for the command retries."""
LAUNCH_ROUND_TRIPS = 6
"""Round trips between T0 being fixed and a vehicle in AUTO (SIM_T0, GUIDED, arm, AUTO, and two spare), each
at the worst measured round trip of the fleet (300 ms latency each way: 3.6 s more)."""
FINISH_GRACE_STEPS = 6
"""A lost drone is given up (its end unknown) this many steps after its plan says it lands."""


class FleetController(ReplanningMixin, GuardMixin, LowFuelMixin, LaunchMixin, OperatorMixin):
    """Flies one mission; implements groundctl.fleet_state.OperatorCommands for the front ends."""

    def __init__(self, mission: Mission, *, out_dir: Path, rate: float | None = None,
                 lead_steps: int | None = None, loss: float = 0.0, clock: Callable[[], float] = time.monotonic,
                 timeout_s: float | None = None, emulator_args: Sequence[str] = (), boot_s: float | None = None,
                 deviation: DeviationPolicy | None = None, mission_clock: MissionClock | None = None,
                 signing_keys: Mapping[str, bytes] | None = None, sitl_binary: str | None = None,
                 sitl_speedup: float | None = None) -> None:
        """Args (besides the mission and the command line's options):
            clock: the ground station's monotonic clock (seconds); tests pass a fake one.
            deviation: the deviation judgement (default `GridDeviation`, the emulator's cell-per-step world).
            mission_clock: the mission-time source (default: the emulator's time_boot_ms when the mission names
                no endpoints, else the vehicles' own clocks, groundctl.missionclock.VehicleClock).
            sitl_binary, sitl_speedup: start ArduCopter SITL instances (``fly --ardupilot``, ``--speedup``).
        """
        self.out_dir = Path(out_dir)
        sitl = sitl_options(mission, sitl_binary, sitl_speedup)
        self.ardupilot: ArdupilotFleet | None = None
        """Real ArduPilot vehicles (started here when the mission or ``fly`` names a SITL binary)."""
        if sitl is not None or all(d.endpoint is not None for d in mission.drones):
            self.ardupilot = ArdupilotFleet(mission, sitl, self.out_dir)
            mission = self.ardupilot.with_endpoints(mission)
        self.mission = mission
        self.rate = rate if rate is not None else mission.options.rate
        self.lead = lead_steps if lead_steps is not None else mission.options.lead_steps
        self.loss = loss
        self.timeout_s = timeout_s if timeout_s is not None else 1800.0
        self.emulator_args = tuple(emulator_args)
        self.boot_s = boot_s
        self.signing_keys: Mapping[str, bytes] = dict(signing_keys or {})
        """Drone id (or ``*``) -> MAVLink 2 signing key (groundctl.signing); empty: unsigned links."""
        self._clock = clock
        self.step_s = mission.options.step_s
        self.world = mission.world
        self.use_emulator = any(d.endpoint is None for d in mission.drones)
        self.clock: MissionClock = mission_clock or (
            TelemetryClock(self.step_s, self.rate, clock) if self.use_emulator
            else VehicleClock(self.step_s, self.ardupilot.given_speedup() if self.ardupilot else None, clock))
        self.deviation_policy: DeviationPolicy = deviation or GridDeviation()
        self.airspace = Airspace(mission)
        self.drones: dict[str, DroneRuntime] = {}
        self.events = EventRecorder(None, clock)
        self._snapshot_listeners: list[Callable[[FleetSnapshot], None]] = []
        self._event_listeners: list[Callable[[EventRecord], None]] = []
        self.replanner: ReplannerProcess | None = None
        self._changes: list[PendingChange] = []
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
        self._deferred: list[PendingChange] = []
        """Changes kept back for drones whose link is down (goal changes), handed over when they rejoin."""
        self.replan_running = False
        self.replan_started_s = 0.0
        """A replan job is in the planner process now."""
        self.planner_state = "ok"
        """ok, restarting (its process died; the next job starts a new one), down (failed again and again)."""
        self.known_closures: list[Closure] = []
        """Every closure learnt (announced, reported), applied by the replanner or not: the guard's world."""
        self._guard_cache: tuple[tuple[int, int], World] | None = None
        self.rescue = RescuePlanner()
        """The low-fuel rule's own planner process (groundctl.low_fuel)."""
        self.rescued: dict[str, Route] = {}
        """Drones sent to a pad (or their goal) by the low-fuel rule: their route from the rescue planner."""
        self.rescue_latency_ms: list[float] = []
        self._rescue_queue: list[DroneRuntime] = []
        self._rescue_task: asyncio.Task[None] | None = None
        self.command_latency_ms: list[float] = []
        """Round trips of mode commands (launch, holds): how early a safety hold must be sent."""

    # --- the flight ------------------------------------------------------------------------------------

    async def run(self) -> FlightReport:
        """The whole flight; returns the report when every drone is done, at shutdown or at the timeout."""
        self.out_dir.mkdir(parents=True, exist_ok=True)
        self.events = EventRecorder(self.out_dir / "events.jsonl", self._clock)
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
        except (GroundctlError, MissionClockError, OSError, ValueError) as exc:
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
        await links.open_links(self)

    async def _plan(self) -> None:
        options = self.mission.options
        # A vehicle that did not come up stays on the ground: it takes no airspace.
        tasks = [DroneTask(d.id, d.start, d.goal, d.start_step) for d in self.mission.drones
                 if not self.drones[d.id].ended]
        began = self._clock()
        # Planned in the replanner's own process, which keeps the search tables warm for the replans.
        self.replanner = ReplannerProcess(self.world, horizon=options.horizon, objective=options.objective)
        try:
            plan = await self.replanner.plan(tasks)
        except PlannerFailed:
            self.replanner = None
            self._not_launched()
            raise
        self.initial_planning_ms = (self._clock() - began) * 1000.0
        for drone in self.drones.values():
            if drone.ended:
                continue
            route = plan.routes.get(drone.id)
            independent = plan.independent.get(drone.id)
            drone.optimal = independent
            drone.planning_ms = plan.planning_ms.get(drone.id, 0.0)
            if route is None:
                reason = plan.infeasible.get(drone.id)
                drone.life.to(Phase.FAILED)
                self._emit("failed", drone.id, f"no route: {reason.reason if reason else 'unknown'}")
                continue
            drone.route = route
            drone.parked = drone.id in plan.parked
            self._emit("plan", drone.id, f"{route.length} steps, fuel {route.fuel_burned:.1f}"
                       + (f", parked at {tuple(route.end.cell)}" if drone.parked else ""),
                       steps=route.length, fuel=route.fuel_burned)
        self._emit("plan", None, f"fleet planned in {self.initial_planning_ms:.0f} ms "
                   f"({plan.conflicts_resolved} conflicts resolved)")

    def _not_launched(self) -> None:
        """No plan: every vehicle stays on the ground, disarmed (nothing was uploaded or armed)."""
        for drone in self.drones.values():
            if not drone.ended:
                drone.life.to(Phase.NOT_LAUNCHED)

    async def _launch(self) -> None:
        """Upload every route, fix T0, then fly: the step loop runs while the vehicles take off."""
        flying = [d for d in self.drones.values() if d.route is not None and not d.ended]
        await asyncio.gather(*(self._prepare(d) for d in flying))
        # Arming and AUTO are a few command round trips per vehicle; each lost datagram costs a 1 s retry.
        margin_s = (LAUNCH_MARGIN_S + LAUNCH_MARGIN_PER_LOSS_S * self.loss
                    + LAUNCH_ROUND_TRIPS * max([d.link.rtt_s or 0.0 for d in flying], default=0.0))
        if self.ardupilot is not None:
            # Real vehicles: take off and climb first (however long it takes), then T0 and the steering.
            await self.ardupilot.launch(self, flying)
            self._emit("launch", None, f"mission step 0 in {-self.clock.step()} steps")
            await self._fly()
            return
        if isinstance(self.clock, TelemetryClock):
            for _ in range(50):  # the flight streams carry time_boot_ms: wait for the first stamp
                if self.clock.known():
                    break
                await asyncio.sleep(0.1)
            else:
                raise GroundctlError("no telemetry time stamp from any vehicle: cannot tell the emulator's step")
            t0 = self.clock.emulator_step() + max(3, math.ceil(margin_s * self.rate / self.step_s))
            await self._set_t0(t0)
            self.clock.set_t0(t0)
        elif isinstance(self.clock, WallClock):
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
                    await asyncio.wait_for(self._stop.wait(), self._until_next_step_s())
        finally:
            worker.cancel()
            with contextlib.suppress(asyncio.CancelledError):
                await worker
        if self._land_all:
            await self._all(lambda d: commands.land(d.link))

    def _until_next_step_s(self) -> float:
        """Wall seconds until the next step begins by the clock (a little after it), at most a quarter step."""
        wall_step = self._wall_step_s()
        into = self.clock.time_s() / self.step_s
        return min(wall_step / 4, max(0.001, (math.floor(into) + 1 - into) * wall_step + 0.002))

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
        taken = self.airspace.take_changes()
        self.note_closures(taken)
        self._changes.extend(taken)
        self.guard_step(step)
        if self._changes and not self.paused:
            self.wake_replanner()
        snap = self.snapshot()
        for listener in self._snapshot_listeners:
            listener(snap)

    def _all_done(self, step: int) -> bool:
        pending = [d for d in self.drones.values() if not d.ended]
        for drone in pending:
            if not drone.link.is_up and drone.route is not None and step > drone.route.end.step + FINISH_GRACE_STEPS:
                drone.life.to(Phase.LOST)
                self._emit("link-lost", drone.id, "given up: silent past its planned landing")
        return all(d.ended for d in self.drones.values())

    # --- helpers ---------------------------------------------------------------------------------------

    def _emit(self, kind: str, drone: str | None, message: str, **data: object) -> None:
        self.events.emit(max(self.step, -1), kind, drone, message, **data)

    def _spawn(self, coro: Awaitable[object], what: str) -> None:
        async def guarded() -> None:
            try:
                await coro
            except (GroundctlError, OSError) as exc:
                self._emit("error", None, f"{what}: {exc}")

        task = asyncio.get_running_loop().create_task(guarded())
        self._tasks.add(task)
        task.add_done_callback(self._tasks.discard)

    def _after(self, delay_s: float, callback: Callable[[], None]) -> None:
        """Call ``callback`` on the event loop ``delay_s`` seconds from now (a timer the rules ask for)."""
        asyncio.get_running_loop().call_later(delay_s, callback)

    async def _all(self, action: Callable[[DroneRuntime], Awaitable[object]]) -> None:
        results = await asyncio.gather(*(action(d) for d in self.drones.values() if not d.ended),
                                       return_exceptions=True)
        for result in results:
            if isinstance(result, BaseException) and not isinstance(result, GroundctlError):
                raise result

    async def _teardown(self) -> None:
        self.finished = True
        for task in list(self._tasks):
            task.cancel()
        for drone in self.drones.values():
            if drone.upload is not None and not drone.upload.done():
                drone.upload.cancel()
        if self.replanner is not None:
            self.replanner.close()
        self.rescue.close()
        self.referee = await links.close_links(self)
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

