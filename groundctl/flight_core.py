"""The flight core: the one owner of a flight's state; events in, actions out (no asyncio, no sockets).

The shell (groundctl.controller.FleetController) turns sockets and timers into calls of the event handlers
below, and carries out the actions each returns (groundctl.flight_actions): a MAVLink command, an upload, a
timer, a line for the event log. The outcome of an action comes back as another event (``hold_confirmed``,
``upload_confirmed``, ``replan_succeeded``, ...). Time is passed in: the mission clock and the wall clock the
core is given, so a test drives it with fake ones (tests/groundctl/flight_harness.py).

The rules are its collaborators, over one `CoreState`: `DroneWatch` (telemetry, link loss, landings, fuel),
`Guard` (closure and meeting holds), `LowFuelRule` (the pad rescue), `Replanning` (jobs, results, uploads).
"""

from __future__ import annotations

from collections.abc import Callable

from pymavlink.dialects.v20 import ardupilotmega as mavlink2

from groundctl.airspace import Airspace
from groundctl.core_state import CoreState
from groundctl.deviation import DeviationPolicy
from groundctl.drone_life import Phase
from groundctl.drone_watch import DroneWatch
from groundctl.fleet_state import FleetSnapshot
from groundctl.flight_actions import Action, Rearm, SetModes
from groundctl.guard import Guard
from groundctl.link import Message
from groundctl.low_fuel import LowFuelRule, ParkRequest
from groundctl.missionclock import MissionClock
from groundctl.replanning import ReplanJob, Replanning
from groundctl.safety import ClosureThreat
from groundctl.vehicle_runtime import DroneRuntime
from planner.fleet.plan import FleetPlan
from planner.missionfile.model import Mission
from planner.replan.changes import GoalChange, ReplanAll, ReplanResult
from planner.world.route import Route, RouteStep
from planner.world.types import Cell

FINISH_GRACE_STEPS = 6
"""A lost drone is given up (its end unknown) this many steps after its plan says it lands."""
LAUNCH_ATTEMPTS = 3
"""Launch tries per vehicle (arm and AUTO), and re-arms of a launch that did not take."""
REARM_HEARTBEATS = 2
"""Heartbeats after its AUTO was acknowledged that must say "disarmed" before a launch counts as not taken (one
sent before the arm may arrive after the acknowledgement)."""


