"""The flight core's state: the drones, the airspace, the replan bookkeeping, the measured latencies.

One `CoreState` per flight, owned by groundctl.flight_core.FlightCore and shared with the rules it owns
(groundctl.guard, low_fuel, replanning, drone_watch). Pure: time comes from the clocks it is given, and
everything it would do goes into its outbox as an action (groundctl.flight_actions), which the core hands to
the shell. The small operations more than one rule needs live here: log a line, ask for a replan from a state,
land a drone, start an upload, and the leads and margins judged from the measured latencies.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field

from groundctl.airspace import Airspace, PendingChange
from groundctl.deviation import DeviationPolicy
from groundctl.drone_life import Phase
from groundctl.fleet_state import EventRecord
from groundctl.flight_actions import Action, Land, UploadRoute, WakeReplanner
from groundctl.missionclock import MissionClock, TelemetryClock
from groundctl.report import percentile
from groundctl.vehicle_runtime import DroneRuntime
from planner.fleet.plan import FleetPlan
from planner.missionfile.model import Mission
from planner.replan.changes import ClosureChange
from planner.world.autopilot import HOVER_BURN
from planner.world.grid import Closure, World
from planner.world.route import Route, RouteStep

MAX_LEAD_STEPS = 8
"""The adaptive lead never exceeds this (nor goes below run.lead_steps)."""
MAX_HOLD_LEAD_STEPS = 100
"""A replan from a hold keeps the drone holding at most this many steps ahead (hold_lead)."""
GUARD_SLACK_STEPS = 0.25
"""Added to the measured command time (in steps) when judging whether a hold can still wait a step ..."""
GUARD_SLACK_S = 0.1
"""... or this much wall time if more: at 10 steps/s the loop's lag spikes beyond its p95 (on fleet100's storm,
with 0.25 steps only, a hold takes effect a step late, inside the storm's footprint)."""
DEFAULT_COMMAND_S = 0.3
"""Command round trip assumed before any was measured (the loopback command timeout)."""
EMERGENCY_RESERVE_FUEL = 2.0
"""Fuel below which a drone that is off its plan, with no new route yet, lands where it is (a hold off a
pad burns 1.0 * alpha a step: this leaves the one or two steps a LAND needs)."""


