"""Replanning and uploads, the core's side: what a replan job holds, what its result and an upload's outcome mean.

One replan job at a time runs in the planner process (groundctl.planner_process, driven by the shell,
groundctl.controller); this module builds the job (``job``), takes its result (``succeeded``) or its failure
(``failed``), and judges each upload's outcome (``upload_confirmed``). Owned by groundctl.flight_core.FlightCore.
"""

from __future__ import annotations

from concurrent.futures.process import BrokenProcessPool
from dataclasses import dataclass
from typing import cast

from groundctl.airspace import PendingChange
from groundctl.core_state import CoreState
from groundctl.drone_life import Phase
from groundctl.flight_actions import Hold, WakeReplanner
from groundctl.guard import Guard
from groundctl.tracking import predict_flight, remaining_waypoints
from groundctl.vehicle_runtime import DroneRuntime, divergence_step, merge_route
from planner.replan.changes import Change, GoalChange, ReplanAll, ReplanResult, StateChange
from planner.world.autopilot import hold_burn
from planner.world.grid import World
from planner.world.route import Route, RouteStep
from planner.world.types import WAIT, Cell

REPLAN_ATTEMPTS = 3
"""A replan that raises is retried this many times (the last time as ReplanAll) before its changes drop."""

PLANNER_RETRY_S = 2.0
"""After a replan has failed REPLAN_ATTEMPTS + 1 times in a row, pending deviations ask again this much later."""


@dataclass(frozen=True)
class ReplanJob:
    """One job for the planner process: FleetReplanner.apply(changes, now_step, lead_steps, pinned)."""

    changes: list[Change]
    now_step: int
    lead_steps: int
    pinned: frozenset[str]
    batch: list[PendingChange]
    """The pending changes it carries (kept for a retry when it fails)."""


