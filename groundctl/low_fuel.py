"""The low-fuel rule: a drone off its plan whose replan is late is routed to the nearest pad it can reach.

When a drone that is off its plan (deviating, or held by the safety rules) has less fuel than it needs to reach
the nearest pad (``pad_reserve``) and still no new route, it is held (LOITER) and a planner FleetReplanner
built from the replanner's last plan (every other drone's route reserved) is asked, in the rescue planner's
process (groundctl.rescue_planner), to replan it from the hold: the replanner's own pad parking sends it to the
nearest pad it can reach and stay on (or to its goal if that is still within reach). Only when no pad is
reachable does it land where it is (and, with the tank nearly dry, always:
groundctl.core_state.EMERGENCY_RESERVE_FUEL). Owned by groundctl.flight_core.FlightCore.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass

from groundctl.core_state import EMERGENCY_RESERVE_FUEL, CoreState
from groundctl.flight_actions import Rescue
from groundctl.report import percentile
from groundctl.vehicle_runtime import DroneRuntime, merge_route
from planner.fleet.plan import FleetPlan
from planner.replan.changes import Change, ReplanResult, StateChange
from planner.world.autopilot import hold_burn
from planner.world.grid import World
from planner.world.route import RouteStep
from planner.world.types import WAIT, Cell, Objective

PAD_FUEL_PER_CELL = 1.5
"""Fuel assumed per cell of (Chebyshev) distance to the nearest pad when judging whether it is still in reach."""
PARK_LEAD_STEPS = 3
"""The pad route starts at least this many steps after the question (it holds meanwhile: the search and the
upload; more when they have been measured slower)."""
RESCUE_AFTER_S = 2.0
"""The rescue planner is asked only when the replanner process is down, or its job has run this long."""
PARK_TIMEOUT_S = 3.0
"""Wall time the pad search may take before the drone lands where it is instead (the landing reserve still
lands it earlier if the tank runs that low meanwhile)."""


def nearest_pad_distance(world: World, cell: Cell) -> int | None:
    """Chebyshev distance from ``cell`` to the nearest station or safe zone (None: no pads)."""
    pads = world.stations | world.safe_zones
    if not pads:
        return None
    return min(max(abs(p[0] - cell[0]), abs(p[1] - cell[1]), abs(p[2] - cell[2])) for p in pads)


def pad_reserve(world: World, cell: Cell) -> float:
    """Fuel below which a drone at ``cell`` waiting for a route is sent to a pad rather than waiting on."""
    distance = nearest_pad_distance(world, cell)
    if distance is None:
        return EMERGENCY_RESERVE_FUEL
    return EMERGENCY_RESERVE_FUEL + PAD_FUEL_PER_CELL * max(1, distance)


@dataclass(frozen=True)
class ParkRequest:
    """One pad search for held drones: what groundctl.rescue_planner.RescuePlanner.park is given."""

    world: World
    plan: FleetPlan
    changes: list[Change]
    now_step: int
    horizon: int
    objective: Objective
    prefixes: dict[str, list[RouteStep]]
    """Each drone's hold until its pad route starts (the route uploaded begins with it)."""