@dataclass
class CoreState:
    """Everything the flight's rules read and change; the actions they ask for wait in ``outbox``."""

    mission: Mission
    rate: float
    """Emulator steps per wall second."""
    lead: int
    """run.lead_steps (or the command line's): the floor of the replan lead."""
    clock: MissionClock
    """The mission-time source (the step now)."""
    wall: Callable[[], float]
    """The ground station's monotonic clock (seconds)."""
    deviation_policy: DeviationPolicy
    airspace: Airspace
    drones: dict[str, DroneRuntime] = field(default_factory=dict)
    step: int = -1
    """The last mission step processed."""
    paused: bool = False
    outbox: list[Action] = field(default_factory=list)
    """Actions asked for since the shell last took them."""

    has_replanner: bool = False
    """A replanner process serves this flight (from the initial plan on)."""
    last_plan: FleetPlan | None = None
    """The replanner's latest fleet plan (the rescue planner reserves every other drone's route in it)."""
    changes: list[PendingChange] = field(default_factory=list)
    """Changes waiting for the next replan job."""
    deferred: list[PendingChange] = field(default_factory=list)
    """Changes kept back for drones whose link is down (goal changes), handed over when they rejoin."""
    replan_running: bool = False
    """A replan job is in the planner process now."""
    replan_started_s: float = 0.0
    replan_failures: int = 0
    planner_state: str = "ok"
    """ok, restarting (its process died; the next job starts a new one), down (failed again and again)."""
    diverge: dict[int, int | None] = field(default_factory=dict)
    """id of a merged route -> the step from which it differs from what the vehicle flies (its prefix's end)."""
    known_closures: list[Closure] = field(default_factory=list)
    """Every closure learnt (announced, reported), applied by the replanner or not: the guard's world."""
    guard_cache: tuple[tuple[int, int], World] | None = None
    rescued: dict[str, Route] = field(default_factory=dict)
    """Drones sent to a pad (or their goal) by the low-fuel rule: their route from the rescue planner."""

    replan_latency_ms: list[float] = field(default_factory=list)
    upload_latency_ms: list[float] = field(default_factory=list)
    command_latency_ms: list[float] = field(default_factory=list)
    """Round trips of mode commands (launch, holds): how early a safety hold must be sent."""
    rescue_latency_ms: list[float] = field(default_factory=list)
    lag_ms: list[float] = field(default_factory=list)
    """How far into a step the loop processed it (the shell measures it)."""
    replans_by_reason: dict[str, int] = field(default_factory=dict)
    stale_steps: int = 0
    """Steps flown on a route older than the newest plan (an upload landing after the routes diverge)."""

    # --- configuration read everywhere -----------------------------------------------------------------

    @property
    def world(self) -> World:
        """The mission's world as planned (the learnt one is ``airspace.world``)."""
        return self.mission.world

    @property
    def step_s(self) -> float:
        return self.mission.options.step_s

    @property
    def wall_step_s(self) -> float:
        """Wall seconds a mission step lasts."""
        return self.step_s / self.rate if isinstance(self.clock, TelemetryClock) else self.step_s

    # --- the outbox ------------------------------------------------------------------------------------

    def emit(self, kind: str, drone: str | None, message: str, **data: object) -> None:
        """A line for the event log."""
        self.outbox.append(EventRecord(max(self.step, -1), kind, drone, message, dict(data)))

    def act(self, action: Action) -> None:
        self.outbox.append(action)

    def take(self) -> list[Action]:
        """The actions asked for since the last call (the core's answer to an event)."""
        actions, self.outbox = self.outbox, []
        return actions

    # --- operations more than one rule needs -------------------------------------------------------------

    def wake_replanner(self) -> None:
        """Have the replan worker look for work now (changes, deviations)."""
        self.act(WakeReplanner())

    def replan_from(self, drone: DroneRuntime, state: RouteStep, seq: int | None = None) -> None:
        """Replan ``drone`` from ``state`` (where it is, or holds): the next replan job starts it there."""
        drone.replan_from(state, seq)
        self.wake_replanner()

    def land_now(self, drone_id: str, kind: str, why: str) -> None:
        """LAND one drone; ``kind`` and ``why`` are the event-log line (operator or a safety rule)."""
        drone = self.drones.get(drone_id)
        if drone is not None:
            self.act(Land(drone_id))
            if drone.life.airborne:
                drone.life.to(Phase.LANDING)
            self.emit(kind, drone_id, why)

    def start_upload(self, drone: DroneRuntime, route: Route, fresh: bool = False) -> None:
        """Upload ``route`` now, or right after the upload in flight (a newer plan supersedes a queued one).

        An upload in flight is not cancelled: under packet loss an upload takes seconds, and cancelling it
        for every newer plan could starve the vehicle of any new mission at all. Only a replan after a
        deviation (``fresh``) cancels it: the plan in flight starts from where the vehicle is not.
        """
        drone.route = route
        if drone.uploading and not fresh:
            drone.queued = route
            return
        drone.queued = None
        drone.upload_serial += 1
        self.act(UploadRoute(drone.id, route, drone.upload_serial, replace=drone.uploading))
        drone.uploading = True

    # --- the world the guard judges by ------------------------------------------------------------------

    def note_closures(self, changes: list[PendingChange]) -> None:
        """Remember every closure learnt (the guard sees it at once, before any replan has applied it).

        Not the obstacles a vehicle reports: its autopilot already holds short of them, and the deviation check
        replans it from where it holds. A LOITER on top of that only makes its flight lag its new route (a
        neighbour may then meet it).
        """
        for kind, change, _ in changes:
            if kind != "obstacle" and isinstance(change, ClosureChange):
                self.known_closures.append(change.closure)

    def guard_world(self) -> World:
        """The believed world plus every closure learnt that the replanner has not applied yet."""
        base = self.airspace.world
        key = (id(base), len(self.known_closures))
        cached = self.guard_cache
        if cached is not None and cached[0] == key:
            return cached[1]
        applied = set(base.closures)
        world = base
        for closure in self.known_closures:
            if closure not in applied:
                world = world.with_closure(closure)
        self.guard_cache = (key, world)
        return world

    def unapplied_closures(self) -> list[Closure]:
        applied = set(self.airspace.world.closures)
        return [c for c in self.known_closures if c not in applied]

    # --- leads and margins, from the measured latencies ----------------------------------------------------

    def effective_lead(self) -> int:
        """The lead used for replans: run.lead_steps, or more when replanning plus uploading has been slower.

        A route may change only after the vehicle can have it: the lead must cover the replan and the
        upload. The recent p90 of both (in steps, plus one for the step in progress) raises it when needed.
        """
        if not self.replan_latency_ms and not self.upload_latency_ms:
            return self.lead
        # Capped (in reroute_steps): a prediction much longer than that drifts (holds burning fuel, stale items);
        # a late upload is caught by the deviation check anyway.
        return max(self.lead, self.reroute_steps())

    def reroute_steps(self) -> int:
        """Steps from now before a route replanned now can be flown: the recent p90 replan plus upload time, in
        steps, plus one for the step in progress (the measured part of effective_lead, without its floor)."""
        recent = self.replan_latency_ms[-20:]
        uploads = self.upload_latency_ms[-20:]
        need_s = ((percentile(recent, 90) if recent else 0.0) + (percentile(uploads, 90) if uploads else 0.0)) / 1000.0
        return min(MAX_LEAD_STEPS, math.ceil(need_s / self.wall_step_s) + 1)

    def hold_lead(self) -> int:
        """The lead of a replan from a hold: all of the recent replan and upload latency, not capped.

        A held drone's state is known exactly (it stays put), so a long prediction does not drift; a route from
        the hold that comes after its hold is over cannot be flown (it is asked again, with the latency
        measured meanwhile), so the typical (median) replan is counted, not the p90: every step of hold burns
        fuel. On fleet100's storm the p90 (one 1.3 s storm job among 0.1 s ones) would start the routes from the
        holds 18 steps ahead, after more holding than the tanks hold.
        """
        recent = self.replan_latency_ms[-20:]
        uploads = self.upload_latency_ms[-20:]
        need_s = ((percentile(recent, 50) if recent else 0.0) + (percentile(uploads, 90) if uploads else 0.0)) / 1000.0
        return max(self.lead, min(MAX_HOLD_LEAD_STEPS, math.ceil(need_s / self.wall_step_s) + 2))

    def guard_need_steps(self) -> float:
        """Steps a safety command needs to take effect: the p90 mode-command round trip plus the p95 loop lag.

        A hold must take effect before the tick that carries the drone past its hold cell, i.e. by the start of
        step ``hold_step + 1``. Checked at each step ``s``, it is sent when waiting one more step would leave
        less than this: ``s + 1 + need > hold_step + 1``. Not a step earlier: that holds drones whose avoiding
        route is still uploading under 20% loss (in the dynamic scenario, one that then lands a step later).
        """
        commands_ms = self.command_latency_ms[-50:]
        need_s = (percentile(commands_ms, 90) / 1000.0 if commands_ms else DEFAULT_COMMAND_S)
        lag = self.lag_ms[-50:]
        need_s += percentile(lag, 95) / 1000.0 if lag else 0.0
        wall_step_s = self.wall_step_s
        return need_s / wall_step_s + max(GUARD_SLACK_STEPS, GUARD_SLACK_S / wall_step_s)

    def landing_reserve(self) -> float:
        """Fuel below which a drone off its plan with no route lands: EMERGENCY_RESERVE_FUEL, or more when the
        LAND needs longer to arrive (the command latency and the loop lag in steps, each hovering step burning
        1.0).

        With a loop a step behind (fleet100's storm, another process taking a core) drones landing at 2.0 run
        dry before the LAND arrives.
        """
        return max(EMERGENCY_RESERVE_FUEL, HOVER_BURN * (math.ceil(self.guard_need_steps()) + 1))

    def pinned_drones(self) -> frozenset[str]:
        """Drones whose link is down (or rescued): they fly their last uploaded mission, which stays reserved."""
        return frozenset(d.id for d in self.drones.values()
                         if not d.ended and (not d.link.is_up or d.id in self.rescued))
