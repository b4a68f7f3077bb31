"""The deviation judgement: is a drone's observation off the route on board? A policy the controller is given.

`GridDeviation` is the judgement of the emulator's world (a cell per step, fuel within a tolerance); a policy
for a vehicle that flies continuously (a tolerance in metres and seconds, with hysteresis) implements the same
`DeviationPolicy` protocol and is passed to `groundctl.controller.FleetController(deviation=...)`. Pure: no
I/O, no clock.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Protocol

from groundctl.tracking import FUEL_TOLERANCE, Deviation, compare
from planner.world.route import Route
from planner.world.types import Cell


@dataclass(frozen=True)
class Observation:
    """What telemetry says of one drone at mission ``step``, as the deviation judgement needs it."""

    step: int
    cell: Cell | None
    """The cell its position snapped to (None: not reported now, or too far from every cell centre)."""
    fuel: float | None
    """Fuel pinned to ``step`` (None: no reading that can be pinned to it)."""
    landing: bool
    """The vehicle reports it is landing (EXTENDED_SYS_STATE LANDING)."""
    mission_seq: int | None
    """The item it flies to (MISSION_CURRENT), None when unknown."""
    local_m: tuple[float, float, float] | None = None
    """Its position in the mission's frame (east, north, up metres), for policies judging in metres."""


class DeviationPolicy(Protocol):
    """Judges one observation against the route on board; may keep state (hysteresis) between calls."""

    def judge(self, drone: str, route: Route, seen: Observation) -> Deviation | None:
        """The deviation ``seen`` shows, or None when the drone is where (and as full as) its route says."""
        ...


@dataclass(frozen=True)
class GridDeviation:
    """A cell other than the route's at that step, or fuel off the plan by more than ``fuel_tolerance``.

    Not judged while it lands over its landing spot (from its last route step on, at the LAND item, or in
    landed state LANDING); from its last route step on but elsewhere it is late, and that is a deviation.
    """

    fuel_tolerance: float = FUEL_TOLERANCE

    def judge(self, drone: str, route: Route, seen: Observation) -> Deviation | None:
        end = route.end
        cell = seen.cell
        if seen.step >= end.step or seen.landing or (seen.mission_seq is not None
                                                     and seen.mission_seq >= len(route.steps) + 1):
            # Landing: it leaves the airspace at its last route step and its position drops to the ground.
            # Not over its landing spot when the plan says it is there: it is late (e.g. a late upload).
            if cell is None or (cell[0], cell[1]) == (end.cell[0], end.cell[1]) or seen.landing:
                return None
            return Deviation(drone, seen.step, "position", Cell(*cell), end.cell, seen.fuel, end.fuel)
        return compare(drone, route, seen.step, cell, seen.fuel, self.fuel_tolerance)
