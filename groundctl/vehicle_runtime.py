"""One drone as the flight core tracks it (`DroneRuntime`), and the route arithmetic of its uploads.

The rules that change it are the core's (groundctl.drone_watch, guard, low_fuel, replanning); its link and
telemetry objects are filled by the shell (groundctl.fleet_links).
"""

from __future__ import annotations

from collections import deque
from dataclasses import dataclass, field

from groundctl.drone_life import DroneLife
from groundctl.fleet_state import DroneView
from groundctl.link import VehicleLink
from groundctl.telemetry import VehicleTelemetry
from groundctl.tracking import DroneTrack, route_step_at
from planner.missionfile.model import DroneSpec
from planner.world.route import Route, RouteStep
from planner.world.types import Cell

TIME_STAMPED = ("GLOBAL_POSITION_INT", "LOCAL_POSITION_NED", "ATTITUDE", "SYSTEM_TIME")
"""Messages that carry time_boot_ms (the mission clock observes their stamps)."""


def current_item(telemetry: VehicleTelemetry) -> int | None:
    """The item the vehicle flies to: MISSION_CURRENT, or one past the last MISSION_ITEM_REACHED if later
    (reached reports come at once; a streamed MISSION_CURRENT can be a few steps old)."""
    reached = telemetry.reached[-1] + 1 if telemetry.reached else None
    seqs = [s for s in (telemetry.mission_seq, reached) if s is not None]
    return max(seqs) if seqs else None


def merge_route(full: Route | None, prefix: list[RouteStep] | None, new: Route) -> Route:
    """The whole route to upload: the old route before the change, the predicted prefix, the new part.

    Mission items stay aligned with route steps (item seq = step index + 1 from the original start), so the
    vehicle's current item keeps its meaning across an upload.
    """
    if full is None or new.start.step < full.start.step:
        return new
    start = full.start.step
    if prefix:
        # The prefix's last entry is the new route's start state, with the action that leads there (the
        # replanner's start entry has none): keep the prefix's, so a hold stays a hold item.
        steps = list(full.steps[:max(0, prefix[0].step - start)]) + prefix + list(new.steps[1:])
    else:
        steps = list(full.steps[:max(0, new.start.step - start)]) + list(new.steps)
    if any(s.step != steps[0].step + i for i, s in enumerate(steps)):
        return new
    return Route(tuple(steps))


def seq_for_step(route: Route, step: int, n_items: int) -> int:
    """The mission item the vehicle flies towards at ``step`` (item 1 is the start cell, LAND the last)."""
    return max(1, min(n_items - 1, step - route.start.step + 1))


def divergence_step(old: Route, new: Route) -> int | None:
    """The first step at which the two routes put the drone in different cells (None: identical)."""
    first = min(old.start.step, new.start.step)
    last = max(old.end.step, new.end.step)
    for step in range(first, last + 1):
        if old.cell_at(step) != new.cell_at(step):
            return step
    return None


