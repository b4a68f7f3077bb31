"""A drone's telemetry and each step, as the flight core judges them: the rules that watch one drone.

Position and battery reports are judged against the route on board (the deviation policy); a deviation teaches
the airspace the wind of the cell it was pushed out of, and deviations in a row that never pass the prefix kept
for them hold the drone (a livelock); WIND, ADS-B and obstacle reports are learnt by the airspace; each step
sees its link lost or back, its fuel against the low-fuel and landing reserves, and its touchdown. Owned by
groundctl.flight_core.FlightCore.
"""

from __future__ import annotations

import math

from pymavlink.dialects.v20 import ardupilotmega as mavlink2

from groundctl.core_state import CoreState
from groundctl.deviation import GridDeviation, Observation
from groundctl.drone_life import Phase
from groundctl.flight_actions import Hold
from groundctl.guard import Guard
from groundctl.link import Message
from groundctl.low_fuel import LowFuelRule
from groundctl.missionclock import TelemetryClock
from groundctl.replanning import Replanning
from groundctl.tracking import route_step_at, snap_position, wind_from_deviation
from groundctl.vehicle_runtime import DroneRuntime, current_item
from planner.world.route import Route, RouteStep
from planner.world.types import WAIT, Cell

ADSB_VELOCITY_FLAGS = mavlink2.ADSB_FLAGS_VALID_HEADING | mavlink2.ADSB_FLAGS_VALID_VELOCITY

LIVELOCK_DEVIATIONS = 3
"""This many deviations in a row, each before the end of the prefix the previous replan kept, and the drone is
held (LOITER) and replanned from the hold instead (docs/flight.md, Deviation livelock)."""


