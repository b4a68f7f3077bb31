"""Per-drone runtime of the flight controller: telemetry in, deviations out, the drone's view for snapshots.

The loop is groundctl.controller's, replans and uploads groundctl.replanning's, links groundctl.fleet_links'.
"""

from __future__ import annotations

import asyncio
import math
from collections import deque
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import TYPE_CHECKING

from pymavlink.dialects.v20 import ardupilotmega as mavlink2

from groundctl.deviation import Observation
from groundctl.drone_life import DroneLife, Phase
from groundctl.fleet_state import DroneView, FleetSnapshot
from groundctl.link import Message, VehicleLink
from groundctl.missionclock import TelemetryClock, VehicleClock
from groundctl.telemetry import VehicleTelemetry
from groundctl.tracking import (
    DroneTrack,
    predict_flight,
    remaining_waypoints,
    route_step_at,
    snap_position,
)
from planner.missionfile.model import DroneSpec
from planner.replan.changes import StateChange
from planner.world.autopilot import HOVER_BURN, hold_burn
from planner.world.grid import World
from planner.world.route import Route, RouteStep
from planner.world.types import WAIT, Cell

if TYPE_CHECKING:
    from groundctl.controller import FleetController
    from groundctl.controller_host import ControllerHost

ADSB_VELOCITY_FLAGS = mavlink2.ADSB_FLAGS_VALID_HEADING | mavlink2.ADSB_FLAGS_VALID_VELOCITY
TIME_STAMPED = ("GLOBAL_POSITION_INT", "LOCAL_POSITION_NED", "ATTITUDE", "SYSTEM_TIME")


EMERGENCY_RESERVE_FUEL = 2.0
"""Fuel below which a drone that is off its plan, with no new route yet, lands where it is (a hold off a
pad burns 1.0 * alpha a step: this leaves the one or two steps a LAND needs)."""


