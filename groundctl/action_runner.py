"""The shell's hands: carries out the flight core's actions over the links and reports their outcomes back.

Each action (groundctl.flight_actions) becomes a MAVLink exchange in a task of its own (a hold, a resume, a
LAND, an upload), a timer, or a line in the event log; its outcome goes back to the core as an event and the
actions that returns are carried out in turn. The replan worker (one job at a time in the planner process)
and the rescue worker (the low-fuel rule's pad searches) live here too: they are the waiting, the core
decides what is asked and what an answer means.
"""

from __future__ import annotations

import asyncio
from collections.abc import Awaitable, Callable

from groundctl import bringup, commands, mission_client
from groundctl import fleet_links as links
from groundctl.errors import CommandFailed, GroundctlError, LinkError, MissionRejected
from groundctl.fleet_state import EventRecord
from groundctl.flight_actions import Action, Hold, Land, Rearm, Rescue, Resume, SetModes, UploadRoute, WakeReplanner
from groundctl.flight_core import FlightCore
from groundctl.low_fuel import PARK_TIMEOUT_S
from groundctl.planner_process import ReplannerProcess
from groundctl.rescue_planner import RescuePlanner
from groundctl.vehicle_runtime import DroneRuntime, seq_for_step

REPLAN_BREATH_S = 0.05
"""The replan worker waits this long (at most a quarter step) before it builds a job, so that the battery
reading of a deviating step and the other reports of this step join the same job."""