class DroneWatch:
    """Telemetry and per-step rules of each drone."""

    def __init__(self, flight: CoreState, guard: Guard, replanning: Replanning, low_fuel: LowFuelRule) -> None:
        self.flight = flight
        self.guard = guard
        self.replanning = replanning
        self.low_fuel = low_fuel

    def on_message(self, drone: DroneRuntime, msg: Message) -> None:
        """A message of ``drone``'s telemetry (its VehicleTelemetry has taken it in already)."""
        flight = self.flight
        clock = flight.clock
        kind = msg.get_type()
        if not clock.known() or (isinstance(clock, TelemetryClock) and clock.t0_step is None):
            return
        if kind == "GLOBAL_POSITION_INT":
            self._on_position(drone, clock.step_of(msg.time_boot_ms))
        elif kind == "BATTERY_STATUS":
            self._on_battery(drone, clock.step())
        elif kind == "WIND":
            self._on_wind(drone, clock.step())
        elif kind == "ADSB_VEHICLE":
            self._on_adsb(drone, msg, clock.step())
        elif kind == "STATUSTEXT":
            self._on_text(drone, msg, clock.step())


    def _on_position(self, drone: DroneRuntime, step: int) -> None:
        flight = self.flight
        t = drone.telemetry
        if t.lat_deg is None or t.lon_deg is None or t.alt_m is None:
            return
        airborne = t.airborne or (t.landed_state is None and (t.relative_alt_m or 0.0) > 1.0)
        drone.was_airborne = drone.was_airborne or airborne
        if not airborne:
            return
        frame = flight.world.frame
        snap = snap_position(frame, t.lat_deg, t.lon_deg, t.alt_m)
        drone.track.record(step, snap.cell, None)
        if drone.state == "holding" and snap.cell is not None:
            self.guard.held_seen(drone, step, snap.cell)
        self._check(drone, step, snap.cell, None, frame.geo_to_local_m(t.lat_deg, t.lon_deg, t.alt_m))

    def _on_battery(self, drone: DroneRuntime, now_step: int) -> None:
        flight = self.flight
        fuel = drone.telemetry.fuel(flight.world.fuel.capacity)
        if fuel is None:
            return
        step = drone.track.last_step
        # BATTERY_STATUS has no stamp: it describes the step of the position just before it, but only if the
        # clock agrees (no step boundary, no lost position in between); otherwise it is not judged.
        if step is not None and step == now_step:
            refuelled = drone.track.record(step, None, fuel)
            self._check(drone, step, None, fuel)
        else:
            refuelled = drone.track.note_fuel(fuel)
        if refuelled and drone.state == "flying":
            flight.emit("refuel", drone.id, f"fuel up to {fuel:.1f} at {tuple(drone.track.last_cell or ())}")

    def _check(self, drone: DroneRuntime, step: int, cell: Cell | None, fuel: float | None,
               local_m: tuple[float, float, float] | None = None) -> None:
        flight = self.flight
        route = drone.flying
        if route is None or drone.state != "flying" or drone.deviation is not None or flight.paused:
            return
        t = drone.telemetry
        seen = Observation(step, cell, fuel, t.landed_state == mavlink2.MAV_LANDED_STATE_LANDING, t.mission_seq,
                           local_m)
        deviation = flight.deviation_policy.judge(drone.id, route, seen)
        if deviation is None:
            return
        flight.emit("deviation", drone.id, deviation.describe(), what=deviation.kind,
                  observed=deviation.observed_cell, planned=deviation.planned_cell)
        if deviation.kind == "position" and isinstance(flight.deviation_policy, GridDeviation):
            # The model of the move is the grid's (a cell a step): a vehicle judged in metres flies otherwise.
            self._learn_wind(drone, route, step, deviation.observed_cell)
        observed = RouteStep(step, deviation.observed_cell, deviation.observed_fuel
                             if deviation.observed_fuel is not None else deviation.planned_fuel)
        within = drone.kept_until is not None and step <= drone.kept_until
        drone.deviation_streak = drone.deviation_streak + 1 if within else 1
        if drone.deviation_streak >= LIVELOCK_DEVIATIONS and self._hold_out_of_livelock(drone, observed):
            return
        flight.replan_from(drone, observed, current_item(drone.telemetry))

    def trajectory_deviation(self, drone: DroneRuntime, observed: RouteStep, message: str, planned: Cell) -> None:
        """A real vehicle off its trajectory (judged in metres by groundctl.ardupilot_flight): logged, and
        replanned from where it is (it flies in GUIDED: no mission item to predict it by meanwhile)."""
        flight = self.flight
        if drone.state != "flying" or drone.deviation is not None or flight.paused:
            return
        flight.emit("deviation", drone.id, message, what="position", observed=observed.cell, planned=planned)
        flight.replan_from(drone, observed)

    def _learn_wind(self, drone: DroneRuntime, route: Route, step: int, observed: Cell) -> None:
        """The wind of the cell its autopilot's move entered, from where it was seen a step before (on route).

        A cell whose wind carries every drone on (or pushes it out) is never a cell a WIND report is taken in:
        without this the belief there stays wrong, and every replan routes through it again.
        """
        flight = self.flight
        before = drone.track.cells.get(step - 1)
        planned_before, planned = route_step_at(route, step - 1), route_step_at(route, step)
        if before is None or planned_before is None or planned is None \
                or tuple(before) != tuple(planned_before.cell):
            return  # not seen on its route a step before: its waypoint then is not known
        learnt = wind_from_deviation(flight.airspace.world, before, step - 1, planned.cell, planned.action == WAIT,
                                     observed)
        if learnt is None:
            return
        cell, wind = learnt
        if flight.airspace.report_wind(cell, step - 1, wind):
            flight.emit("airspace", drone.id, f"wind {wind} at {tuple(cell)} learnt from its deviation",
                        cell=cell, wind=wind, from_step=step - 1)

    def _hold_out_of_livelock(self, drone: DroneRuntime, observed: RouteStep) -> bool:
        """Deviations in a row inside the prefixes kept for it: LOITER, and the replan starts from the hold.

        Each deviation replan keeps a prefix of its old mission (the lead) predicted by the model; when the
        model keeps mispredicting it (a cell whose wind is not known), the prefix runs through the same place
        every time and the replans never converge. A hold is a prefix the model predicts exactly.
        """
        flight = self.flight
        if drone.state != "flying" or drone.guard_busy or not drone.link.is_up or not self.guard.hold_clear_now(drone):
            return False
        flight.emit("safety", drone.id, f"{drone.deviation_streak} deviations in a row inside the prefixes kept for "
                    "it: holding (LOITER), to be replanned from the hold")
        drone.deviation_streak, drone.kept_until = 0, None
        drone.replan_from(observed)
        drone.deviation_sent = True  # the replan starts from the hold, once it is confirmed
        drone.guard_busy = True
        flight.act(Hold(drone.id, None, None))
        return True

    def _on_wind(self, drone: DroneRuntime, step: int) -> None:
        flight = self.flight
        cell = drone.track.cells.get(step)
        route = drone.flying
        if cell is None or drone.state != "flying" or route is None or not route.start.step <= step < route.end.step:
            return  # a report we cannot pin to a cell at this very step (or taken on the ground) is not learnt
        frame = flight.world.frame
        wind = drone.telemetry.wind_cells(frame.cell_m, frame.cell_up_m, flight.step_s)
        if wind is not None:
            flight.airspace.report_wind(cell, step, wind)

    def _on_adsb(self, drone: DroneRuntime, msg: Message, step: int) -> None:
        flight = self.flight
        frame, step_s = flight.world.frame, flight.step_s
        cell = frame.geo_to_cell(msg.lat / 1e7, msg.lon / 1e7, msg.altitude / 1000.0)
        velocity = None
        if msg.flags & ADSB_VELOCITY_FLAGS == ADSB_VELOCITY_FLAGS:
            hv = msg.hor_velocity / 100.0
            heading = math.radians(msg.heading / 100.0)

            def cells(v: float, size: float) -> int:
                return max(-1, min(1, round(v * step_s / size)))

            velocity = (cells(hv * math.sin(heading), frame.cell_m), cells(hv * math.cos(heading), frame.cell_m),
                        cells(msg.ver_velocity / 100.0, frame.cell_up_m))
        known = msg.ICAO_address in flight.airspace.tracks and flight.airspace.tracks[msg.ICAO_address].predicted
        callsign = msg.callsign.rstrip("\x00").strip() if isinstance(msg.callsign, str) else ""
        predicted = flight.airspace.report_traffic(msg.ICAO_address, callsign, cell, step, velocity)
        if predicted is not None and not known:
            flight.emit("airspace", None, f"traffic {predicted.ident} seen at {tuple(cell)} moving "
                      f"{tuple(predicted.velocity)}", icao=msg.ICAO_address)

    def _on_text(self, drone: DroneRuntime, msg: Message, step: int) -> None:
        flight = self.flight
        text = msg.text.rstrip("\x00") if isinstance(msg.text, str) else ""
        cell = flight.airspace.report_obstacle(text, step)
        if cell is not None:
            flight.emit("airspace", drone.id, f"obstacle reported at {tuple(cell)}", cell=cell)
        elif text.startswith("Crash") and not drone.ended:
            drone.life.to(Phase.FAILED)
            flight.emit("failed", drone.id, text)

    # --- per step --------------------------------------------------------------------------------------

    def on_step(self, drone: DroneRuntime, step: int) -> None:
        flight = self.flight
        up = drone.link.is_up
        if up != drone.link_was_up:
            drone.link_was_up = up
            if up:
                flight.emit("link-restored", drone.id, "link back: it rejoins (tracked and replanned again)")
                self.replanning.rejoin(drone)
            else:
                flight.emit("link-lost", drone.id, f"silent ({drone.link.last_error or 'no telemetry'}); "
                          "it keeps flying its uploaded mission, its plan stands for it")
        if drone.track.last_fuel is not None:
            drone.fuel_history.append(drone.track.last_fuel)
        self._park_before_fuel_out(drone)
        self._land_before_fuel_out(drone)
        t = drone.telemetry
        if drone.ended or not drone.was_airborne or t.landed_state != mavlink2.MAV_LANDED_STATE_ON_GROUND:
            return
        drone.landed_step = max(drone.track.cells) if drone.track.cells else step  # its last step airborne
        cell = drone.track.last_cell
        if t.lat_deg is not None and t.lon_deg is not None and t.alt_m is not None:
            cell = flight.world.frame.geo_to_cell(t.lat_deg, t.lon_deg, t.alt_m)  # where it touched down
        route = drone.flying or drone.route
        land_seq = len(route.steps) + 1 if route is not None else None  # home, takeoff .. waypoints, LAND
        # Its mission's LAND item counts only when it flew its mission down, not when it was told to land where it
        # was (a safety rule, the operator: its item number says nothing then).
        by_item = t.mission_seq is not None and t.mission_seq == land_seq and drone.state != "landing"
        at_end = route is not None and ((cell is not None and (cell[0], cell[1]) == tuple(route.end.cell[:2]))
                                        or by_item)
        if at_end and route is not None and tuple(route.end.cell) == tuple(drone.goal) and not drone.parked:
            drone.life.to(Phase.ARRIVED)
            flight.emit("arrival", drone.id, f"landed at its goal {tuple(drone.goal)}")
        elif at_end and drone.parked:
            drone.life.to(Phase.PARKED)
            flight.emit("parked", drone.id, f"landed on pad {tuple(route.end.cell)}")  # type: ignore[union-attr]
        else:
            drone.life.to(Phase.LANDED)
            flight.emit("arrival", drone.id, f"landed away from its goal, at {tuple(cell or ())}")

    def _land_before_fuel_out(self, drone: DroneRuntime) -> None:
        """Last resort: off its plan (no new route yet) with the tank nearly dry, land where it is.

        Before that, below the fuel the nearest pad needs, the low-fuel rule (``_park_before_fuel_out``,
        groundctl.low_fuel) has tried to route it to the nearest pad it can reach.

        A storm announced 1 s ahead on fleet100 makes replans take seconds while the drones they are for hold
        at the storm's edge, burning a unit a step: without this they fall out of the sky. Landing away from
        the goal is a failed delivery, not a crash.
        """
        flight = self.flight
        fuel = drone.track.last_fuel
        if drone.ended or drone.state not in ("flying", "holding") or drone.deviation is None or fuel is None:
            return
        if fuel < flight.landing_reserve():
            flight.land_now(drone.id, "safety", f"fuel {fuel:.1f} with no new route yet: landing where it is")

    def _park_before_fuel_out(self, drone: DroneRuntime) -> None:
        """Off its plan with less fuel than the nearest pad needs: routed there (groundctl.low_fuel)."""
        flight = self.flight
        fuel = drone.track.last_fuel
        if drone.ended or drone.state not in ("flying", "holding") or drone.deviation is None or fuel is None:
            return
        if fuel >= flight.landing_reserve():
            self.low_fuel.check(drone, fuel)
