"""Safety rules of the flight loop: no drone flies into a closure because its replan is late.

Owned by groundctl.flight_core.FlightCore (its state is the core's CoreState). Every step, for every drone in
the air with a link, the route on the vehicle (the last confirmed upload) is checked against every closure the
ground station knows of, applied by the replanner or not yet (groundctl.safety.closure_threat):

- clear: nothing to do;
- it enters a closure later and a safe hold cell lies before it: nothing yet if an avoiding route can still
  land in time (a replan or an upload in flight is not second-guessed); at the last moment (the hold step
  minus the command latency in steps) it is put in LOITER, where ArduCopter holds position, and replanned
  from the hold; the route from the hold is uploaded, its current item set, and then it goes back to AUTO;
- it is inside an area about to close with no safe hold before the closure: at the last moment it lands.
"""

from __future__ import annotations

import math
from typing import cast

from groundctl.core_state import CoreState
from groundctl.drone_life import Phase
from groundctl.flight_actions import Hold, Resume
from groundctl.meeting import Meeting, expected_flight, hold_is_clear, meetings
from groundctl.safety import ClosureThreat, closure_threat, hold_safe, live_closures
from groundctl.vehicle_runtime import DroneRuntime, current_item
from planner.fleet.table import TRAFFIC_BUFFER
from planner.missionfile.model import Traffic
from planner.replan.changes import ClosureChange
from planner.world.grid import World
from planner.world.route import Route, RouteStep
from planner.world.types import Cell


