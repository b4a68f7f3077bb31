"""The flight controller's asyncio shell: sockets and timers in as events, the flight core's actions out.

groundctl.flight_core.FlightCore owns the flight's state and rules; this module connects the links
(groundctl.fleet_links), plans in the planner process, launches, then runs the step loop: each mission step,
each telemetry message and each outcome of a command or an upload is an event for the core, and the actions it
returns are carried out by groundctl.action_runner (docs/architecture.md).
"""

from __future__ import annotations

import asyncio
import contextlib
import math
import statistics
import time
from collections.abc import Awaitable, Callable, Mapping, Sequence
from pathlib import Path

from groundctl import bringup, commands
from groundctl import fleet_links as links
from groundctl.action_runner import ActionRunner
from groundctl.airspace import Airspace
from groundctl.ardupilot_flight import ArdupilotFleet, sitl_options
from groundctl.deviation import DeviationPolicy, GridDeviation
from groundctl.errors import CommandFailed, GroundctlError, LinkError
from groundctl.event_recorder import EventRecorder
from groundctl.fleet_state import EventRecord, FleetSnapshot
from groundctl.flight_actions import Action, UploadRoute
from groundctl.flight_core import LAUNCH_ATTEMPTS, FlightCore
from groundctl.link import Message
from groundctl.missionclock import MissionClock, MissionClockError, TelemetryClock, VehicleClock, WallClock
from groundctl.planner_process import PlannerFailed, ReplannerProcess
from groundctl.report import FlightReport, build_report, percentile, write_report
from groundctl.tlog import TlogWriter
from groundctl.vehicle_runtime import TIME_STAMPED, DroneRuntime
from planner.fleet.coordination import DroneTask
from planner.missionfile.model import Mission
from planner.world.grid import World
from planner.world.types import Cell

LAUNCH_MARGIN_S = 2.0
"""T0 lies this much wall time (at least) after the uploads: arming and AUTO must fit before it."""
LAUNCH_MARGIN_PER_LOSS_S = 15.0
"""Extra margin per unit of packet loss (20% loss: 3 s more), for the command retries."""
LAUNCH_ROUND_TRIPS = 6
"""Round trips between T0 being fixed and a vehicle in AUTO (SIM_T0, GUIDED, arm, AUTO, and two spare), each
at the worst round trip of the fleet (300 ms latency each way: 3.6 s more)."""