class LowFuelRule:
    """The low-fuel rule: when to ask for a pad, the search to ask, and what its answer means."""

    def __init__(self, flight: CoreState) -> None:
        self.flight = flight

    def check(self, drone: DroneRuntime, fuel: float) -> None:
        """Called every step for a drone off its plan with no new route yet (fuel above the landing reserve)."""
        flight = self.flight
        cell = drone.hold_cell or drone.track.last_cell
        if drone.pad_asked or cell is None or not flight.has_replanner or flight.last_plan is None:
            return
        if drone.uploading:
            return  # a new route is on its way (under packet loss an upload takes seconds): not late yet
        busy_s = flight.wall() - flight.replan_started_s if flight.replan_running else 0.0
        if flight.planner_state == "ok" and busy_s < RESCUE_AFTER_S:
            # The replanner will answer soon: a second search now would only slow it down (2 cores; on
            # fleet100's storm, with the rescue searching too, the storm replan does not finish in the flight).
            return
        if fuel >= pad_reserve(flight.world, cell):
            return
        drone.pad_asked = True
        flight.emit("safety", drone.id, f"fuel {fuel:.1f} and no new route yet: looking for the nearest pad")
        flight.act(Rescue(drone.id))

    def _park_lead(self) -> int:
        """Steps the drone holds before its pad route starts: the rescue search and the upload, as measured."""
        rescues, uploads = self.flight.rescue_latency_ms[-10:], self.flight.upload_latency_ms[-20:]
        need_ms = (percentile(rescues, 90) if rescues else 0.0) + (percentile(uploads, 90) if uploads else 0.0)
        need_s = need_ms / 1000.0
        return max(PARK_LEAD_STEPS, math.ceil(need_s / self.flight.wall_step_s) + 1)

    def park_request(self, drones: list[DroneRuntime]) -> ParkRequest:
        """The pad search for ``drones`` (held, each with its hold cell), every other route reserved."""
        flight = self.flight
        world = flight.guard_world()
        now = max(flight.clock.step(), 0)
        prefixes: dict[str, list[RouteStep]] = {}
        changes: list[Change] = []
        for drone in drones:
            cell = Cell(*drone.hold_cell)  # type: ignore[misc]
            fuel = drone.track.last_fuel if drone.track.last_fuel is not None else 0.0
            prefix = [RouteStep(now, cell, fuel)]
            for _ in range(self._park_lead()):  # it holds while the route is planned and uploaded
                last = prefix[-1]
                burn = hold_burn(world, cell)
                prefix.append(RouteStep(last.step + 1, cell, max(0.0, round(last.fuel - burn, 9)), WAIT, (0, 0, 0),
                                        burn))
            prefixes[drone.id] = prefix
            changes.append(StateChange(drone.id, cell, prefix[-1].fuel, prefix[-1].step))
        plan = flight.last_plan
        assert plan is not None  # check asks only once there is one (a plan is never dropped)
        if flight.rescued:  # the pad routes given so far are reserved too
            plan = dataclasses.replace(plan, routes={**plan.routes, **flight.rescued},
                                       parked={**plan.parked, **{d: r.end.cell for d, r in flight.rescued.items()}})
        options = flight.mission.options
        return ParkRequest(world, plan, changes, now, options.horizon, options.objective, prefixes)

    def rescue_result(self, drones: list[DroneRuntime], request: ParkRequest, result: ReplanResult | None,
                      took_ms: float) -> None:
        """The pad search's answer (None: it failed or timed out) for the drones it was asked for."""
        self.flight.rescue_latency_ms.append(took_ms)
        for drone in drones:
            self.take_rescue(drone, result, request.prefixes[drone.id], took_ms)

    def take_rescue(self, drone: DroneRuntime, result: ReplanResult | None, prefix: list[RouteStep],
                    took_ms: float) -> None:
        """Land it (no pad in reach) or upload its route to the pad (or its goal), pinned there."""
        flight = self.flight
        if drone.ended or drone.state != "holding":
            return
        route = result.plan.routes.get(drone.id) if result is not None else None
        if result is None or route is None or drone.id in result.failed:
            flight.land_now(drone.id, "safety", "low on fuel and no pad within reach: landing where it is")
            return
        merged = merge_route(drone.route, prefix, route)
        drone.parked = drone.id in result.plan.parked
        # Its route now comes from the rescue: the replanner's answers for it (planned from an older state)
        # are not applied, and it is pinned there (its old route stays reserved; see docs/flight.md).
        flight.rescued[drone.id] = route
        drone.hold_plan = merged  # AUTO again once it is on the vehicle
        drone.hold_until = prefix[-1].step
        if drone.parked:
            flight.emit("parked", drone.id, f"low on fuel: sent to pad {tuple(merged.end.cell)} "
                       f"(found in {took_ms:.0f} ms)")
        else:
            flight.emit("replan", drone.id, f"low fuel: {len(merged.steps) - 1} steps to its goal "
                       f"(found in {took_ms:.0f} ms)", reason="fuel")
            flight.replans_by_reason["fuel"] = flight.replans_by_reason.get("fuel", 0) + 1
        drone.replans += 1
        flight.start_upload(drone, merged, fresh=True)