class Guard:
    """Holds, resumes and lands drones whose confirmed route meets a closure or another flight."""

    def __init__(self, flight: CoreState) -> None:
        self.flight = flight

    # --- every step -----------------------------------------------------------------------------------

    def guard_step(self, step: int) -> None:
        """Apply the safety rules at mission ``step`` (called by the step loop after the drones' own step)."""
        if step < 0 or self.flight.paused:
            return
        world = self.flight.guard_world()
        need = self.flight.guard_need_steps()
        for drone in self.flight.drones.values():
            if drone.state == "holding" and not drone.ended and drone.flying is not None and drone.link.is_up \
                    and not drone.guard_busy:
                self._keep_holding(drone, step, world, need)
        self._guard_meetings(step, world, need)
        if not live_closures(world, step):
            return
        for drone in self.flight.drones.values():
            if drone.ended or drone.flying is None or not drone.link.is_up or drone.guard_busy:
                continue
            if drone.state != "flying":
                continue
            threat = closure_threat(world, drone.flying, step, window_steps=math.ceil(need))
            if threat is None:
                continue
            avoiding = (drone.route is not None and drone.route is not drone.flying
                        and closure_threat(world, drone.route, step) is None)
            if threat.hold_step is not None:
                if step + need <= threat.hold_step:  # it can still wait a step
                    self._ask_replan(drone, step, threat, avoiding)
                    continue
                self._start_hold(drone, step, threat, avoiding)
            else:
                if step + 1 + need <= threat.danger_step - 1:  # out (or landed) by the tick into it
                    self._ask_replan(drone, step, threat, avoiding)
                    continue
                seen_step = max(drone.track.cells) if drone.track.cells else None
                seen = drone.track.cells[seen_step] if seen_step is not None and seen_step >= step - 1 else None
                if seen is not None and hold_safe(live_closures(world, step), seen, step):
                    # Not where its route says (an autopilot that refused the closed cell holds short of it):
                    # where it really is, it can hold.
                    self._start_hold(drone, step, threat, avoiding)
                    continue
                self.flight.land_now(drone.id, "safety", f"{threat.describe()}, no way out confirmed: landing where "
                              "it is")

    def _guard_meetings(self, step: int, world: World, need: float) -> None:
        """Hold a drone whose flight meets another drone or an aircraft sooner than any upload can change it.

        The flights are predicted from where each drone was last seen (groundctl.meeting). A meeting of two
        drones at step ``m`` is acted on at the last moment a hold can still stop the move into it (a replan may
        move the other drone first). A flight meets an aircraft where it moves into the aircraft's buffer (one
        cell around its predicted track, as the planner blocks it); the prefix a deviation replan keeps is judged
        too, as predicted for that replan (the replanner's "cannot be replanned away"). Such a meeting sooner than
        a route replanned now could be flown is acted on at once (the aircraft will not move aside); a later one
        at the last moment, if it is still predicted then (the replanner may route around it, newer reports may
        move it). Of two drones, the one off its plan is held first; a hold must be clear of every other flight
        and aircraft for the steps looked at, else the other drone is held; a drone that is about to meet an
        aircraft and cannot hold clear of it lands.
        """
        act_by = step + 1 + math.ceil(need)
        unchangeable = step + self.flight.reroute_steps()  # no route replanned now can be flown before this step
        until = max(act_by, unchangeable) + 2
        drones = self.flight.drones
        flights = self._flights(step, world, until)
        traffic = self.flight.airspace.predicted_traffic()
        found = meetings(flights, traffic, step, TRAFFIC_BUFFER, world.size)
        found += self._kept_meetings(step, traffic, found, world.size)
        for meeting in found:
            urgent = meeting.step <= act_by
            # Another drone may yet be replanned out of the way (planner.replan.flown): wait for the last moment.
            # An aircraft will not be: hold at once, while a clear hold is at hand.
            if not urgent and not (meeting.traffic and meeting.step <= unchangeable):
                continue
            if not urgent and self._avoiding_on_its_way(meeting, traffic, until):
                continue
            candidates = [meeting.drone] if meeting.traffic else self._hold_order(meeting.drone, meeting.other, step)
            stopped = False
            for drone_id in candidates:
                drone = drones[drone_id]
                if drone.state == "holding" or drone.guard_busy or not drone.link.is_up:
                    continue
                flight = flights.get(drone_id, [])
                # Where it stops: the cell it is in when the command lands (by the next tick when it needs less
                # than a step). A command that may land later can still be early: stopping short of the meeting
                # is what is judged (a LAND would come as late).
                stops_at = min(step + max(0, math.ceil(need) - 1), meeting.step - 1)
                kept = [s for s in flight if s.step <= stops_at]  # it stops there: judged so from now on
                if not kept:
                    continue  # its predicted flight starts later (a delayed launch): no hold of it can be judged
                if all(hold_is_clear(s.cell, step + 1, until, drone_id, flights, traffic) for s in kept):
                    partner = meeting.other if drone_id == meeting.drone else meeting.drone
                    self.flight.emit("safety", drone_id, f"predicted to meet {partner} at "
                                     f"{tuple(meeting.cell)} at step {meeting.step}, sooner than a new route can be "
                                     "on board: holding (LOITER)", other=partner, step_at=meeting.step)
                    drone.guard_busy = True
                    self.flight.act(Hold(drone_id, None, None))
                    flights[drone_id] = kept + [RouteStep(s, kept[-1].cell, 0.0) for s in range(kept[-1].step + 1,
                                                                                               until + 1)]
                    stopped = True
                    break
            if not stopped and meeting.traffic and urgent:
                drone = drones[meeting.drone]
                if drone.state in ("flying", "holding") and not drone.guard_busy and drone.link.is_up:
                    self.flight.land_now(meeting.drone, "safety", f"predicted to meet {meeting.other} at "
                                  f"{tuple(meeting.cell)} at step {meeting.step} with no clear hold (a command "
                                  f"needs {need:.2f} steps): landing where it is")

    def _kept_meetings(self, step: int, traffic: list[Traffic], found: list[Meeting], size: tuple[int, int, int]
                       ) -> list[Meeting]:
        """Meetings with aircraft of the prefixes kept by deviation replans (the replanner's facts), for drones
        whose own predicted flight does not meet that aircraft sooner."""
        first = {(m.drone, m.other): m.step for m in found if m.traffic}
        extra: list[Meeting] = []
        for drone in self.flight.drones.values():
            if not drone.kept_flight or drone.ended or drone.state != "flying" or drone.kept_flight[-1].step <= step:
                continue
            rest = [s for s in drone.kept_flight if s.step >= step]
            for meeting in meetings({drone.id: rest}, traffic, step, TRAFFIC_BUFFER, size):
                if meeting.step < first.get((drone.id, meeting.other), meeting.step + 1):
                    extra.append(meeting)
        return extra

    def replanned(self, step: int) -> None:
        """A replan result was applied: judge the meetings now, not at the next step (its kept prefixes are facts
        that may meet an aircraft before then)."""
        if step >= 0 and not self.flight.paused:
            self._guard_meetings(step, self.flight.guard_world(), self.flight.guard_need_steps())

    def hold_clear_now(self, drone: DroneRuntime) -> bool:
        """Whether ``drone`` can hold where it is for the next few steps: no other drone's predicted flight and
        no aircraft's track enters its cell (judged as the meeting rule judges a hold)."""
        step = max(self.flight.clock.step(), 0)
        cell = drone.track.last_cell
        if cell is None:
            return False
        until = step + self.flight.reroute_steps() + 2
        flights = self._flights(step, self.flight.guard_world(), until)
        return hold_is_clear(cell, step + 1, until, drone.id, flights, self.flight.airspace.predicted_traffic())

    def _flights(self, step: int, world: World, until: int) -> dict[str, list[RouteStep]]:
        """Each airborne drone's flight from where it was last seen (a held one hovers; a silent one flies its
        route), up to ``until``."""
        flights: dict[str, list[RouteStep]] = {}
        for drone in self.flight.drones.values():
            route = drone.flying
            if drone.ended or route is None or drone.state not in ("flying", "holding", "lost"):
                continue
            track = drone.track
            seen_step = track.last_step
            cell = track.cells.get(seen_step) if seen_step is not None else None
            if drone.state == "holding" and drone.hold_cell is not None:
                flights[drone.id] = [RouteStep(s, drone.hold_cell, 0.0) for s in range(step, until + 1)]
                continue
            if not drone.link.is_up or cell is None or seen_step is None or seen_step < step - 1:
                flights[drone.id] = [s for s in route.steps if step <= s.step <= until]  # as planned
                continue
            fuel = track.fuel.get(seen_step, track.last_fuel if track.last_fuel is not None else 0.0)
            seen = RouteStep(seen_step, cell, fuel)
            flights[drone.id] = expected_flight(world, route, seen, current_item(drone.telemetry), until)
        return flights

    def _avoiding_on_its_way(self, meeting: Meeting, traffic: list[Traffic], until: int) -> bool:
        """Whether the drone's newest plan, not on board yet, keeps it out of the aircraft's way (it may land in
        time: the hold waits for the last moment)."""
        drone = self.flight.drones[meeting.drone]
        route = drone.route
        if route is None or route is drone.flying or not drone.uploading:
            return False
        planned = {meeting.drone: [s for s in route.steps if meeting.step - 1 <= s.step <= until]}
        aircraft = [a for a in traffic if a.ident == meeting.other]
        return not meetings(planned, aircraft, meeting.step - 2, TRAFFIC_BUFFER, self.flight.world.size)

    def _hold_order(self, first: str, second: str, step: int) -> list[str]:
        """Who to hold of two drones that meet: the one off its route first (it is the one flying late)."""
        def off_route(drone_id: str) -> bool:
            drone = self.flight.drones[drone_id]
            cell = drone.track.cells.get(step)
            return drone.deviation is not None or (cell is not None and drone.flying is not None
                                                   and drone.flying.cell_at(step) != cell)
        return sorted((first, second), key=lambda d: not off_route(d))

    def _ask_replan(self, drone: DroneRuntime, step: int, threat: ClosureThreat, avoiding: bool) -> None:
        """No avoiding route anywhere (none planned, none uploading, no job that may bring one): ask for one."""
        flight = self.flight
        if avoiding or not flight.has_replanner or flight.replan_running or flight.changes or drone.guard_asked:
            return
        if drone.deviation is not None:
            return  # a replan from its observed state is on its way already
        missing = self.flight.unapplied_closures()
        if missing:
            # Changes dropped after failed replans (a dead planner process): hand them over again.
            self.flight.changes.extend(("closure", ClosureChange(c), "closure learnt, not yet applied")
                                 for c in missing)
        else:
            assert drone.flying is not None  # guard_step asks only for drones with a confirmed route
            # cast, not a check: None (a drone in AUTO before its route starts) is passed on as it always was.
            cell = cast(Cell, drone.track.cells.get(step) or drone.flying.cell_at(step))
            planned = drone.flying.steps[max(0, min(len(drone.flying.steps) - 1, step - drone.flying.start.step))]
            fuel = drone.track.last_fuel if drone.track.last_fuel is not None else planned.fuel
            drone.replan_from(RouteStep(step, cell, fuel), current_item(drone.telemetry))
        drone.guard_asked = True
        self.flight.emit("safety", drone.id, f"{threat.describe()} and no avoiding route: replan asked")
        self.flight.wake_replanner()

    def _start_hold(self, drone: DroneRuntime, step: int, threat: ClosureThreat, avoiding: bool) -> None:
        drone.guard_busy = True
        why = " (its avoiding route is still on its way)" if avoiding else ""
        self.flight.emit("safety", drone.id, f"{threat.describe()}: holding (LOITER) before it{why}",
                   danger_step=threat.danger_step)
        self.flight.act(Hold(drone.id, threat, drone.route if avoiding else None))

    def hold_failed(self, drone: DroneRuntime, error: str) -> None:
        """Its LOITER was not confirmed: the next step tries again (or lands it when it is too late)."""
        self.flight.emit("error", drone.id, f"hold (LOITER) not confirmed: {error}")
        drone.guard_busy = False
        if drone.state == "flying" and drone.deviation is not None:
            drone.deviation_sent = False  # the replan the hold was to start is asked for from where it flies

    def on_hold_confirmed(self, drone: DroneRuntime, threat: ClosureThreat | None, awaiting: Route | None,
                          took_ms: float) -> None:
        """Its LOITER is confirmed (after ``took_ms``): where it holds, and the replan from there.

        ``awaiting``: an avoiding route still uploading. It is not superseded (under packet loss a new upload
        would take seconds more): the drone holds until it lands, then flies it, a step or two late, and the
        deviation check has it replanned from where it is.
        """
        self.flight.command_latency_ms.append(took_ms)
        if drone.ended or drone.state not in ("flying", "holding"):
            drone.guard_busy = False  # landing meanwhile (low fuel, the operator): that stands
            return
        at = max(self.flight.clock.step(), 0)
        route = drone.flying
        track = drone.track
        # Where it holds: where it was last seen, if that is recent (the vehicle may be off its route, e.g.
        # held short of a closed cell by its own autopilot); else where its route has it now.
        seen_step = max(track.cells) if track.cells else None
        seen = track.cells[seen_step] if seen_step is not None else None
        planned_now = route.cell_at(at) if route is not None else None
        if seen_step is not None and seen_step >= at:
            cell = seen
        elif seen_step is not None and route is not None and route.cell_at(seen_step) == seen \
                and planned_now is not None and self.flight.guard_world().is_open(planned_now, at):
            cell = planned_now  # on its route when last seen: where its route has it now (if it can be there)
        else:
            cell = seen if seen is not None else planned_now  # off its route: where it was last seen
        if cell is None:
            cell = threat.hold_cell if threat is not None else None
        if cell is None:
            self.flight.emit("error", drone.id, "held, but where is not known: landing")
            self.flight.land_now(drone.id, "safety", "held at an unknown cell: landing where it is")
            drone.guard_busy = False
            return
        entry = route.steps[max(0, min(len(route.steps) - 1, at - route.start.step))] if route is not None else None
        fuel = drone.track.last_fuel if drone.track.last_fuel is not None else (entry.fuel if entry else 0.0)
        drone.life.to(Phase.HOLDING)
        drone.kept_flight = ()  # it holds instead of flying the prefix its last replan kept
        drone.hold_cell = cell
        drone.hold_since = at
        drone.hold_plan = None
        drone.guard_busy = False
        if awaiting is not None and drone.uploading \
                and drone.route is awaiting:
            drone.hold_plan = awaiting
            drone.hold_until = None  # flown late on purpose (see above)
            return
        # The replan starts from the hold: the route uploaded holds there first, then avoids the closure.
        self.flight.replan_from(drone, RouteStep(at, cell, fuel))

    def held_seen(self, drone: DroneRuntime, step: int, cell: Cell) -> None:
        """A position report of a held drone: if it holds elsewhere than assumed, it is replanned from there."""
        hold = drone.hold_cell
        if hold is None or step <= drone.hold_since or tuple(cell) == tuple(hold) or drone.guard_busy:
            return
        self.flight.emit("info", drone.id, f"holds at {tuple(cell)}, not {tuple(hold)}: replanning from there")
        drone.hold_cell = Cell(*cell)
        drone.hold_since = step
        drone.hold_plan = None  # planned from the wrong cell
        fuel = drone.track.last_fuel if drone.track.last_fuel is not None else 0.0
        self.flight.replan_from(drone, RouteStep(step, Cell(*cell), fuel))

    def _keep_holding(self, drone: DroneRuntime, step: int, world: World, need: float) -> None:
        """A held drone whose replan was lost (failed, superseded) asks again; resumes when its route is on.

        If it came to hold in a cell that closes before long (its hold took effect a step late, or a closure
        was learnt meanwhile) and it is still held there at the last moment, it lands.
        """
        if drone.hold_plan is not None and drone.flying is drone.hold_plan:
            self.resume(drone)
            return
        cell = drone.hold_cell
        if cell is not None and any(c.from_step <= step + need + 2 and cell in c.cells
                                    for c in live_closures(world, step)):
            self.flight.land_now(drone.id, "safety", f"held in {tuple(cell)}, which closes at once, with no route out: "
                          "landing where it is")
            return
        awaiting = drone.hold_plan is not None and drone.uploading
        if drone.deviation is None and drone.hold_cell is not None and not self.flight.replan_running and not awaiting:
            fuel = drone.track.last_fuel if drone.track.last_fuel is not None else 0.0
            self.flight.replan_from(drone, RouteStep(step, drone.hold_cell, fuel))

    def resume(self, drone: DroneRuntime, upload: int | None = None) -> bool:
        """The route from the hold is on the vehicle (current item set): back to AUTO.

        ``upload``: the serial of the upload this AUTO completes. Returns whether the AUTO was sent (not while
        another safety command is on its way, nor for a drone no longer held).
        """
        if drone.guard_busy or drone.state != "holding":
            return False
        drone.guard_busy = True
        self.flight.act(Resume(drone.id, upload))
        return True

    def resume_failed(self, drone: DroneRuntime, error: str) -> None:
        drone.guard_busy = False
        self.flight.emit("error", drone.id, f"resume (AUTO) not confirmed: {error}; trying again")

    def on_resume_confirmed(self, drone: DroneRuntime, took_ms: float) -> None:
        """Its AUTO is confirmed (after ``took_ms``): it flies its route from the hold."""
        drone.guard_busy = False
        self.flight.command_latency_ms.append(took_ms)
        if drone.life.phase is Phase.HOLDING:  # not if it was told to land meanwhile
            drone.life.to(Phase.FLYING)
        drone.hold_cell = drone.hold_plan = None
        drone.deviation = None
        drone.guard_asked = False
        self.flight.emit("safety", drone.id, "avoiding route confirmed: AUTO again")