class ActionRunner:
    """Runs the core's actions as asyncio tasks; owns the upload tasks and the replan and rescue workers."""

    def __init__(self, core: FlightCore, log: Callable[[EventRecord], None], wall: Callable[[], float]) -> None:
        self.core = core
        self._log = log
        self._wall = wall
        self.wakeup = asyncio.Event()
        """Set when the replan worker is to look for work."""
        self.replanner: ReplannerProcess | None = None
        self.rescue = RescuePlanner()
        """The low-fuel rule's own planner process (groundctl.rescue_planner)."""
        self.tasks: set[asyncio.Task[None]] = set()
        self._uploads: dict[str, asyncio.Task[None]] = {}
        self._rescue_queue: list[str] = []
        self._rescue_task: asyncio.Task[None] | None = None

    def _drone(self, drone_id: str) -> DroneRuntime:
        return self.core.state.drones[drone_id]

    def emit(self, kind: str, drone: str | None, message: str, **data: object) -> None:
        """A line of the shell's own (a link error, a command that failed)."""
        self._log(EventRecord(max(self.core.state.step, -1), kind, drone, message, dict(data)))

    # --- actions ----------------------------------------------------------------------------------------

    def run(self, actions: list[Action]) -> None:
        """Carry out ``actions`` in order: log lines at once, commands and uploads as tasks."""
        for action in actions:
            if isinstance(action, EventRecord):
                self._log(action)
            elif isinstance(action, WakeReplanner):
                if action.after_s > 0:
                    asyncio.get_running_loop().call_later(action.after_s, self.wakeup.set)
                else:
                    self.wakeup.set()
            elif isinstance(action, Hold):
                self.spawn(self.hold(action), f"hold {action.drone}")
            elif isinstance(action, Resume):
                self.spawn(self._resume(action), f"resume {action.drone}")
            elif isinstance(action, Land):
                self.spawn(commands.land(self._drone(action.drone).link), f"land {action.drone}")
            elif isinstance(action, SetModes):
                self.spawn(self._set_modes(action), action.what)
            elif isinstance(action, UploadRoute):
                self._start_upload(action)
            elif isinstance(action, Rearm):
                self.spawn(self._rearm(action), f"re-arm {action.drone}")
            elif isinstance(action, Rescue):
                self._queue_rescue(action.drone)

    def spawn(self, coro: Awaitable[object], what: str) -> None:
        async def guarded() -> None:
            try:
                await coro
            except (GroundctlError, OSError) as exc:
                self.emit("error", None, f"{what}: {exc}")

        task = asyncio.get_running_loop().create_task(guarded())
        self.tasks.add(task)
        task.add_done_callback(self.tasks.discard)

    async def hold(self, action: Hold) -> None:
        """LOITER now; the core learns whether it was confirmed."""
        drone = self._drone(action.drone)
        began = self._wall()
        try:
            await links.set_mode(drone, "LOITER")
        except (LinkError, CommandFailed, GroundctlError) as exc:
            self.run(self.core.hold_failed(drone.id, str(exc)))
            return
        self.run(self.core.hold_confirmed(drone.id, action.threat, action.awaiting, (self._wall() - began) * 1000.0))

    async def _resume(self, action: Resume) -> None:
        drone = self._drone(action.drone)
        began = self._wall()
        try:
            await links.set_mode(drone, "AUTO")
        except (LinkError, CommandFailed, GroundctlError) as exc:
            self.run(self.core.resume_failed(drone.id, action.upload, str(exc)))
            return
        self.run(self.core.resume_confirmed(drone.id, action.upload, (self._wall() - began) * 1000.0))

    async def _set_modes(self, action: SetModes) -> None:
        results = await asyncio.gather(*(links.set_mode(self._drone(d), action.mode) for d in action.drones),
                                       return_exceptions=True)
        for result in results:
            if isinstance(result, BaseException) and not isinstance(result, GroundctlError):
                raise result

    async def arm_and_auto(self, drone: DroneRuntime) -> None:
        """GUIDED, arm, AUTO (on the emulator: it takes off by item 1 when AUTO comes while armed on the
        ground, so it never hovers in GUIDED burning fuel the plan does not know of). The GUIDED command's
        round trip is measured for the safety commands' timing."""
        began = self._wall()
        await links.set_mode(drone, "GUIDED")
        self.run(self.core.mode_command_measured((self._wall() - began) * 1000.0))
        await links.arm(drone)
        await links.set_mode(drone, "AUTO")

    async def _rearm(self, action: Rearm) -> None:
        """The launch again: on the emulator GUIDED, arm, AUTO; a real endpoint takes off first (bringup)."""
        drone = self._drone(action.drone)
        try:
            if drone.spec.endpoint is None:
                await self.arm_and_auto(drone)
            else:
                route = drone.route
                assert route is not None  # launched only with a route
                alt_m = self.core.state.world.frame.cell_to_local_m(route.start.cell)[2]
                await bringup.launch(drone.link, drone.telemetry, alt_m)
                await links.set_mode(drone, "AUTO")
        except (LinkError, CommandFailed, GroundctlError) as exc:
            self.run(self.core.rearm_done(drone.id, str(exc)))
            return
        self.run(self.core.rearm_done(drone.id, None))

    # --- uploads ----------------------------------------------------------------------------------------

    def _start_upload(self, action: UploadRoute) -> None:
        running = self._uploads.get(action.drone)
        if action.replace and running is not None and not running.done():
            running.cancel()  # its route starts from where the vehicle is not: its outcome is not reported
        self._uploads[action.drone] = asyncio.get_running_loop().create_task(self.upload(action))

    async def upload(self, action: UploadRoute, initial: bool = False) -> None:
        """Upload the route and set its current item (not for the first upload: AUTO starts it at item 1)."""
        drone = self._drone(action.drone)
        state = self.core.state
        items = mission_client.route_to_items(action.route, state.world.frame, step_s=state.step_s)
        began = self._wall()
        try:
            await links.upload(drone, items)
            if not initial:
                await links.set_current(drone, seq_for_step(action.route, state.clock.step() + 1, len(items)))
        except (LinkError, MissionRejected) as exc:
            self.run(self.core.upload_failed(drone.id, action.route, action.serial, initial, str(exc)))
            return
        self.run(self.core.upload_confirmed(drone.id, action.route, action.serial, initial, len(items),
                                            (self._wall() - began) * 1000.0))

    # --- the replan worker ------------------------------------------------------------------------------

    async def replan_worker(self) -> None:
        """One replan job at a time: woken, it asks the core for the job, runs it, hands the result back."""
        while True:
            await self.wakeup.wait()
            self.wakeup.clear()
            replanner = self.replanner
            if replanner is None or not self.core.replan_wanted():
                continue
            await asyncio.sleep(min(REPLAN_BREATH_S, self.core.state.wall_step_s / 4))
            job, logged = self.core.replan_job()
            self.run(logged)
            began = self._wall()
            try:
                result = await replanner.apply(job.changes, job.now_step, job.lead_steps, job.pinned)
            except Exception as exc:  # a planner bug or a dead process must not end the flight: say so, retry
                self.run(self.core.replan_failed(job, exc))
                continue
            self.run(self.core.replan_succeeded(job, result, (self._wall() - began) * 1000.0))

    # --- the rescue worker ------------------------------------------------------------------------------

    def _queue_rescue(self, drone_id: str) -> None:
        self._rescue_queue.append(drone_id)
        if self._rescue_task is None or self._rescue_task.done():
            task = asyncio.get_running_loop().create_task(self._rescue_worker())
            self._rescue_task = task
            self.tasks.add(task)
            task.add_done_callback(self.tasks.discard)

    async def _rescue_worker(self) -> None:
        """Every drone waiting for a pad route, in one search job at a time (they are planned together)."""
        while self._rescue_queue:
            batch, self._rescue_queue = self._rescue_queue, []
            # Held where they are, so that the pad routes can start from there.
            await asyncio.gather(*(self.hold(Hold(d, None, None)) for d in self.core.to_hold_for_rescue(batch)),
                                 return_exceptions=True)
            held, request = self.core.park_request(batch)
            if request is None:
                continue
            began = self._wall()
            try:
                result = await self.rescue.park(request.world, request.plan, request.changes, request.now_step,
                                                request.horizon, request.objective, PARK_TIMEOUT_S)
            except Exception as exc:  # a timeout, a dead process, a planner error: they must come down somewhere
                self.emit("error", None, f"pad search failed ({type(exc).__name__}: {str(exc)[:120]})")
                result = None
            self.run(self.core.rescue_result(held, request, result, (self._wall() - began) * 1000.0))

    # --- the end ----------------------------------------------------------------------------------------

    def stop(self) -> None:
        """Cancel every task and upload; close the planner processes."""
        for task in list(self.tasks):
            task.cancel()
        for upload in self._uploads.values():
            if not upload.done():
                upload.cancel()
        if self.replanner is not None:
            self.replanner.close()
        self.rescue.close()