@dataclass
class DroneRuntime:
    """One drone as the controller tracks it."""

    spec: DroneSpec
    link: VehicleLink
    telemetry: VehicleTelemetry
    goal: Cell
    track: DroneTrack
    route: Route | None = None
    """The newest plan (whole route from the original start)."""
    flying: Route | None = None
    """The route on the vehicle (last confirmed upload)."""
    unsent: Route | None = None
    """A plan whose upload failed (sent again when the link is back)."""
    uploading: bool = False
    """An upload is on its way (the shell runs it; an AUTO that completes it counts as part of it)."""
    upload_serial: int = 0
    """The number of its newest upload (an outcome for an older one is stale)."""
    queued: Route | None = None
    """A newer plan waiting for the upload in flight to finish."""
    life: DroneLife = field(default_factory=DroneLife)
    """Its phase (groundctl.drone_life): every change is checked against the transition table."""
    replans: int = 0
    parked: bool = False
    deviation: RouteStep | None = None
    """The observed state of a deviation waiting for its replan (checks pause meanwhile)."""
    deviation_sent: bool = False
    deviation_seq: int | None = None
    prefix: list[RouteStep] | None = None
    kept_until: int | None = None
    """The last step of the prefix kept by its latest deviation replan (its old mission flown until then)."""
    kept_flight: tuple[RouteStep, ...] = ()
    """That prefix, as predicted for the replan: a fact no replan changes, judged by the safety rules until it
    ends (groundctl.guard)."""
    deviation_streak: int = 0
    """Deviations in a row, each before the end of the prefix kept by the replan of the one before."""
    optimal: Route | None = None
    planning_ms: float = 0.0
    was_airborne: bool = False
    link_was_up: bool = True
    landed_step: int | None = None
    fuel_history: deque[float] = field(default_factory=lambda: deque(maxlen=120))
    hold_cell: Cell | None = None
    """Where the safety rules hold it (LOITER; state ``holding``); None when not held."""
    hold_since: int = 0
    """The step from which it holds at ``hold_cell`` (reports of later steps elsewhere correct it)."""
    hold_plan: Route | None = None
    """The route planned from its hold: once it is on the vehicle, it goes back to AUTO."""
    hold_until: int | None = 0
    """The last step of the hold in ``hold_plan`` (a hold plan confirmed later than that is not flown); None:
    ``hold_plan`` is an avoiding route that was uploading when the hold began, flown whenever it lands."""
    prefix_hold: bool = False
    """The pending prefix is a hold in place (not a prediction of its mission)."""
    guard_busy: bool = False
    """A safety command (LOITER, AUTO) is on its way."""
    pad_asked: bool = False
    """The low-fuel rule has looked for a pad for it (once per flight)."""
    guard_asked: bool = False
    """The safety rules asked for a replan of its route since its last confirmed upload."""
    auto_heartbeats: int | None = None
    """Heartbeats counted when its launch's AUTO (or its last re-arm) was answered (None: not launched yet)."""
    rearms: int = 0
    """Re-arms of a launch that did not take (groundctl.flight_core)."""
    rearming: bool = False
    """A re-arm and AUTO are on their way."""

    @property
    def id(self) -> str:
        return self.spec.id

    def replan_from(self, state: RouteStep, seq: int | None = None) -> None:
        """Mark it for a replan from ``state`` (where it is, or holds); its checks pause until the new route is
        on board. ``seq``: the item it flies to, for the prediction of its mission meanwhile (None: it holds)."""
        self.deviation = state
        self.deviation_sent = False
        self.deviation_seq = seq

    @property
    def state(self) -> str:
        """Its phase as the front ends show it."""
        return self.life.shown

    @property
    def ended(self) -> bool:
        """Landed, failed or lost: nothing more happens to it."""
        return self.life.ended

    @property
    def status(self) -> str:
        """How its flight ended for the report (``flying`` while it has not)."""
        return self.life.outcome

    @property
    def fast(self) -> bool:
        """Flown on the bundled emulator over loopback (shorter protocol timeouts)."""
        return self.spec.endpoint is None

    def take_prefix(self, new_start_step: int) -> list[RouteStep] | None:
        prefix, self.prefix = self.prefix, None
        if prefix and prefix[-1].step == new_start_step:
            return prefix
        return None

    def view(self, step: int, capacity: float) -> DroneView:
        route = self.route
        remaining: tuple[Cell, ...] = ()
        next_wp = eta = None
        if route is not None and not self.ended:
            remaining = tuple(s.cell for s in route.steps if s.step >= step)
            nxt = route_step_at(route, step + 1)
            next_wp = nxt.cell if nxt is not None else None
            eta = max(0, route.end.step - step)
        t = self.telemetry
        text = (f"mode {t.custom_mode} {'armed' if t.armed else 'disarmed'} seq {t.mission_seq} "
                f"fuel {self.track.last_fuel if self.track.last_fuel is not None else '-'}")
        state = "lost" if self.link.state == "lost" and not self.ended else self.state
        return DroneView(self.id, state, self.track.last_cell, self.goal, self.track.last_fuel, capacity, next_wp,
                         eta, self.replans,
                         self.link.is_up, remaining, tuple(self.fuel_history), text)
