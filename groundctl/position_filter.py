"""A physics check on reported positions: a jump faster than the vehicle can fly is not believed.

A GLOBAL_POSITION_INT from the vehicle's own address (unsigned links) can still be forged. Each report is
compared with the last one believed, by the vehicle time between them (``time_boot_ms``): a drone cannot
have moved further than its fastest speed for that time plus one step's movement (the emulator reports
cell centres, which jump a whole move at a step boundary, and a real GPS is noisy). The fastest speed is
the larger of the grid's (a move and the wind each shift a drone one cell per axis per step: two cells a
step) and ArduCopter's (the WPNAV_SPEED limit groundctl accepts, 20 m/s, plus a 10 m/s wind; 10 m/s up or
down). Height is not judged from or to the ground (less than ``GROUND_M`` above home): the emulator takes a
drone off to its start cell, and lands it, in one step. A report beyond it is dropped before any listener
sees it, and counted.

A wrong first report (the first one is believed: nothing is known before it) must not lock the real
vehicle out: refused reports that agree with each other by the same rule, at least ``REANCHOR_REPORTS`` of
them over ``REANCHOR_WALL_S`` of wall time with nothing believed in between, are the vehicle, and the filter
follows them from there (counted apart). A forger would have to silence the real vehicle for that long.

A forged stamp cannot buy a forged jump: a report stamped more than ``MAX_LEAD_STEPS`` after the last one
believed, or more than a step before it, is not believed either (a genuine one after a long silence or a
reboot is followed by the re-anchoring rule).
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from dataclasses import dataclass

from groundctl.link import Message, VehicleLink
from planner.world.grid import Frame

REAL_MAX_HORIZONTAL_M_S = 30.0
"""ArduCopter's largest WPNAV_SPEED groundctl accepts (20 m/s, docs/links.md) and a 10 m/s wind."""
REAL_MAX_VERTICAL_M_S = 10.0
"""ArduCopter's largest WPNAV_SPEED_UP groundctl accepts."""
GRID_CELLS_PER_STEP = 2
"""The emulator: a move and the wind each shift a drone up to one cell per axis in one step."""
MAX_LEAD_STEPS = 50
"""A report may be stamped at most this many steps after the last believed one (the mission clock's bound)."""
REANCHOR_REPORTS = 3
"""Refused reports in a row that agree with each other: the vehicle itself (after a wrong first report)..."""
REANCHOR_WALL_S = 1.0
"""... when they span this much wall time with no believed report between them (5 at 5 Hz)."""

GROUND_M = 1.0
"""A report less than this above home is on the ground (take-off and landing: any height change)."""

Vec = tuple[float, float, float]
Report = tuple[float, Vec, bool]
"""Vehicle seconds, (east, north, up) metres from the frame's origin, on the ground."""


@dataclass(frozen=True)
class SpeedLimits:
    """How far a vehicle can get: speeds, and the slack of one step's movement (both per axis group)."""

    horizontal_m_s: float
    vertical_m_s: float
    slack_horizontal_m: float
    slack_vertical_m: float
    step_s: float

    @classmethod
    def for_world(cls, frame: Frame, step_s: float) -> SpeedLimits:
        """The limits of a drone of this frame's grid flown at ``step_s`` seconds a step (or a real copter)."""
        grid_h_m = GRID_CELLS_PER_STEP * math.sqrt(2.0) * frame.cell_m
        grid_v_m = GRID_CELLS_PER_STEP * frame.cell_up_m
        return cls(max(grid_h_m / step_s, REAL_MAX_HORIZONTAL_M_S), max(grid_v_m / step_s, REAL_MAX_VERTICAL_M_S),
                   grid_h_m, grid_v_m, step_s)

    def reachable(self, before: Report, after: Report) -> bool:
        """Could a vehicle that reported ``before`` report ``after``?"""
        dt_s = after[0] - before[0]
        if not -self.step_s <= dt_s <= MAX_LEAD_STEPS * self.step_s:
            return False
        dt_s = abs(dt_s)
        (e0, n0, u0), (e1, n1, u1) = before[1], after[1]
        return (math.hypot(e1 - e0, n1 - n0) <= self.horizontal_m_s * dt_s + self.slack_horizontal_m
                and (before[2] or after[2] or abs(u1 - u0) <= self.vertical_m_s * dt_s + self.slack_vertical_m))


class PositionFilter:
    """Believes a vehicle's GLOBAL_POSITION_INT only where it could have flown (see the module docstring)."""

    def __init__(self, frame: Frame, limits: SpeedLimits, clock: Callable[[], float] = time.monotonic) -> None:
        self.frame = frame
        self.limits = limits
        self._clock = clock
        self._believed: Report | None = None
        self._refused: list[Report] = []
        self._refused_since_s = 0.0
        self.rejected = 0
        """Reports not believed."""
        self.reanchored = 0
        """Times the filter followed a run of refused reports that agreed with each other."""

    @classmethod
    def for_world(cls, frame: Frame, step_s: float, clock: Callable[[], float] = time.monotonic
                  ) -> PositionFilter:
        return cls(frame, SpeedLimits.for_world(frame, step_s), clock)

    def attach(self, link: VehicleLink) -> None:
        """Check every GLOBAL_POSITION_INT of ``link`` before its listeners (telemetry, tracking) see it."""
        link.message_filters.append(self.believe)

    def believe(self, msg: Message) -> bool:
        """False for a GLOBAL_POSITION_INT the vehicle cannot have flown to (every other message: True)."""
        if msg.get_type() != "GLOBAL_POSITION_INT" or (msg.lat == 0 and msg.lon == 0):
            return True  # 0, 0: no GPS fix yet (ArduPilot before its fix), nothing to anchor on
        report = (msg.time_boot_ms / 1000.0,
                  self.frame.geo_to_local_m(msg.lat / 1e7, msg.lon / 1e7, msg.alt / 1000.0),
                  msg.relative_alt < GROUND_M * 1000.0)
        if self._believed is None or self.limits.reachable(self._believed, report):
            self._believed = report
            self._refused.clear()
            return True
        now = self._clock()
        if self._refused and not self.limits.reachable(self._refused[-1], report):
            self._refused.clear()
        if not self._refused:
            self._refused_since_s = now
        self._refused.append(report)
        if len(self._refused) >= REANCHOR_REPORTS and now - self._refused_since_s >= REANCHOR_WALL_S:
            self._believed = report
            self._refused.clear()
            self.reanchored += 1
            return True
        self.rejected += 1
        return False