def landing_reserve(ctl: object) -> float:
    """Fuel below which a drone off its plan with no route lands: EMERGENCY_RESERVE_FUEL, or more when the LAND
    needs longer to arrive (the command latency and the loop lag in steps, each hovering step burning 1.0).

    With a loop a step behind (fleet100's storm, another process taking a core) drones landing at 2.0 run dry
    before the LAND arrives.
    """
    need: Callable[[], float] | None = getattr(ctl, "guard_need_steps", None)
    if need is None:
        return EMERGENCY_RESERVE_FUEL
    return max(EMERGENCY_RESERVE_FUEL, HOVER_BURN * (math.ceil(need()) + 1))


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
    upload: asyncio.Task[None] | None = None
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

    # --- telemetry -------------------------------------------------------------------------------------

    def on_message(self, ctl: FleetController, msg: Message) -> None:
        kind = msg.get_type()
        clock = ctl.clock
        if kind in TIME_STAMPED and isinstance(clock, VehicleClock):
            clock.observe(msg.time_boot_ms, self.id)  # each vehicle's boot clock, mapped onto the fleet's
        elif kind in TIME_STAMPED:
            clock.observe(msg.time_boot_ms)  # a clock that does not use the stamps ignores it
        if ctl.ardupilot is not None and not self.fast and ctl.ardupilot.on_message(ctl, self, msg):
            return  # a real ArduPilot vehicle: judged against its trajectory (groundctl.ardupilot_flight)
        if not clock.known() or (isinstance(clock, TelemetryClock) and clock.t0_step is None):
            return
        if kind == "GLOBAL_POSITION_INT":
            self._on_position(ctl, clock.step_of(msg.time_boot_ms))
        elif kind == "BATTERY_STATUS":
            self._on_battery(ctl, clock.step())
        elif kind == "WIND":
            self._on_wind(ctl, clock.step())
        elif kind == "ADSB_VEHICLE":
            self._on_adsb(ctl, msg, clock.step())
        elif kind == "STATUSTEXT":
            self._on_text(ctl, msg, clock.step())

    def _on_position(self, ctl: FleetController, step: int) -> None:
        t = self.telemetry
        if t.lat_deg is None or t.lon_deg is None or t.alt_m is None:
            return
        airborne = t.airborne or (t.landed_state is None and (t.relative_alt_m or 0.0) > 1.0)
        self.was_airborne = self.was_airborne or airborne
        if not airborne:
            return
        frame = ctl.world.frame
        snap = snap_position(frame, t.lat_deg, t.lon_deg, t.alt_m)
        self.track.record(step, snap.cell, None)
        if self.state == "holding" and snap.cell is not None:
            ctl.held_seen(self, step, snap.cell)
        self._check(ctl, step, snap.cell, None, frame.geo_to_local_m(t.lat_deg, t.lon_deg, t.alt_m))

    def _on_battery(self, ctl: FleetController, now_step: int) -> None:
        fuel = self.telemetry.fuel(ctl.world.fuel.capacity)
        if fuel is None:
            return
        step = self.track.last_step
        # BATTERY_STATUS has no stamp: it describes the step of the position just before it, but only if the
        # clock agrees (no step boundary, no lost position in between); otherwise it is not judged.
        if step is not None and step == now_step:
            refuelled = self.track.record(step, None, fuel)
            self._check(ctl, step, None, fuel)
        else:
            refuelled = self.track.note_fuel(fuel)
        if refuelled and self.state == "flying":
            ctl._emit("refuel", self.id, f"fuel up to {fuel:.1f} at {tuple(self.track.last_cell or ())}")

    def _check(self, ctl: FleetController, step: int, cell: Cell | None, fuel: float | None,
               local_m: tuple[float, float, float] | None = None) -> None:
        route = self.flying
        if route is None or self.state != "flying" or self.deviation is not None or ctl.paused:
            return
        t = self.telemetry
        seen = Observation(step, cell, fuel, t.landed_state == mavlink2.MAV_LANDED_STATE_LANDING, t.mission_seq,
                           local_m)
        deviation = ctl.deviation_policy.judge(self.id, route, seen)
        if deviation is None:
            return
        ctl._emit("deviation", self.id, deviation.describe(), what=deviation.kind,
                  observed=deviation.observed_cell, planned=deviation.planned_cell)
        ctl.replan_from(self, RouteStep(step, deviation.observed_cell, deviation.observed_fuel
                                        if deviation.observed_fuel is not None else deviation.planned_fuel),
                        current_item(self.telemetry))

    def _on_wind(self, ctl: FleetController, step: int) -> None:
        cell = self.track.cells.get(step)
        route = self.flying
        if cell is None or self.state != "flying" or route is None or not route.start.step <= step < route.end.step:
            return  # a report we cannot pin to a cell at this very step (or taken on the ground) is not learnt
        frame = ctl.world.frame
        wind = self.telemetry.wind_cells(frame.cell_m, frame.cell_up_m, ctl.step_s)
        if wind is not None:
            ctl.airspace.report_wind(cell, step, wind)

    def _on_adsb(self, ctl: FleetController, msg: Message, step: int) -> None:
        frame, step_s = ctl.world.frame, ctl.step_s
        cell = frame.geo_to_cell(msg.lat / 1e7, msg.lon / 1e7, msg.altitude / 1000.0)
        velocity = None
        if msg.flags & ADSB_VELOCITY_FLAGS == ADSB_VELOCITY_FLAGS:
            hv = msg.hor_velocity / 100.0
            heading = math.radians(msg.heading / 100.0)

            def cells(v: float, size: float) -> int:
                return max(-1, min(1, round(v * step_s / size)))

            velocity = (cells(hv * math.sin(heading), frame.cell_m), cells(hv * math.cos(heading), frame.cell_m),
                        cells(msg.ver_velocity / 100.0, frame.cell_up_m))
        known = msg.ICAO_address in ctl.airspace.tracks and ctl.airspace.tracks[msg.ICAO_address].predicted
        callsign = msg.callsign.rstrip("\x00").strip() if isinstance(msg.callsign, str) else ""
        predicted = ctl.airspace.report_traffic(msg.ICAO_address, callsign, cell, step, velocity)
        if predicted is not None and not known:
            ctl._emit("airspace", None, f"traffic {predicted.ident} seen at {tuple(cell)} moving "
                      f"{tuple(predicted.velocity)}", icao=msg.ICAO_address)

    def _on_text(self, ctl: FleetController, msg: Message, step: int) -> None:
        text = msg.text.rstrip("\x00") if isinstance(msg.text, str) else ""
        cell = ctl.airspace.report_obstacle(text, step)
        if cell is not None:
            ctl._emit("airspace", self.id, f"obstacle reported at {tuple(cell)}", cell=cell)
        elif text.startswith("Crash") and not self.ended:
            self.life.to(Phase.FAILED)
            ctl._emit("failed", self.id, text)

    # --- per step --------------------------------------------------------------------------------------

    def on_step(self, ctl: FleetController, step: int) -> None:
        up = self.link.is_up
        if up != self.link_was_up:
            self.link_was_up = up
            if up:
                ctl._emit("link-restored", self.id, "link back: it rejoins (tracked and replanned again)")
                ctl.rejoin(self)
            else:
                ctl._emit("link-lost", self.id, f"silent ({self.link.last_error or 'no telemetry'}); "
                          "it keeps flying its uploaded mission, its plan stands for it")
        if self.track.last_fuel is not None:
            self.fuel_history.append(self.track.last_fuel)
        self._park_before_fuel_out(ctl)
        self._land_before_fuel_out(ctl)
        t = self.telemetry
        if self.ended or not self.was_airborne or t.landed_state != mavlink2.MAV_LANDED_STATE_ON_GROUND:
            return
        self.landed_step = max(self.track.cells) if self.track.cells else step  # its last step airborne
        cell = self.track.last_cell
        if t.lat_deg is not None and t.lon_deg is not None and t.alt_m is not None:
            cell = ctl.world.frame.geo_to_cell(t.lat_deg, t.lon_deg, t.alt_m)  # where it touched down
        route = self.flying or self.route
        land_seq = len(route.steps) + 1 if route is not None else None  # home, takeoff .. waypoints, LAND
        # Its mission's LAND item counts only when it flew its mission down, not when it was told to land where it
        # was (a safety rule, the operator: its item number says nothing then).
        by_item = t.mission_seq is not None and t.mission_seq == land_seq and self.state != "landing"
        at_end = route is not None and ((cell is not None and (cell[0], cell[1]) == tuple(route.end.cell[:2]))
                                        or by_item)
        if at_end and route is not None and tuple(route.end.cell) == tuple(self.goal) and not self.parked:
            self.life.to(Phase.ARRIVED)
            ctl._emit("arrival", self.id, f"landed at its goal {tuple(self.goal)}")
        elif at_end and self.parked:
            self.life.to(Phase.PARKED)
            ctl._emit("parked", self.id, f"landed on pad {tuple(route.end.cell)}")  # type: ignore[union-attr]
        else:
            self.life.to(Phase.LANDED)
            ctl._emit("arrival", self.id, f"landed away from its goal, at {tuple(cell or ())}")

    def _land_before_fuel_out(self, ctl: FleetController) -> None:
        """Last resort: off its plan (no new route yet) with the tank nearly dry, land where it is.

        Before that, below the fuel the nearest pad needs, the low-fuel rule (``_park_before_fuel_out``,
        groundctl.low_fuel) has tried to route it to the nearest pad it can reach.

        A storm announced 1 s ahead on fleet100 makes replans take seconds while the drones they are for hold
        at the storm's edge, burning a unit a step: without this they fall out of the sky. Landing away from
        the goal is a failed delivery, not a crash.
        """
        fuel = self.track.last_fuel
        if self.ended or self.state not in ("flying", "holding") or self.deviation is None or fuel is None:
            return
        if fuel < landing_reserve(ctl):
            ctl.land_now(self.id, "safety", f"fuel {fuel:.1f} with no new route yet: landing where it is")

    def _park_before_fuel_out(self, ctl: FleetController) -> None:
        """Off its plan with less fuel than the nearest pad needs: routed there (groundctl.low_fuel)."""
        fuel = self.track.last_fuel
        if self.ended or self.state not in ("flying", "holding") or self.deviation is None or fuel is None:
            return
        if fuel >= landing_reserve(ctl):
            ctl.low_fuel(self, fuel)

    def state_change(self, ctl: ControllerHost, now: int, world: World | None = None) -> StateChange | None:
        """The StateChange for a pending deviation: the state predicted ``lead`` steps from now."""
        if self.deviation is None or self.deviation_sent or self.flying is None:
            return None
        self.deviation_sent = True
        observed = self.deviation
        fuel = self.track.fuel.get(observed.step)
        if fuel is not None:  # the battery reading of that step came after the position
            observed = RouteStep(observed.step, observed.cell, fuel)
        route = self.flying
        self.prefix_hold = self.state == "holding" and self.hold_cell is not None
        world = world if world is not None else ctl.airspace.world
        lead = ctl.effective_lead()
        if self.prefix_hold:
            assert self.hold_cell is not None  # prefix_hold says so (set just above)
            lead = ctl.hold_lead()
            burn = hold_burn(world, self.hold_cell)
            if burn > 0:
                # A route that starts after the tank is half spent on holding cannot go far: ask for an earlier
                # start (if it comes late, it is asked again with the latency measured meanwhile).
                lead = min(lead, max(ctl.lead, int(observed.fuel / (2.0 * burn))))
        until = max(now + lead, observed.step)
        if self.prefix_hold:
            # Held in LOITER by the safety rules: it stays where it is until the new route is on board.
            prefix = [RouteStep(observed.step, Cell(*self.hold_cell), observed.fuel)]  # type: ignore[misc]
        else:
            waypoints = remaining_waypoints(route, self.deviation_seq, observed.step)
            predicted, _ = predict_flight(world, observed, waypoints, until)
            prefix = [observed, *predicted]
        while prefix[-1].step < until:  # blocked or out of waypoints: it holds there, burning
            # Marked as waits so that the upload makes it hold (param1 = step_s) rather than skip ahead:
            # the emulator's hold off a pad burns HOVER_BURN * alpha (docs/emulator.md).
            last = prefix[-1]
            burn = hold_burn(world, last.cell)
            prefix.append(RouteStep(last.step + 1, last.cell, max(0.0, round(last.fuel - burn, 9)), WAIT,
                                    (0, 0, 0), burn))
        self.prefix = prefix
        end = prefix[-1]
        ctl._emit("info", self.id, f"replanning from {tuple(end.cell)} with fuel {end.fuel:.2f} at step {end.step}"
                  f" (seen at {tuple(observed.cell)} at step {observed.step})")
        # Its flight until then is held for it: the replanner moves whoever it would meet.
        return StateChange(self.id, end.cell, end.fuel, end.step, flown=tuple(prefix))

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


# --- snapshot ----------------------------------------------------------------------------------


def make_snapshot(ctl: ControllerHost) -> FleetSnapshot:
    step = ctl.step
    links_up = sum(1 for d in ctl.drones.values() if d.link.is_up)
    time_s = step * ctl.step_s
    epoch = ctl.airspace.world.wind.epoch_index(max(step, 0))
    return FleetSnapshot(ctl.mission.name, step, time_s, epoch, links_up, len(ctl.drones), ctl.paused,
                         ctl.finished, tuple(d.view(step, ctl.world.fuel.capacity) for d in ctl.drones.values()),
                         ctl.airspace.view(max(step, 0)))
