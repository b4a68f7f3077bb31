"""Replanning and uploads for the flight controller: one replan job at a time in the planner process
(groundctl.planner_process), then the changed routes go to their vehicles (a mixin of
groundctl.controller.FleetController, which owns the state).
"""

from __future__ import annotations

import asyncio
import math
from concurrent.futures.process import BrokenProcessPool
from typing import TYPE_CHECKING, cast

from groundctl import fleet_links as links
from groundctl import mission as mission_client
from groundctl.airspace import PendingChange
from groundctl.controller_host import ControllerMixin
from groundctl.drone_life import Phase
from groundctl.errors import LinkError, MissionRejected
from groundctl.planner_process import PlannerFailed, ReplannerProcess  # noqa: F401  (re-exported)
from groundctl.report import percentile
from groundctl.vehicle_runtime import DroneRuntime, divergence_step, merge_route, seq_for_step
from planner.replan.changes import GoalChange, ReplanAll
from planner.world.route import Route, RouteStep
from planner.world.types import Cell

if TYPE_CHECKING:
    from planner.replan.changes import ReplanResult

REPLAN_ATTEMPTS = 3
"""A replan that raises is retried this many times (the last time as ReplanAll) before its changes drop."""

PLANNER_RETRY_S = 2.0
"""After a replan has failed REPLAN_ATTEMPTS + 1 times in a row, pending deviations ask again this much later."""

MAX_LEAD_STEPS = 8
"""The adaptive lead never exceeds this (nor goes below run.lead_steps)."""
MAX_HOLD_LEAD_STEPS = 100
"""A replan from a hold keeps the drone holding at most this many steps ahead (hold_lead)."""