class Replanning:
    """Replan jobs and their results, uploads and their outcomes."""

    def __init__(self, flight: CoreState, guard: Guard) -> None:
        self.flight = flight
        self.guard = guard

    # --- jobs -------------------------------------------------------------------------------------------

    def wanted(self) -> bool:
        """Whether a replan job has work: pending changes or a deviation not yet sent."""
        flight = self.flight
        if flight.paused or not flight.has_replanner:
            return False
        pinned = flight.pinned_drones()
        return bool(flight.changes) or any(
            d.deviation is not None and not d.deviation_sent and d.id not in pinned and not d.ended
            and d.state in ("flying", "holding") for d in flight.drones.values())

    def job(self) -> ReplanJob:
        """The next job, from what is pending now (it is taken: a failure hands it back through ``failed``)."""
        flight = self.flight
        now = max(flight.clock.step(), 0)
        # An obstacle reported during this step (the step loop takes the airspace's queue only at the next
        # one) goes into this job: a deviating drone holding short of it is predicted in a world that has
        # it. Without it the prediction flies the drone through the obstacle and the routes planned from
        # there are wrong.
        reported = flight.airspace.take_obstacles()
        flight.note_closures(reported)
        flight.changes.extend(reported)
        batch, flight.changes = flight.changes, []
        pinned = flight.pinned_drones()
        # A goal for a drone that cannot be told waits until its link is back (it rejoins then).
        flight.deferred += [b for b in batch if isinstance(b[1], GoalChange) and b[1].drone in pinned]
        batch = [b for b in batch if not (isinstance(b[1], GoalChange) and b[1].drone in pinned)]
        changes = [c for _, c, _ in batch]
        # Deviating drones are predicted in the world as this job will leave it (a closure just
        # reported is where the vehicle holds).
        preview = flight.airspace.preview(changes)
        # A pinned drone's deviation waits (nothing could be uploaded to it; the rescued ones ask the rescue).
        states = [self.deviation_change(d, now, preview) for d in flight.drones.values()
                  if d.deviation is not None and d.id not in pinned and not d.ended
                  and d.state in ("flying", "holding")]  # a drone landing meanwhile needs no route
        changes += [c for c in states if c is not None]
        flight.replan_running = True
        flight.replan_started_s = flight.wall()
        return ReplanJob(changes, now, flight.effective_lead(), pinned, batch)

    def deviation_change(self, drone: DroneRuntime, now: int, world: World | None = None) -> StateChange | None:
        """The StateChange for a pending deviation: the state predicted ``lead`` steps from now."""
        flight = self.flight
        if drone.deviation is None or drone.deviation_sent or drone.flying is None:
            return None
        drone.deviation_sent = True
        observed = drone.deviation
        fuel = drone.track.fuel.get(observed.step)
        if fuel is not None:  # the battery reading of that step came after the position
            observed = RouteStep(observed.step, observed.cell, fuel)
        route = drone.flying
        drone.prefix_hold = drone.state == "holding" and drone.hold_cell is not None
        world = world if world is not None else flight.airspace.world
        lead = flight.effective_lead()
        if drone.prefix_hold:
            assert drone.hold_cell is not None  # prefix_hold says so (set just above)
            lead = flight.hold_lead()
            burn = hold_burn(world, drone.hold_cell)
            if burn > 0:
                # A route that starts after the tank is half spent on holding cannot go far: ask for an earlier
                # start (if it comes late, it is asked again with the latency measured meanwhile).
                lead = min(lead, max(flight.lead, int(observed.fuel / (2.0 * burn))))
        until = max(now + lead, observed.step)
        if drone.prefix_hold:
            # Held in LOITER by the safety rules: it stays where it is until the new route is on board.
            prefix = [RouteStep(observed.step, Cell(*drone.hold_cell), observed.fuel)]  # type: ignore[misc]
        else:
            waypoints = remaining_waypoints(route, drone.deviation_seq, observed.step)
            predicted, _ = predict_flight(world, observed, waypoints, until)
            prefix = [observed, *predicted]
        while prefix[-1].step < until:  # blocked or out of waypoints: it holds there, burning
            # Marked as waits so that the upload makes it hold (param1 = step_s) rather than skip ahead:
            # the emulator's hold off a pad burns HOVER_BURN * alpha (docs/emulator.md).
            last = prefix[-1]
            burn = hold_burn(world, last.cell)
            prefix.append(RouteStep(last.step + 1, last.cell, max(0.0, round(last.fuel - burn, 9)), WAIT,
                                    (0, 0, 0), burn))
        drone.prefix = prefix
        drone.kept_flight = () if drone.prefix_hold else tuple(prefix)  # a hold is judged as one (guard)
        end = prefix[-1]
        drone.kept_until = end.step
        flight.emit("info", drone.id, f"replanning from {tuple(end.cell)} with fuel {end.fuel:.2f} at step {end.step}"
                  f" (seen at {tuple(observed.cell)} at step {observed.step})")
        # Its flight until then is held for it: the replanner moves whoever it would meet.
        return StateChange(drone.id, end.cell, end.fuel, end.step, flown=tuple(prefix))

    def succeeded(self, job: ReplanJob, result: ReplanResult, took_ms: float) -> None:
        flight = self.flight
        flight.replan_running = False
        flight.replan_failures = 0
        if flight.planner_state != "ok":
            flight.planner_state = "ok"
            flight.emit("planner", None, "planner process running again (restarted from the last plan)")
        flight.replan_latency_ms.append(took_ms)
        flight.last_plan = result.plan
        self.apply_result(result, job.batch, job.now_step)

    def failed(self, batch: list[PendingChange], exc: Exception) -> None:
        """Keep what was learnt for the next attempt (a step later, deviations re-predicted); give up after 3."""
        flight = self.flight
        flight.replan_running = False
        flight.replan_failures += 1
        text = str(exc)[:200]
        if isinstance(exc, BrokenProcessPool):
            # Visible, and the next job starts a new process from the last plan it returned; meanwhile the
            # safety rules (groundctl.guard) hold the drones that would fly into a closure.
            flight.planner_state = "restarting"
            flight.emit("planner", None, "planner process died; starting a new one from the last plan "
                       f"(attempt {flight.replan_failures})")
        for drone in flight.drones.values():
            if drone.deviation is not None:
                drone.deviation_sent = False
        if flight.replan_failures <= REPLAN_ATTEMPTS:
            flight.emit("error", None, f"replan failed ({type(exc).__name__}: {text}); retrying")
            flight.changes = batch + flight.changes
            if flight.replan_failures == REPLAN_ATTEMPTS:  # last try: replan everybody from where they are
                flight.changes.append(("replan", ReplanAll(), "retry after a failed replan"))
            flight.act(WakeReplanner(flight.wall_step_s))
        else:
            flight.replan_failures = 0
            if isinstance(exc, BrokenProcessPool):
                flight.planner_state = "down"
            flight.emit("error", None, f"replan failed {REPLAN_ATTEMPTS + 1} times, changes dropped: {text}")
            # Drones still waiting for a route (held, deviating) ask again later: never left waiting for good.
            flight.act(WakeReplanner(PLANNER_RETRY_S))

    def apply_result(self, result: ReplanResult, batch: list[PendingChange], now: int) -> None:
        flight = self.flight
        flight.airspace.adopt(result.world)
        why = "; ".join(text for _, _, text in batch if text)[:160]
        if not result.replanned and why:
            flight.emit("airspace", None, f"learnt, no route affected: {why}")
        for note in result.notes:
            flight.emit("conflict", None, f"cannot be replanned away: {note}")
        for drone_id, reason in result.replanned.items():
            drone = flight.drones.get(drone_id)
            new = result.plan.routes.get(drone_id)
            if drone is None or new is None or drone.ended or drone_id in flight.rescued:
                continue
            from_hold = reason == "deviation" and drone.state == "holding" and drone.prefix_hold
            prefix = drone.take_prefix(new.start.step)
            merged = merge_route(drone.route, prefix, new)
            if from_hold and prefix is not None:
                drone.hold_plan = merged  # AUTO again once this is on the vehicle
                drone.hold_until = prefix[-1].step
            flight.replans_by_reason[reason] = flight.replans_by_reason.get(reason, 0) + 1
            drone.replans += 1
            goal = result.plan.goals.get(drone_id)
            if goal is not None:
                drone.goal = Cell(*goal)
            drone.parked = drone_id in result.plan.parked
            if reason in ("traffic", "conflict"):
                what = "traffic" if reason == "traffic" else "another drone's new route or flight"
                flight.emit("conflict", drone_id, f"predicted conflict with {what}; rerouted")
            flight.emit("replan", drone_id, f"{reason}: {len(merged.steps) - 1} steps to "
                       f"{tuple(merged.end.cell)}" + (f" ({why})" if why and reason != "deviation" else ""),
                       reason=reason, from_step=new.start.step)
            if drone_id in result.parked:
                flight.emit("parked", drone_id, f"cannot reach its goal: sent to pad {tuple(merged.end.cell)}")
            # After a deviation the old mission is flown along the predicted prefix: the new route only
            # differs from what the vehicle does from the end of that prefix on.
            flight.diverge[id(merged)] = prefix[-1].step if prefix else None
            flight.start_upload(drone, merged, fresh=reason == "deviation")
        for drone_id, infeasible in result.failed.items():
            drone = flight.drones.get(drone_id)
            if drone is None or drone.ended:
                continue
            if drone_id not in result.replanned:
                # e.g. a goal change for a drone that lands before it could take effect: it flies on.
                flight.emit("info", drone_id, f"change not applied ({infeasible.reason}: {infeasible.detail})")
                continue
            why = f"no safe route ({infeasible.reason}: {infeasible.detail})"
            if drone.state == "flying" and not drone.guard_busy and self.guard.hold_clear_now(drone):
                # A first failure in flight (e.g. traffic seen too late for the route it flies): hold where it is
                # and be replanned from there; only a drone that cannot even be replanned from a hold lands.
                flight.emit("safety", drone_id, f"{why}: holding (LOITER), to be replanned from the hold")
                drone.guard_busy = True
                flight.act(Hold(drone_id, None, None))
                continue
            flight.land_now(drone_id, "failed", f"{why}: landing where it is")  # one line, not the operator's
        if result.notes:
            # What the replan could not undo (a kept flight into an aircraft's buffer) is acted on now: holding,
            # or landing, cannot wait for the next step.
            self.guard.replanned(max(flight.clock.step(), 0))

    def rejoin(self, drone: DroneRuntime) -> None:
        """Its link is back: the goal changes kept for it go to the replanner; a failed upload is sent again."""
        flight = self.flight
        back = [b for b in flight.deferred if getattr(b[1], "drone", None) == drone.id]
        flight.deferred = [b for b in flight.deferred if getattr(b[1], "drone", None) != drone.id]
        if back:
            flight.changes.extend(back)
            flight.wake_replanner()
        if drone.unsent is not None and not drone.ended:
            flight.start_upload(drone, drone.unsent)
        if drone.deviation is not None:
            drone.deviation_sent = False  # judged again from where it is now
            flight.wake_replanner()

    # --- uploads ----------------------------------------------------------------------------------------

    def upload_failed(self, drone: DroneRuntime, route: Route, serial: int, initial: bool, error: str) -> None:
        """The upload of ``route`` failed: it is sent again when the link is back."""
        self.flight.emit("error", drone.id, f"upload failed: {error}")
        drone.unsent = route
        if initial:
            drone.life.to(Phase.FAILED)
        self.upload_finished(drone, serial)

    def upload_finished(self, drone: DroneRuntime, serial: int) -> None:
        """Upload ``serial`` (and the AUTO it may have led to) is over: the queued plan goes next."""
        if serial != drone.upload_serial:
            return  # superseded by a fresh upload: that one is on its way
        if drone.queued is not None and not drone.ended:
            route, drone.queued = drone.queued, None
            drone.uploading = False
            self.flight.start_upload(drone, route)
            return
        drone.queued = None
        drone.uploading = False

    def upload_confirmed(self, drone: DroneRuntime, route: Route, serial: int, initial: bool, n_items: int,
                         took_ms: float) -> None:
        """``route`` is on the vehicle (its current item set, after ``took_ms``): it is the route judged now.

        A held drone whose route from the hold this is goes back to AUTO (unless that route came too late to be
        flown); the upload counts as on its way until that AUTO is answered.
        """
        flight = self.flight
        previous = drone.flying
        resume = False
        # The initial uploads count too: they measure the link (loss, latency) before the first replan.
        flight.upload_latency_ms.append(took_ms)
        drone.flying = route
        drone.unsent = None
        drone.guard_asked = False
        if drone.state != "holding":
            drone.deviation = None
        elif route is drone.hold_plan:
            hold_until = drone.hold_until  # None: the avoiding route it was held for, flown late on purpose
            if hold_until is not None and flight.clock.step() > hold_until:
                # It should have left the hold already: flying it now would chase waypoints in a straight line
                # (across the closure, for an autopilot that does not know it). It holds on; asked again.
                flight.emit("safety", drone.id, f"route from the hold came {flight.clock.step() - hold_until} "
                           "step(s) late: still holding, replanning with a longer hold")
                drone.hold_plan = None
                if flight.rescued.pop(drone.id, None) is not None:
                    drone.pad_asked = False  # the rescue planner is asked again, with a longer hold
                # cast, not a check: a held drone has its hold cell (guard._hold sets both).
                flight.replan_from(drone, RouteStep(flight.clock.step(), cast(Cell, drone.hold_cell),
                                                  drone.track.last_fuel or 0.0))
            else:
                if drone.id in flight.rescued:
                    drone.pad_asked = False  # a deviation on the rescue route asks the rescue planner again
                resume = True  # planned from the hold, current item set: fly it
        late = 0
        if previous is not None and not initial:
            landed_at = flight.clock.step()
            diverge = flight.diverge.pop(id(route), None) or divergence_step(previous, route)
            if diverge is not None and landed_at >= diverge:
                late = landed_at - diverge + 1
                flight.stale_steps += late
        flight.emit("upload", drone.id, f"{n_items} items in {took_ms:.0f} ms"
                    + (f", {late} step(s) late" if late else ""), items=n_items, late_steps=late, ms=round(took_ms))
        # AUTO within the upload: until it is answered the route counts as still on its way.
        if not (resume and self.guard.resume(drone, serial)):
            self.upload_finished(drone, serial)