class FleetController:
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
        self.loss = loss
        self.timeout_s = timeout_s if timeout_s is not None else 1800.0
        self.emulator_args = tuple(emulator_args)
        self.boot_s = boot_s
        self.signing_keys: Mapping[str, bytes] = dict(signing_keys or {})
        """Drone id (or ``*``) -> MAVLink 2 signing key (groundctl.signing); empty: unsigned links."""
        self._clock = clock
        self.use_emulator = any(d.endpoint is None for d in mission.drones)
        step_s = mission.options.step_s
        self.clock: MissionClock = mission_clock or (
            TelemetryClock(step_s, self.rate, clock) if self.use_emulator
            else VehicleClock(step_s, self.ardupilot.given_speedup() if self.ardupilot else None, clock))
        self.core = FlightCore(mission, rate=self.rate,
                               lead_steps=lead_steps if lead_steps is not None else mission.options.lead_steps,
                               clock=self.clock, wall=clock, deviation=deviation or GridDeviation())
        """The flight's state and rules; everything below only feeds it events and runs its actions."""
        self.runner = ActionRunner(self.core, self._log, clock)
        self.events = EventRecorder(None, clock)
        self._snapshot_listeners: list[Callable[[FleetSnapshot], None]] = []
        self._event_listeners: list[Callable[[EventRecord], None]] = []
        self._stop = asyncio.Event()
        self._land_all = False
        self.finished = False
        self.initial_planning_ms = 0.0
        self.referee: dict[str, object] | None = None
        self.referee_vehicles: dict[str, object] = {}
        """The referee's record of each vehicle (groundctl.fleet_links.close_links reads it from the emulator)."""
        self._emulator: object | None = None
        self._tlog: TlogWriter | None = None
        self._started_s = clock()
        self._message = ""
        self.step_lag_ms: list[float] = []
        """How long after its beginning (by the mission clock) the step loop processed each step."""

    # --- the core's state, as the front ends, the report and the link helpers read it ----------------------

    @property
    def drones(self) -> dict[str, DroneRuntime]:
        return self.core.state.drones

    @property
    def airspace(self) -> Airspace:
        return self.core.state.airspace

    @property
    def world(self) -> World:
        return self.core.state.world

    @property
    def step_s(self) -> float:
        return self.core.state.step_s

    @property
    def step(self) -> int:
        return self.core.state.step

    @property
    def paused(self) -> bool:
        return self.core.state.paused

    @paused.setter
    def paused(self, value: bool) -> None:
        self.core.state.paused = value

    @property
    def replan_latency_ms(self) -> list[float]:
        return self.core.state.replan_latency_ms

    @property
    def upload_latency_ms(self) -> list[float]:
        return self.core.state.upload_latency_ms

    @property
    def rescue_latency_ms(self) -> list[float]:
        return self.core.state.rescue_latency_ms

    @property
    def replans_by_reason(self) -> dict[str, int]:
        return self.core.state.replans_by_reason

    @property
    def replanner(self) -> ReplannerProcess | None:
        """The planner process of this flight (from the initial plan on)."""
        return self.runner.replanner

    def act(self, actions: list[Action]) -> None:
        """Carry out what the core answered to an event the ArduPilot path gave it (groundctl.ardupilot_flight)."""
        self.runner.run(actions)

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
                await links.open_links(self)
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

    def on_message(self, drone: DroneRuntime, msg: Message) -> None:
        """A vehicle's message (its link listener): the mission clock's stamps, then the core's rules."""
        kind = msg.get_type()
        clock = self.clock
        if kind in TIME_STAMPED and isinstance(clock, VehicleClock):
            clock.observe(msg.time_boot_ms, drone.id)  # each vehicle's boot clock, mapped onto the fleet's
        elif kind in TIME_STAMPED:
            clock.observe(msg.time_boot_ms)  # a clock that does not use the stamps ignores it
        if self.ardupilot is not None and not drone.fast and self.ardupilot.on_message(self, drone, msg):
            return  # a real ArduPilot vehicle: judged against its trajectory (groundctl.ardupilot_flight)
        self.runner.run(self.core.on_message(drone.id, msg))

    async def _plan(self) -> None:
        options = self.mission.options
        # A vehicle that did not come up stays on the ground: it takes no airspace.
        tasks = [DroneTask(d.id, d.start, d.goal, d.start_step) for d in self.mission.drones
                 if not self.drones[d.id].ended]
        began = self._clock()
        # Planned in the replanner's own process, which keeps the search tables warm for the replans.
        replanner = ReplannerProcess(self.world, horizon=options.horizon, objective=options.objective)
        try:
            plan = await replanner.plan(tasks)
        except PlannerFailed:
            self.runner.run(self.core.not_launched())
            raise
        self.runner.replanner = replanner
        # The plan's own clock: starting the planner process and loading numba's kernels there (seconds on a
        # loaded machine, the compile on a first run) are not planning time.
        self.initial_planning_ms = plan.elapsed_ms or (self._clock() - began) * 1000.0
        self.runner.run(self.core.initial_plan(plan, self.initial_planning_ms))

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
            await links.set_t0([d for d in self.drones.values() if not d.ended], t0)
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

    async def _prepare(self, drone: DroneRuntime) -> None:
        """Its flight streams and its route: on the emulator the route first.

        The flight streams of 100 vehicles (about 5,000 messages a second) share each link's socket with the
        mission protocol's answers; on a loaded machine the loop could not keep up with both, the answers waited
        behind the telemetry, and half of the uploads ended with "no answer after 40 retries". A real vehicle's
        streams go first, as before: its steering streams (groundctl.ardupilot_flight) are set on top of them.
        """
        if self.ardupilot is not None:
            await self._start_streams(drone)
            await self.ardupilot.prepare(self, drone)  # limits read and set; RouteNotFlyable ends the flight
        actions = self.core.initial_upload(drone.id)
        self.runner.run([a for a in actions if not isinstance(a, UploadRoute)])
        for upload in (a for a in actions if isinstance(a, UploadRoute)):
            await self.runner.upload(upload, initial=True)  # the launch waits for it
        if self.ardupilot is None:
            await self._start_streams(drone)

    async def _start_streams(self, drone: DroneRuntime) -> None:
        try:
            await links.start_streams(self, drone)
        except (LinkError, GroundctlError) as exc:
            self._emit("error", drone.id, f"telemetry streams not confirmed: {exc}")

    async def _takeoff(self, drone: DroneRuntime) -> None:
        route = drone.route
        assert route is not None
        alt_m = self.world.frame.cell_to_local_m(route.start.cell)[2]
        speed = self.world.frame.cell_m / self.step_s
        self.runner.run(self.core.launching(drone.id))
        for attempt in range(1, LAUNCH_ATTEMPTS + 1):
            try:
                if drone.spec.endpoint is None:
                    await self.runner.arm_and_auto(drone)
                else:
                    await bringup.launch(drone.link, drone.telemetry, alt_m)
                    if isinstance(self.clock, WallClock):
                        await asyncio.sleep(max(0.0, self.clock.wall_time_of_step(0) - self._clock()))
                    await links.set_mode(drone, "AUTO")
                self.runner.run(self.core.auto_confirmed(drone.id))
                self.runner.spawn(links.change_speed(drone, speed), f"{drone.id} speed")
                return
            except (LinkError, CommandFailed) as exc:
                self._emit("error", drone.id, f"launch attempt {attempt} failed: {exc}")
        self.runner.run(self.core.launch_failed(drone.id, "could not be launched"))

    async def _fly(self) -> None:
        """The step loop: each mission step is processed in a timer callback at its beginning by the clock.

        A callback, not a coroutine waking from a sleep: a due timer runs in the very loop iteration in which it
        falls due, whatever the telemetry in that iteration, where a coroutine's wake-up (``wait_for`` above all)
        takes several iterations; with the sockets full after a stall each iteration is long, and the announcement
        and the holds of many steps were handled in one burst a second late.
        """
        loop = asyncio.get_running_loop()
        worker = loop.create_task(self.runner.replan_worker())
        done: asyncio.Future[None] = loop.create_future()
        timer: asyncio.TimerHandle | None = None
        last = min(self.clock.step(), 0) - 1  # events known at step 0 count even if the loop starts late

        def on_time() -> None:
            nonlocal last, timer
            try:
                if done.done():
                    return
                now = self.clock.step()
                if now > last:
                    for step in range(last + 1, now + 1):
                        self.runner.run(self.core.tick(step))
                        self._publish()
                    self._record_lag(last + 1, now)
                    last = now
                    if now >= 0:
                        self.runner.run(self.core.give_up_silent(now))
                        if self.core.all_ended():
                            done.set_result(None)
                            return
                timer = loop.call_later(self._until_next_step_s(), on_time)
            except Exception as exc:  # the flight's own errors end it, as they did from the coroutine
                if not done.done():
                    done.set_exception(exc)

        def on_stop(_: object) -> None:
            if not done.done():
                done.set_result(None)

        stopped = loop.create_task(self._stop.wait())
        stopped.add_done_callback(on_stop)
        on_time()
        try:
            await done
        finally:
            if timer is not None:
                timer.cancel()
            for task in (stopped, worker):
                task.cancel()
                with contextlib.suppress(asyncio.CancelledError):
                    await task
        if self._land_all:
            await self._all(lambda d: commands.land(d.link))

    def _until_next_step_s(self) -> float:
        """Wall seconds until the next step begins by the clock (a little after it), at most a quarter step."""
        wall_step = self.core.state.wall_step_s
        into = self.clock.time_s() / self.step_s
        return min(wall_step / 4, max(0.001, (math.floor(into) + 1 - into) * wall_step + 0.002))

    def _record_lag(self, first: int, now: int) -> None:
        """How late the loop processed steps ``first`` to ``now`` (one pass), for the report and for the guard.

        The report counts each step, from its beginning by the clock: a step processed a second late in a burst is
        a second of lag. The guard's margin (``FlightCore.lag_measured``) keeps its own measure, how far into the
        step in progress the pass came: one sample a pass, as its rules were tuned with.
        """
        if isinstance(self.clock, TelemetryClock):
            into_steps = self.clock.time_s() / self.step_s
            wall_step_s = self.core.state.wall_step_s
            self.core.lag_measured(max(0.0, into_steps - now) * wall_step_s * 1000.0)
            self.step_lag_ms.extend(max(0.0, into_steps - step) * wall_step_s * 1000.0
                                    for step in range(first, now + 1))

    def _publish(self) -> None:
        snap = self.snapshot()
        for listener in self._snapshot_listeners:
            listener(snap)

    # --- helpers ---------------------------------------------------------------------------------------

    def _log(self, record: EventRecord) -> None:
        self.events.emit(record.step, record.kind, record.drone, record.message, **record.data)

    def _emit(self, kind: str, drone: str | None, message: str, **data: object) -> None:
        self.events.emit(max(self.step, -1), kind, drone, message, **data)

    async def _all(self, action: Callable[[DroneRuntime], Awaitable[object]]) -> None:
        results = await asyncio.gather(*(action(d) for d in self.drones.values() if not d.ended),
                                       return_exceptions=True)
        for result in results:
            if isinstance(result, BaseException) and not isinstance(result, GroundctlError):
                raise result

    async def _teardown(self) -> None:
        self.finished = True
        self.runner.stop()
        self.referee = await links.close_links(self)
        if self._tlog is not None:
            self._tlog.close()
        self._publish()

    def loop_figures(self) -> dict[str, float]:
        """Lag behind the emulator per step (p50/p95 ms), stale-plan steps, replan latency."""
        state = self.core.state
        lag, replans = self.step_lag_ms, state.replan_latency_ms
        return {"lag_p50_ms": round(statistics.median(lag), 3) if lag else 0.0,
                "lag_p95_ms": round(percentile(lag, 95), 3), "stale_plan_steps": float(state.stale_steps),
                "replan_p50_ms": round(statistics.median(replans), 3) if replans else 0.0,
                "replan_p95_ms": round(percentile(replans, 95), 3)}

    # --- the front ends' API (groundctl.fleet_state.OperatorCommands) ---------------------------------------

    def add_listener(self, on_event: Callable[[EventRecord], None],
                     on_snapshot: Callable[[FleetSnapshot], None] | None = None) -> None:
        self._event_listeners.append(on_event)
        self.events.add_listener(on_event)
        if on_snapshot is not None:
            self._snapshot_listeners.append(on_snapshot)

    def snapshot(self) -> FleetSnapshot:
        return self.core.snapshot(self.finished)

    def pause(self) -> None:
        self.runner.run(self.core.pause())

    def resume(self) -> None:
        self.runner.run(self.core.resume())

    def replan_all(self) -> None:
        self.runner.run(self.core.replan_all())

    def reassign_goal(self, drone_id: str, goal: Cell) -> str | None:
        refused, actions = self.core.reassign_goal(drone_id, goal)
        self.runner.run(actions)
        return refused

    def land(self, drone_id: str) -> None:
        self.runner.run(self.core.land(drone_id))

    def shutdown(self, land_all: bool) -> None:
        self._land_all = land_all
        self._message = "shut down by the operator" + (" (landing every drone)" if land_all else "")
        self._stop.set()