class ReplanningMixin(ControllerMixin):
    """The replan worker, the application of its results and the uploads (state lives in FleetController)."""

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
        return min(MAX_LEAD_STEPS, math.ceil(need_s / self._wall_step_s()) + 1)

    def hold_lead(self) -> int:
        """The lead of a replan from a hold: all of the recent replan and upload latency, not capped.

        A held drone's state is known exactly (it stays put), so a long prediction does not drift; a route from
        the hold that comes after its hold is over cannot be flown (it is asked again, with the latency
        measured meanwhile), so the typical (median) replan is counted, not the p90: every step of hold burns
        fuel. On fleet100's storm the p90 (one 1.3 s storm job among 0.1 s ones) starts the routes from the
        holds 18 steps ahead, after more holding than the tanks hold.
        """
        recent = self.replan_latency_ms[-20:]
        uploads = self.upload_latency_ms[-20:]
        need_s = ((percentile(recent, 50) if recent else 0.0) + (percentile(uploads, 90) if uploads else 0.0)) / 1000.0
        return max(self.lead, min(MAX_HOLD_LEAD_STEPS, math.ceil(need_s / self._wall_step_s()) + 2))

    # --- replanning ------------------------------------------------------------------------------------

    async def _replan_worker(self) -> None:
        while True:
            await self._replan_wakeup.wait()
            self._replan_wakeup.clear()
            pinned = self.pinned_drones()
            deviating = any(d.deviation is not None and not d.deviation_sent and d.id not in pinned
                            and not d.ended and d.state in ("flying", "holding") for d in self.drones.values())
            if not (self._changes or deviating) or self.paused or self.replanner is None:
                continue
            # A breath (a quarter step) so the battery reading of a deviating step and the other reports of
            # this step join the same job.
            await asyncio.sleep(min(0.05, self._wall_step_s() / 4))
            now = max(self.clock.step(), 0)
            # An obstacle reported during this step (the step loop takes the airspace's queue only at the next
            # one) goes into this job: a deviating drone holding short of it is predicted in a world that has
            # it. Without it the prediction flew the drone through the obstacle ("replanning from (9, 10, 2) ...
            # seen at (3, 12, 2)" in the dynamic scenario) and the routes planned from there were wrong.
            reported = self.airspace.take_obstacles()
            self.note_closures(reported)
            self._changes.extend(reported)
            batch, self._changes = self._changes, []
            pinned = self.pinned_drones()  # again: links may have changed during the breath
            # A goal for a drone that cannot be told waits until its link is back (it rejoins then).
            self._deferred += [b for b in batch if isinstance(b[1], GoalChange) and b[1].drone in pinned]
            batch = [b for b in batch if not (isinstance(b[1], GoalChange) and b[1].drone in pinned)]
            changes = [c for _, c, _ in batch]
            # Deviating drones are predicted in the world as this job will leave it (a closure just
            # reported is where the vehicle holds).
            preview = self.airspace.preview(changes)
            # A pinned drone's deviation waits (nothing could be uploaded to it; the rescued ones ask the rescue).
            states = [d.state_change(self, now, preview) for d in self.drones.values()
                      if d.deviation is not None and d.id not in pinned and not d.ended
                      and d.state in ("flying", "holding")]  # a drone landing meanwhile needs no route
            changes += [c for c in states if c is not None]
            changes = [c for c in changes if c is not None]
            began = self._clock()
            self.replan_running = True
            self.replan_started_s = self._clock()
            try:
                result = await self.replanner.apply(changes, now, self.effective_lead(), pinned)
            except Exception as exc:  # a planner bug or a dead process must not end the flight: say so, retry
                self._replan_failed(batch, exc)
                continue
            finally:
                self.replan_running = False
            self._replan_failures = 0
            if self.planner_state != "ok":
                self.planner_state = "ok"
                self._emit("planner", None, "planner process running again (restarted from the last plan)")
            self.replan_latency_ms.append((self._clock() - began) * 1000.0)
            self._apply_result(result, batch, now)

    def wake_replanner(self) -> None:
        """Have the replan worker look for work now (changes, deviations)."""
        self._replan_wakeup.set()

    def replan_from(self, drone: DroneRuntime, state: RouteStep, seq: int | None = None) -> None:
        """Replan ``drone`` from ``state`` (where it is, or holds): the next replan job starts it there."""
        drone.replan_from(state, seq)
        self.wake_replanner()

    def rejoin(self, drone: DroneRuntime) -> None:
        """Its link is back: the goal changes kept for it go to the replanner; a failed upload is sent again."""
        back = [b for b in self._deferred if getattr(b[1], "drone", None) == drone.id]
        self._deferred = [b for b in self._deferred if getattr(b[1], "drone", None) != drone.id]
        if back:
            self._changes.extend(back)
            self.wake_replanner()
        if drone.unsent is not None and not drone.ended:
            self._start_upload(drone, drone.unsent)
        if drone.deviation is not None:
            drone.deviation_sent = False  # judged again from where it is now
            self.wake_replanner()

    def pinned_drones(self) -> frozenset[str]:
        """Drones whose link is down: they fly their last uploaded mission, which stays reserved as it is."""
        return frozenset(d.id for d in self.drones.values()
                         if not d.ended and (not d.link.is_up or d.id in self.rescued))

    def _replan_failed(self, batch: list[PendingChange], exc: Exception) -> None:
        """Keep what was learnt for the next attempt (a step later, deviations re-predicted); give up after 3."""
        self._replan_failures += 1
        text = str(exc)[:200]
        if isinstance(exc, BrokenProcessPool):
            # Visible, and the next job starts a new process from the last plan it returned; meanwhile the
            # safety rules (groundctl.guard) hold the drones that would fly into a closure.
            self.planner_state = "restarting"
            self._emit("planner", None, "planner process died; starting a new one from the last plan "
                       f"(attempt {self._replan_failures})")
        for drone in self.drones.values():
            if drone.deviation is not None:
                drone.deviation_sent = False
        if self._replan_failures <= REPLAN_ATTEMPTS:
            self._emit("error", None, f"replan failed ({type(exc).__name__}: {text}); retrying")
            self._changes = batch + self._changes
            if self._replan_failures == REPLAN_ATTEMPTS:  # last try: replan everybody from where they are
                self._changes.append(("replan", ReplanAll(), "retry after a failed replan"))
            self._after(self._wall_step_s(), self.wake_replanner)
        else:
            self._replan_failures = 0
            if isinstance(exc, BrokenProcessPool):
                self.planner_state = "down"
            self._emit("error", None, f"replan failed {REPLAN_ATTEMPTS + 1} times, changes dropped: {text}")
            # Drones still waiting for a route (held, deviating) ask again later: never left waiting for good.
            self._after(PLANNER_RETRY_S, self.wake_replanner)

    def _apply_result(self, result: ReplanResult, batch: list[PendingChange], now: int) -> None:
        self.airspace.adopt(result.world)
        why = "; ".join(text for _, _, text in batch if text)[:160]
        if not result.replanned and why:
            self._emit("airspace", None, f"learnt, no route affected: {why}")
        for note in result.notes:
            self._emit("conflict", None, f"cannot be replanned away: {note}")
        for drone_id, reason in result.replanned.items():
            drone = self.drones.get(drone_id)
            new = result.plan.routes.get(drone_id)
            if drone is None or new is None or drone.ended or drone_id in self.rescued:
                continue
            from_hold = reason == "deviation" and drone.state == "holding" and drone.prefix_hold
            prefix = drone.take_prefix(new.start.step)
            merged = merge_route(drone.route, prefix, new)
            if from_hold and prefix is not None:
                drone.hold_plan = merged  # AUTO again once this is on the vehicle
                drone.hold_until = prefix[-1].step
            self.replans_by_reason[reason] = self.replans_by_reason.get(reason, 0) + 1
            drone.replans += 1
            goal = result.plan.goals.get(drone_id)
            if goal is not None:
                drone.goal = Cell(*goal)
            drone.parked = drone_id in result.plan.parked
            if reason in ("traffic", "conflict"):
                what = "traffic" if reason == "traffic" else "another drone's new route or flight"
                self._emit("conflict", drone_id, f"predicted conflict with {what}; rerouted")
            self._emit("replan", drone_id, f"{reason}: {len(merged.steps) - 1} steps to "
                       f"{tuple(merged.end.cell)}" + (f" ({why})" if why and reason != "deviation" else ""),
                       reason=reason, from_step=new.start.step)
            if drone_id in result.parked:
                self._emit("parked", drone_id, f"cannot reach its goal: sent to pad {tuple(merged.end.cell)}")
            # After a deviation the old mission is flown along the predicted prefix: the new route only
            # differs from what the vehicle does from the end of that prefix on.
            self._diverge[id(merged)] = prefix[-1].step if prefix else None
            self._start_upload(drone, merged, fresh=reason == "deviation")
        for drone_id, infeasible in result.failed.items():
            drone = self.drones.get(drone_id)
            if drone is None or drone.ended:
                continue
            if drone_id not in result.replanned:
                # e.g. a goal change for a drone that lands before it could take effect: it flies on.
                self._emit("info", drone_id, f"change not applied ({infeasible.reason}: {infeasible.detail})")
                continue
            why = f"no safe route ({infeasible.reason}: {infeasible.detail})"
            if drone.state == "flying" and not drone.guard_busy and self.hold_clear_now(drone):
                # A first failure in flight (e.g. traffic seen too late for the route it flies): hold where it is
                # and be replanned from there; only a drone that cannot even be replanned from a hold lands.
                self._emit("safety", drone_id, f"{why}: holding (LOITER), to be replanned from the hold")
                drone.guard_busy = True
                self._spawn(self._hold(drone, None), f"hold {drone_id}")
                continue
            self.land_now(drone_id, "failed", f"{why}: landing where it is")  # one line, not the operator's

    def _start_upload(self, drone: DroneRuntime, route: Route, fresh: bool = False) -> None:
        """Upload ``route`` now, or right after the upload in flight (a newer plan supersedes a queued one).

        An upload in flight is not cancelled: under packet loss an upload takes seconds, and cancelling it
        for every newer plan could starve the vehicle of any new mission at all. Only a replan after a
        deviation (``fresh``) cancels it: the plan in flight starts from where the vehicle is not.
        """
        drone.route = route
        if drone.upload is not None and not drone.upload.done():
            if not fresh:
                drone.queued = route
                return
            drone.upload.cancel()  # it deviated: the plan in flight starts from where it is not
        drone.queued = None
        drone.upload = asyncio.get_running_loop().create_task(self._upload_then_next(drone, route))

    async def _upload_then_next(self, drone: DroneRuntime, route: Route) -> None:
        await self._upload(drone, route)
        while drone.queued is not None and not drone.ended:
            route, drone.queued = drone.queued, None
            await self._upload(drone, route)

    async def _upload(self, drone: DroneRuntime, route: Route, initial: bool = False) -> None:
        items = mission_client.route_to_items(route, self.world.frame, step_s=self.step_s)
        previous = drone.flying
        began = self._clock()
        try:
            if initial:
                drone.life.to(Phase.UPLOADING)
            await links.upload(drone, items)
            if not initial:
                seq = seq_for_step(route, self.clock.step() + 1, len(items))
                await links.set_current(drone, seq)
        except asyncio.CancelledError:
            raise
        except (LinkError, MissionRejected) as exc:
            self._emit("error", drone.id, f"upload failed: {exc}")
            drone.unsent = route
            if initial:
                drone.life.to(Phase.FAILED)
            return
        if self.on_upload_confirmed(drone, route, previous, initial, len(items), (self._clock() - began) * 1000.0):
            # AUTO within the upload's task: until it is confirmed the route counts as still on its way.
            await self.resume_auto(drone)

    def on_upload_confirmed(self, drone: DroneRuntime, route: Route, previous: Route | None, initial: bool,
                            n_items: int, took_ms: float) -> bool:
        """``route`` is on the vehicle (its current item set, after ``took_ms``): it is the route judged now.

        Returns:
            True when the drone goes back to AUTO now: it is held and this is its route from the hold (unless
            that route came too late to be flown).
        """
        resume = False
        # The initial uploads count too: they measure the link (loss, latency) before the first replan.
        self.upload_latency_ms.append(took_ms)
        drone.flying = route
        drone.unsent = None
        drone.guard_asked = False
        if drone.state != "holding":
            drone.deviation = None
        elif route is drone.hold_plan:
            hold_until = drone.hold_until  # None: the avoiding route it was held for, flown late on purpose
            if hold_until is not None and self.clock.step() > hold_until:
                # It should have left the hold already: flying it now would chase waypoints in a straight line
                # (across the closure, for an autopilot that does not know it). It holds on; asked again.
                self._emit("safety", drone.id, f"route from the hold came {self.clock.step() - hold_until} "
                           "step(s) late: still holding, replanning with a longer hold")
                drone.hold_plan = None
                if self.rescued.pop(drone.id, None) is not None:
                    drone.pad_asked = False  # the rescue planner is asked again, with a longer hold
                # cast, not a check: a held drone has its hold cell (guard._hold sets both).
                self.replan_from(drone, RouteStep(self.clock.step(), cast(Cell, drone.hold_cell),
                                                  drone.track.last_fuel or 0.0))
            else:
                if drone.id in self.rescued:
                    drone.pad_asked = False  # a deviation on the rescue route asks the rescue planner again
                resume = True  # planned from the hold, current item set: fly it
        late = 0
        if previous is not None and not initial:
            landed_at = self.clock.step()
            diverge = self._diverge.pop(id(route), None) or divergence_step(previous, route)
            if diverge is not None and landed_at >= diverge:
                late = landed_at - diverge + 1
                self.stale_steps += late
        self._emit("upload", drone.id, f"{n_items} items in {took_ms:.0f} ms"
                   + (f", {late} step(s) late" if late else ""), items=n_items, late_steps=late, ms=round(took_ms))
        return resume
