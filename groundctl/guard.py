"""Safety rules of the flight loop: no drone flies into a closure because its replan is late.

A mixin of groundctl.controller.FleetController (which owns the state). Every step, for every drone in the
air with a link, the route on the vehicle (the last confirmed upload) is checked against every closure the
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

from groundctl import fleet_links as links
from groundctl.airspace import PendingChange
from groundctl.controller_host import ControllerMixin
from groundctl.drone_life import Phase
from groundctl.errors import CommandFailed, GroundctlError, LinkError
from groundctl.meeting import Meeting, expected_flight, hold_is_clear, meetings
from groundctl.report import percentile
from groundctl.safety import ClosureThreat, closure_threat, hold_safe, live_closures
from groundctl.vehicle_runtime import DroneRuntime, current_item
from planner.missionfile.model import Traffic
from planner.replan.changes import ClosureChange
from planner.world.grid import Closure, World
from planner.world.route import Route, RouteStep
from planner.world.types import Cell

GUARD_SLACK_STEPS = 0.25
"""Added to the measured command time (in steps) when judging whether a hold can still wait a step ..."""
GUARD_SLACK_S = 0.1
"""... or this much wall time if more: at 10 steps/s the loop's lag spikes beyond its p95 (measured on
fleet100's storm: with 0.25 steps only, a hold took effect a step late, inside the storm's footprint)."""
DEFAULT_COMMAND_S = 0.3
"""Command round trip assumed before any was measured (the loopback command timeout)."""


class GuardMixin(ControllerMixin):
    """Holds, resumes and lands drones whose confirmed route meets a closure (state lives in FleetController)."""

    # --- the world the guard judges by ------------------------------------------------------------------

    def note_closures(self, changes: list[PendingChange]) -> None:
        """Remember every closure learnt (the guard sees it at once, before any replan has applied it).

        Not the obstacles a vehicle reports: its autopilot already holds short of them, and the deviation check
        replans it from where it holds. A LOITER on top of that only made its flight lag its new route (in 1 of
        4 runs of the dynamic scenario a neighbour then met it: a collision).
        """
        for kind, change, _ in changes:
            if kind != "obstacle" and isinstance(change, ClosureChange):
                self.known_closures.append(change.closure)

    def guard_world(self) -> World:
        """The believed world plus every closure learnt that the replanner has not applied yet."""
        base = self.airspace.world
        key = (id(base), len(self.known_closures))
        cached = self._guard_cache
        if cached is not None and cached[0] == key:
            return cached[1]
        applied = set(base.closures)
        world = base
        for closure in self.known_closures:
            if closure not in applied:
                world = world.with_closure(closure)
        self._guard_cache = (key, world)
        return world

    def unapplied_closures(self) -> list[Closure]:
        applied = set(self.airspace.world.closures)
        return [c for c in self.known_closures if c not in applied]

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
        wall_step_s = self._wall_step_s()
        return need_s / wall_step_s + max(GUARD_SLACK_STEPS, GUARD_SLACK_S / wall_step_s)

    # --- every step -----------------------------------------------------------------------------------

    def guard_step(self, step: int) -> None:
        """Apply the safety rules at mission ``step`` (called by the step loop after the drones' own step)."""
        if step < 0 or self.paused:
            return
        world = self.guard_world()
        need = self.guard_need_steps()
        for drone in self.drones.values():
            if drone.state == "holding" and not drone.ended and drone.flying is not None and drone.link.is_up \
                    and not drone.guard_busy:
                self._keep_holding(drone, step, world, need)
        self._guard_meetings(step, world, need)
        if not live_closures(world, step):
            return
        for drone in self.drones.values():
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
                self.land_now(drone.id, "safety", f"{threat.describe()}, no way out confirmed: landing where "
                              "it is")

    def _guard_meetings(self, step: int, world: World, need: float) -> None:
        """Hold a drone whose flight meets another drone or an aircraft sooner than any upload can change it.

        The flights are predicted from where each drone was last seen (groundctl.meeting). A meeting of two
        drones at step ``m`` is acted on at the last moment a hold can still stop the move into it (a replan may
        move the other drone first); a meeting with an aircraft sooner than a route replanned now could be flown,
        at once (later ones are the replanner's: it routes around the aircraft's track). Of two
        drones, the one off its plan is held first; a hold must be clear of every other flight and aircraft for
        the steps looked at, else the other drone is held; a drone that is about to meet an aircraft and cannot
        hold clear of it lands.
        """
        act_by = step + 1 + math.ceil(need)
        unchangeable = step + self.reroute_steps()  # no route replanned now can be flown before this step
        until = max(act_by, unchangeable) + 2
        flights = self._flights(step, world, until)
        traffic = self.airspace.predicted_traffic()
        for meeting in meetings(flights, traffic, step):
            urgent = meeting.step <= act_by
            # Another drone may yet be replanned out of the way (planner.replan.flown): wait for the last moment.
            # An aircraft will not be: hold at once, while a clear hold is at hand.
            if not urgent and not (meeting.traffic and meeting.step <= unchangeable):
                continue
            if not urgent and self._avoiding_on_its_way(meeting, traffic, until):
                continue
            candidates = [meeting.drone] if meeting.traffic else self._hold_order(meeting.drone, meeting.other, step)
            held = False
            for drone_id in candidates:
                drone = self.drones[drone_id]
                if drone.state == "holding" or drone.guard_busy or not drone.link.is_up:
                    continue
                flight = flights[drone_id]
                # Where it stops: the cell it is in when the command lands (by the next tick when it needs less
                # than a step). A command that may land later can still be early: stopping short of the meeting
                # is what is judged (a LAND would come as late).
                stops_at = min(step + max(0, math.ceil(need) - 1), meeting.step - 1)
                cells = {s.cell for s in flight if s.step <= stops_at}
                if all(hold_is_clear(c, step + 1, until, drone_id, flights, traffic) for c in cells):
                    self._emit("safety", drone_id, f"predicted to meet {meeting.other} at {tuple(meeting.cell)} at "
                               f"step {meeting.step}, sooner than a new route can be on board: holding (LOITER)",
                               other=meeting.other, step_at=meeting.step)
                    drone.guard_busy = True
                    self._spawn(self._hold(drone, None), f"hold {drone_id}")
                    kept = [s for s in flight if s.step <= stops_at]  # it stops there: judged so from now on
                    flights[drone_id] = kept + [RouteStep(s, kept[-1].cell, 0.0) for s in range(kept[-1].step + 1,
                                                                                               until + 1)]
                    held = True
                    break
            if not held and meeting.traffic and urgent:
                drone = self.drones[meeting.drone]
                if drone.state in ("flying", "holding") and not drone.guard_busy and drone.link.is_up:
                    self.land_now(meeting.drone, "safety", f"predicted to meet {meeting.other} at "
                                  f"{tuple(meeting.cell)} at step {meeting.step} with no clear hold (a command "
                                  f"needs {need:.2f} steps): landing where it is")

    def hold_clear_now(self, drone: DroneRuntime) -> bool:
        """Whether ``drone`` can hold where it is for the next few steps: no other drone's predicted flight and
        no aircraft's track enters its cell (judged as the meeting rule judges a hold)."""
        step = max(self.clock.step(), 0)
        cell = drone.track.last_cell
        if cell is None:
            return False
        until = step + self.reroute_steps() + 2
        flights = self._flights(step, self.guard_world(), until)
        return hold_is_clear(cell, step + 1, until, drone.id, flights, self.airspace.predicted_traffic())

    def _flights(self, step: int, world: World, until: int) -> dict[str, list[RouteStep]]:
        """Each airborne drone's flight from where it was last seen (a held one hovers; a silent one flies its
        route), up to ``until``."""
        flights: dict[str, list[RouteStep]] = {}
        for drone in self.drones.values():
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
        drone = self.drones[meeting.drone]
        route = drone.route
        if route is None or route is drone.flying or drone.upload is None or drone.upload.done():
            return False
        planned = {meeting.drone: [s for s in route.steps if meeting.step - 1 <= s.step <= until]}
        aircraft = [a for a in traffic if a.ident == meeting.other]
        return not meetings(planned, aircraft, meeting.step - 2)

    def _hold_order(self, first: str, second: str, step: int) -> list[str]:
        """Who to hold of two drones that meet: the one off its route first (it is the one flying late)."""
        def off_route(drone_id: str) -> bool:
            drone = self.drones[drone_id]
            cell = drone.track.cells.get(step)
            return drone.deviation is not None or (cell is not None and drone.flying is not None
                                                   and drone.flying.cell_at(step) != cell)
        return sorted((first, second), key=lambda d: not off_route(d))

    def _ask_replan(self, drone: DroneRuntime, step: int, threat: ClosureThreat, avoiding: bool) -> None:
        """No avoiding route anywhere (none planned, none uploading, no job that may bring one): ask for one."""
        if avoiding or self.replanner is None or self.replan_running or self._changes or drone.guard_asked:
            return
        if drone.deviation is not None:
            return  # a replan from its observed state is on its way already
        missing = self.unapplied_closures()
        if missing:
            # Changes dropped after failed replans (a dead planner process): hand them over again.
            self._changes.extend(("closure", ClosureChange(c), "closure learnt, not yet applied")
                                 for c in missing)
        else:
            assert drone.flying is not None  # guard_step asks only for drones with a confirmed route
            # cast, not a check: None (a drone in AUTO before its route starts) is passed on as it always was.
            cell = cast(Cell, drone.track.cells.get(step) or drone.flying.cell_at(step))
            planned = drone.flying.steps[max(0, min(len(drone.flying.steps) - 1, step - drone.flying.start.step))]
            fuel = drone.track.last_fuel if drone.track.last_fuel is not None else planned.fuel
            drone.replan_from(RouteStep(step, cell, fuel), current_item(drone.telemetry))
        drone.guard_asked = True
        self._emit("safety", drone.id, f"{threat.describe()} and no avoiding route: replan asked")
        self.wake_replanner()

    def _start_hold(self, drone: DroneRuntime, step: int, threat: ClosureThreat, avoiding: bool) -> None:
        drone.guard_busy = True
        why = " (its avoiding route is still on its way)" if avoiding else ""
        self._emit("safety", drone.id, f"{threat.describe()}: holding (LOITER) before it{why}",
                   danger_step=threat.danger_step)
        self._spawn(self._hold(drone, threat, awaiting=drone.route if avoiding else None), f"hold {drone.id}")

    async def _hold(self, drone: DroneRuntime, threat: ClosureThreat | None, awaiting: Route | None = None) -> None:
        """LOITER now; then it is replanned from where it holds (the replan worker gets a deviation).

        ``awaiting``: an avoiding route still uploading. It is not superseded (under packet loss a new upload
        would take seconds more): the drone holds until it lands, then flies it, a step or two late, and the
        deviation check has it replanned from where it is.
        """
        began = self._clock()
        try:
            await links.set_mode(drone, "LOITER")
        except (LinkError, CommandFailed, GroundctlError) as exc:
            self._emit("error", drone.id, f"hold (LOITER) not confirmed: {exc}")
            drone.guard_busy = False  # the next step tries again (or lands it when it is too late)
            return
        self.on_hold_confirmed(drone, threat, awaiting, (self._clock() - began) * 1000.0)

    def on_hold_confirmed(self, drone: DroneRuntime, threat: ClosureThreat | None, awaiting: Route | None,
                          took_ms: float) -> None:
        """Its LOITER is confirmed (after ``took_ms``): where it holds, and the replan from there."""
        self.command_latency_ms.append(took_ms)
        if drone.ended or drone.state not in ("flying", "holding"):
            drone.guard_busy = False  # landing meanwhile (low fuel, the operator): that stands
            return
        at = max(self.clock.step(), 0)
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
                and planned_now is not None and self.guard_world().is_open(planned_now, at):
            cell = planned_now  # on its route when last seen: where its route has it now (if it can be there)
        else:
            cell = seen if seen is not None else planned_now  # off its route: where it was last seen
        if cell is None:
            cell = threat.hold_cell if threat is not None else None
        if cell is None:
            self._emit("error", drone.id, "held, but where is not known: landing")
            self.land_now(drone.id, "safety", "held at an unknown cell: landing where it is")
            drone.guard_busy = False
            return
        entry = route.steps[max(0, min(len(route.steps) - 1, at - route.start.step))] if route is not None else None
        fuel = drone.track.last_fuel if drone.track.last_fuel is not None else (entry.fuel if entry else 0.0)
        drone.life.to(Phase.HOLDING)
        drone.hold_cell = cell
        drone.hold_since = at
        drone.hold_plan = None
        drone.guard_busy = False
        if awaiting is not None and drone.upload is not None and not drone.upload.done() \
                and drone.route is awaiting:
            drone.hold_plan = awaiting
            drone.hold_until = None  # flown late on purpose (see above)
            return
        # The replan starts from the hold: the route uploaded holds there first, then avoids the closure.
        self.replan_from(drone, RouteStep(at, cell, fuel))

    def held_seen(self, drone: DroneRuntime, step: int, cell: Cell) -> None:
        """A position report of a held drone: if it holds elsewhere than assumed, it is replanned from there."""
        hold = drone.hold_cell
        if hold is None or step <= drone.hold_since or tuple(cell) == tuple(hold) or drone.guard_busy:
            return
        self._emit("info", drone.id, f"holds at {tuple(cell)}, not {tuple(hold)}: replanning from there")
        drone.hold_cell = Cell(*cell)
        drone.hold_since = step
        drone.hold_plan = None  # planned from the wrong cell
        fuel = drone.track.last_fuel if drone.track.last_fuel is not None else 0.0
        self.replan_from(drone, RouteStep(step, Cell(*cell), fuel))

    def _keep_holding(self, drone: DroneRuntime, step: int, world: World, need: float) -> None:
        """A held drone whose replan was lost (failed, superseded) asks again; resumes when its route is on.

        If it came to hold in a cell that closes before long (its hold took effect a step late, or a closure
        was learnt meanwhile) and it is still held there at the last moment, it lands.
        """
        if drone.hold_plan is not None and drone.flying is drone.hold_plan:
            self._spawn(self.resume_auto(drone), f"resume {drone.id}")
            return
        cell = drone.hold_cell
        if cell is not None and any(c.from_step <= step + need + 2 and cell in c.cells
                                    for c in live_closures(world, step)):
            self.land_now(drone.id, "safety", f"held in {tuple(cell)}, which closes at once, with no route out: "
                          "landing where it is")
            return
        awaiting = drone.hold_plan is not None and drone.upload is not None and not drone.upload.done()
        if drone.deviation is None and drone.hold_cell is not None and not self.replan_running and not awaiting:
            fuel = drone.track.last_fuel if drone.track.last_fuel is not None else 0.0
            self.replan_from(drone, RouteStep(step, drone.hold_cell, fuel))

    async def resume_auto(self, drone: DroneRuntime) -> None:
        """The route from the hold is on the vehicle (current item set): back to AUTO."""
        if drone.guard_busy or drone.state != "holding":
            return
        drone.guard_busy = True
        began = self._clock()
        try:
            await links.set_mode(drone, "AUTO")
        except (LinkError, CommandFailed, GroundctlError) as exc:
            self._emit("error", drone.id, f"resume (AUTO) not confirmed: {exc}; trying again")
            return
        finally:
            drone.guard_busy = False
        self.on_resume_confirmed(drone, (self._clock() - began) * 1000.0)

    def on_resume_confirmed(self, drone: DroneRuntime, took_ms: float) -> None:
        """Its AUTO is confirmed (after ``took_ms``): it flies its route from the hold."""
        self.command_latency_ms.append(took_ms)
        if drone.life.phase is Phase.HOLDING:  # not if it was told to land meanwhile
            drone.life.to(Phase.FLYING)
        drone.hold_cell = drone.hold_plan = None
        drone.deviation = None
        drone.guard_asked = False
        self._emit("safety", drone.id, "avoiding route confirmed: AUTO again")