class FlightCore:
    """One flight's state and rules. Each event handler returns the actions it asks for."""

    def __init__(self, mission: Mission, *, rate: float, lead_steps: int, clock: MissionClock,
                 wall: Callable[[], float], deviation: DeviationPolicy) -> None:
        """Args:
            rate: mission steps per wall second (the emulator's).
            lead_steps: the floor of the replan lead.
            clock: the mission-time source (the step now).
            wall: the ground station's monotonic clock (seconds).
            deviation: the deviation judgement.
        """
        self.state = CoreState(mission, rate, lead_steps, clock, wall, deviation, Airspace(mission))
        self.guard = Guard(self.state)
        self.low_fuel = LowFuelRule(self.state)
        self.replanning = Replanning(self.state, self.guard)
        self.watch = DroneWatch(self.state, self.guard, self.replanning, self.low_fuel)

    def _drone(self, drone_id: str) -> DroneRuntime:
        return self.state.drones[drone_id]

    # --- bring-up, planning and launch ---------------------------------------------------------------------

    def brought_up(self, drone_id: str, link_name: str) -> list[Action]:
        """Its link is up and it may arm (ArduPilot's conditions, groundctl.bringup): ready for its route."""
        self._drone(drone_id).life.to(Phase.READY)
        self.state.emit("info", drone_id, f"ready on {link_name}")
        return self.state.take()

    def bring_up_failed(self, drone_id: str, why: str) -> list[Action]:
        """Its link did not come up, or it did not become ready to arm, in time: it takes no part."""
        self._drone(drone_id).life.to(Phase.FAILED)
        self.state.emit("failed", drone_id, f"bring-up failed: {why}")
        return self.state.take()

    def initial_plan(self, plan: FleetPlan, planning_ms: float) -> list[Action]:
        """The fleet's first plan is back from the planner process: each drone's route, or its failure."""
        s = self.state
        s.has_replanner = True
        s.last_plan = plan
        for drone in s.drones.values():
            if drone.ended:
                continue
            route = plan.routes.get(drone.id)
            drone.optimal = plan.independent.get(drone.id)
            drone.planning_ms = plan.planning_ms.get(drone.id, 0.0)
            if route is None:
                reason = plan.infeasible.get(drone.id)
                drone.life.to(Phase.FAILED)
                s.emit("failed", drone.id, f"no route: {reason.reason if reason else 'unknown'}")
                continue
            drone.route = route
            drone.parked = drone.id in plan.parked
            s.emit("plan", drone.id, f"{route.length} steps, fuel {route.fuel_burned:.1f}"
                   + (f", parked at {tuple(route.end.cell)}" if drone.parked else ""),
                   steps=route.length, fuel=route.fuel_burned)
        s.emit("plan", None, f"fleet planned in {planning_ms:.0f} ms ({plan.conflicts_resolved} conflicts resolved)")
        return s.take()

    def not_launched(self) -> list[Action]:
        """No plan: every vehicle stays on the ground, disarmed (nothing was uploaded or armed)."""
        for drone in self.state.drones.values():
            if not drone.ended:
                drone.life.to(Phase.NOT_LAUNCHED)
        return self.state.take()

    def initial_upload(self, drone_id: str) -> list[Action]:
        """Its first route goes up (the launch waits for it)."""
        drone = self._drone(drone_id)
        assert drone.route is not None  # launched only with a route
        drone.life.to(Phase.UPLOADING)
        self.state.start_upload(drone, drone.route)
        return self.state.take()

    def launching(self, drone_id: str) -> list[Action]:
        self._drone(drone_id).life.to(Phase.TAKEOFF)
        return self.state.take()

    def mode_command_measured(self, took_ms: float) -> list[Action]:
        """A launch mode command's round trip (it counts in the safety commands' timing from the start)."""
        self.state.command_latency_ms.append(took_ms)
        return self.state.take()

    def auto_confirmed(self, drone_id: str) -> list[Action]:
        """Its launch's AUTO is acknowledged."""
        s, drone = self.state, self._drone(drone_id)
        if drone.life.phase is Phase.TAKEOFF:  # not if it was told to land meanwhile
            drone.life.to(Phase.FLYING)
        drone.auto_heartbeats = drone.telemetry.heartbeats
        route = drone.route
        if route is not None and s.clock.step() > route.start.step:
            s.emit("launch", drone_id, f"in AUTO late, at step {s.clock.step()}")
        return s.take()

    def launch_failed(self, drone_id: str, why: str) -> list[Action]:
        drone = self._drone(drone_id)
        if not drone.ended:
            drone.life.to(Phase.FAILED)
        self.state.emit("failed", drone_id, why)
        return self.state.take()

    def at_start_cell(self, drone_id: str) -> list[Action]:
        """A real vehicle is at its start cell and T0 is fixed: the station steers it along its route from now on
        (groundctl.ardupilot_flight)."""
        self._drone(drone_id).life.to(Phase.FLYING)
        return self.state.take()

    def landing_at_goal(self, drone_id: str) -> list[Action]:
        """A real vehicle's LAND at the end of its trajectory is acknowledged: it needs no route any more, and the
        safety rules' predictions leave it alone (the emulator's copter leaves the airspace at this step; a real
        one descends for some seconds in its goal column)."""
        s, drone = self.state, self._drone(drone_id)
        route = drone.flying
        assert route is not None  # steered only along a route
        drone.life.to(Phase.LANDING)
        s.emit("info", drone_id, f"landing at {tuple(route.end.cell)} at step {s.clock.step()}")
        return s.take()

    def note(self, kind: str, drone_id: str | None, message: str) -> list[Action]:
        """A line of the shell's own I/O for the event log (limits and failsafe set, a command not confirmed)."""
        self.state.emit(kind, drone_id, message)
        return self.state.take()

    def rearm_done(self, drone_id: str, error: str | None) -> list[Action]:
        """The re-arm and AUTO of a launch that did not take are answered (``error``: what failed)."""
        drone = self._drone(drone_id)
        drone.rearming = False
        drone.auto_heartbeats = drone.telemetry.heartbeats
        if error is not None:
            self.state.emit("error", drone_id, f"re-arm {drone.rearms} failed: {error}")
        return self.state.take()

    def _launch_not_taken(self, drone: DroneRuntime) -> None:
        """After AUTO, a vehicle that says it is disarmed and has never left the ground is armed and sent AUTO
        again: on the ground it disarms after DISARM_DELAY (vehicle time: within a wall second at 10 steps/s),
        which a launch command resent under packet loss can take longer than."""
        t = drone.telemetry
        if drone.rearming or drone.was_airborne or drone.life.phase is not Phase.FLYING or t.armed \
                or drone.auto_heartbeats is None or t.heartbeats < drone.auto_heartbeats + REARM_HEARTBEATS \
                or t.landed_state not in (None, mavlink2.MAV_LANDED_STATE_ON_GROUND) or not drone.link.is_up:
            return
        if drone.rearms >= LAUNCH_ATTEMPTS:
            drone.life.to(Phase.FAILED)
            self.state.emit("failed", drone.id, f"disarmed on the ground after {drone.rearms} re-arms: not launched")
            return
        drone.rearms += 1
        drone.rearming = True
        self.state.emit("launch", drone.id, f"disarmed on the ground after its AUTO: arming again ({drone.rearms})")
        self.state.act(Rearm(drone.id))

    # --- telemetry and time -------------------------------------------------------------------------------

    def on_message(self, drone_id: str, msg: Message) -> list[Action]:
        """A telemetry message of one drone (after its VehicleTelemetry and the mission clock took it in)."""
        self.watch.on_message(self._drone(drone_id), msg)
        return self.state.take()

    def trajectory_deviation(self, drone_id: str, observed: RouteStep, message: str, planned: Cell
                             ) -> list[Action]:
        """A real vehicle is off its trajectory by the conformance check (groundctl.ardupilot_flight judges it in
        metres and vehicle time): ``observed`` is where it is, ``planned`` the route's cell of that step."""
        self.watch.trajectory_deviation(self._drone(drone_id), observed, message, planned)
        return self.state.take()

    def tick(self, step: int) -> list[Action]:
        """Mission step ``step`` begins: airspace events due, each drone's step, the safety rules."""
        s = self.state
        s.step = step
        for event in s.airspace.events_due(step):
            s.emit("airspace", event.drone, f"announced {event.kind} for step {event.step}"
                   + (f" (cells {len(event.cells)})" if event.cells else ""))
        for drone in s.drones.values():
            self.watch.on_step(drone, step)
            self._launch_not_taken(drone)
        taken = s.airspace.take_changes()
        s.note_closures(taken)
        s.changes.extend(taken)
        self.guard.guard_step(step)
        if s.changes and not s.paused:
            s.wake_replanner()
        return s.take()

    def give_up_silent(self, step: int) -> list[Action]:
        """A drone whose link is down past its planned landing (and a grace) is lost: its end is unknown."""
        for drone in self.state.drones.values():
            if not drone.ended and not drone.link.is_up and drone.route is not None \
                    and step > drone.route.end.step + FINISH_GRACE_STEPS:
                drone.life.to(Phase.LOST)
                self.state.emit("link-lost", drone.id, "given up: silent past its planned landing")
        return self.state.take()

    def all_ended(self) -> bool:
        return all(d.ended for d in self.state.drones.values())

    def lag_measured(self, lag_ms: float) -> None:
        """How far into its step the shell processed a step (the guard's margin counts it)."""
        self.state.lag_ms.append(lag_ms)

    # --- outcomes of actions -------------------------------------------------------------------------------

    def hold_confirmed(self, drone_id: str, threat: ClosureThreat | None, awaiting: Route | None,
                       took_ms: float) -> list[Action]:
        self.guard.on_hold_confirmed(self._drone(drone_id), threat, awaiting, took_ms)
        return self.state.take()

    def hold_failed(self, drone_id: str, error: str) -> list[Action]:
        self.guard.hold_failed(self._drone(drone_id), error)
        return self.state.take()

    def resume_confirmed(self, drone_id: str, upload: int | None, took_ms: float) -> list[Action]:
        drone = self._drone(drone_id)
        self.guard.on_resume_confirmed(drone, took_ms)
        if upload is not None:
            self.replanning.upload_finished(drone, upload)
        return self.state.take()

    def resume_failed(self, drone_id: str, upload: int | None, error: str) -> list[Action]:
        drone = self._drone(drone_id)
        self.guard.resume_failed(drone, error)
        if upload is not None:
            self.replanning.upload_finished(drone, upload)
        return self.state.take()

    def upload_confirmed(self, drone_id: str, route: Route, serial: int, initial: bool, n_items: int,
                         took_ms: float) -> list[Action]:
        """``route`` is on the vehicle (its current item set, after ``took_ms``)."""
        self.replanning.upload_confirmed(self._drone(drone_id), route, serial, initial, n_items, took_ms)
        return self.state.take()

    def upload_failed(self, drone_id: str, route: Route, serial: int, initial: bool, error: str) -> list[Action]:
        self.replanning.upload_failed(self._drone(drone_id), route, serial, initial, error)
        return self.state.take()

    # --- replanning -------------------------------------------------------------------------------------

    def replan_wanted(self) -> bool:
        return self.replanning.wanted()

    def replan_job(self) -> tuple[ReplanJob, list[Action]]:
        """The replan job to run now (it is marked running) and the log lines building it wrote."""
        job = self.replanning.job()
        return job, self.state.take()

    def replan_succeeded(self, job: ReplanJob, result: ReplanResult, took_ms: float) -> list[Action]:
        self.replanning.succeeded(job, result, took_ms)
        return self.state.take()

    def replan_failed(self, job: ReplanJob, exc: Exception) -> list[Action]:
        self.replanning.failed(job.batch, exc)
        return self.state.take()

    # --- the low-fuel rescue --------------------------------------------------------------------------------

    def to_hold_for_rescue(self, drone_ids: list[str]) -> list[str]:
        """Of the drones queued for a pad search, those to hold first (so that their pad routes start there)."""
        return [i for i in drone_ids if self._drone(i).state != "holding" and not self._drone(i).ended]

    def park_request(self, drone_ids: list[str]) -> tuple[list[str], ParkRequest | None]:
        """The pad search for those of ``drone_ids`` that hold now (None: none does)."""
        held = [self._drone(i) for i in drone_ids]
        held = [d for d in held if d.state == "holding" and d.hold_cell is not None and not d.ended]
        if not held:
            return [], None
        return [d.id for d in held], self.low_fuel.park_request(held)

    def rescue_result(self, drone_ids: list[str], request: ParkRequest, result: ReplanResult | None,
                      took_ms: float) -> list[Action]:
        """The pad search's answer (None: it failed or timed out)."""
        self.low_fuel.rescue_result([self._drone(i) for i in drone_ids], request, result, took_ms)
        return self.state.take()

    # --- the operator's commands ------------------------------------------------------------------------------

    def pause(self) -> list[Action]:
        s = self.state
        s.paused = True
        s.act(SetModes(tuple(d.id for d in s.drones.values() if not d.ended), "LOITER", "pause"))
        s.emit("operator", None, "pause: every drone holds (LOITER)")
        return s.take()

    def resume(self) -> list[Action]:
        # They held while paused and are behind their plans now: back in AUTO, the deviation check (paused
        # meanwhile) sees it at once and replans each from where it really is, with the usual prediction.
        s = self.state
        s.paused = False
        # A drone the safety rules hold before a closure stays held: its own route from the hold resumes it.
        s.act(SetModes(tuple(d.id for d in s.drones.values() if not d.ended and d.state != "holding"), "AUTO",
                       "resume"))
        s.emit("operator", None, "resume: AUTO again; drones are replanned from where they are")
        s.wake_replanner()
        return s.take()

    def replan_all(self) -> list[Action]:
        s = self.state
        if not s.has_replanner:
            s.emit("error", None, "replan all: no replanner in this flight")
        else:
            s.changes.append(("operator", ReplanAll(), "operator asked to replan all"))
            s.wake_replanner()
        return s.take()

    def reassign_goal(self, drone_id: str, goal: Cell) -> tuple[str | None, list[Action]]:
        """A new goal for one drone; the first value is why it is refused (None: accepted)."""
        s = self.state
        drone = s.drones.get(drone_id)
        if drone is None:
            return f"unknown drone {drone_id!r}", []
        if not s.world.in_bounds(goal):
            return f"goal {tuple(goal)} is outside the {'x'.join(map(str, s.world.size))} grid", []
        if not s.airspace.world.is_open(Cell(*goal), max(s.step, 0)):
            return f"goal {tuple(goal)} is an obstacle or closed", []
        if drone.ended:
            return f"{drone_id} has already {drone.state}", []
        if not s.has_replanner:
            return "no replanner in this flight", []
        s.changes.append(("goal", GoalChange(drone_id, Cell(*goal)), f"operator: goal {tuple(goal)}"))
        s.wake_replanner()
        return None, s.take()

    def land(self, drone_id: str, kind: str = "operator", why: str = "land now") -> list[Action]:
        self.state.land_now(drone_id, kind, why)
        return self.state.take()

    # --- what the front ends read ---------------------------------------------------------------------------

    def snapshot(self, finished: bool) -> FleetSnapshot:
        s = self.state
        step = s.step
        links_up = sum(1 for d in s.drones.values() if d.link.is_up)
        epoch = s.airspace.world.wind.epoch_index(max(step, 0))
        return FleetSnapshot(s.mission.name, step, step * s.step_s, epoch, links_up, len(s.drones), s.paused,
                             finished, tuple(d.view(step, s.world.fuel.capacity) for d in s.drones.values()),
                             s.airspace.view(max(step, 0)))


