"""Conformance of a continuously flying vehicle with its schedule: deviation by a tolerance, with hysteresis.

Pure. A real copter is never exactly at the cell centre of its schedule; it is judged by how far it is
from where its trajectory (groundctl.trajectory) puts it at the same instant of vehicle time. Being behind
(late) or ahead along the route is the same error seen along the direction of flight, so the one distance
covers position and lateness: at the planned speed v, an along-track error of d metres is d / v seconds.

A drone is called deviating when its error exceeds the tolerance in every sample for ``RAISE_S`` of vehicle
time; it is back on schedule once the error has stayed below ``CLEAR_FRACTION`` of the tolerance for
``RAISE_S``. Values measured against ArduCopter 4.5.6 SITL in docs/links.md.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from groundctl.trajectory import Target, Vec

HORIZONTAL_TOLERANCE_M = 4.0
"""Largest accepted horizontal distance from the trajectory (SITL, calm air: 2.1 m at worst, median 0.7 m)."""
VERTICAL_TOLERANCE_M = 2.5
"""Largest accepted vertical distance from the trajectory (SITL, calm air: 1.1 m at worst)."""
RAISE_S = 1.0
"""Vehicle seconds the error must stay beyond the tolerance before it is a deviation (a gust is not one)."""
CLEAR_FRACTION = 0.5
"""After a deviation the error must fall below this fraction of the tolerance (for RAISE_S) to clear it."""


@dataclass(frozen=True)
class Error:
    """The vehicle against its target at one instant."""

    horizontal_m: float
    vertical_m: float
    along_m: float
    """Signed along-track error: negative behind the target (late), positive ahead (early)."""
    lateness_s: float
    """Along-track error in seconds at the target's speed (positive = late; 0 when the target hovers)."""

    def beyond(self, fraction: float = 1.0) -> bool:
        return (self.horizontal_m > fraction * HORIZONTAL_TOLERANCE_M
                or self.vertical_m > fraction * VERTICAL_TOLERANCE_M)


def error(observed_m: Vec, target: Target) -> Error:
    """The error of an observed position (metres east, north, up) against the target of the same instant."""
    d = tuple(observed_m[j] - target.pos_m[j] for j in range(3))
    speed = math.sqrt(sum(v * v for v in target.vel_m_s))
    along = sum(d[j] * target.vel_m_s[j] for j in range(3)) / speed if speed > 1e-6 else 0.0
    return Error(math.hypot(d[0], d[1]), abs(d[2]), along, -along / speed if speed > 1e-6 else 0.0)


class Conformance:
    """The deviation state of one drone, fed every position sample; True from ``observe`` raises a deviation."""

    def __init__(self, raise_s: float = RAISE_S) -> None:
        self.raise_s = raise_s
        self.deviating = False
        self._beyond_since: float | None = None
        self._within_since: float | None = None
        self.worst_horizontal_m = 0.0
        self.worst_vertical_m = 0.0
        self.worst_lateness_s = 0.0
        self.samples = 0
        self.horizontal_m: list[float] = []
        """Every horizontal error judged (the statistics the emulator's kinematics are tuned to, docs/emulator.md)."""

    def observe(self, time_s: float, err: Error) -> bool:
        """Feed one sample at vehicle mission time ``time_s``; True exactly when a deviation begins."""
        self.samples += 1
        self.horizontal_m.append(err.horizontal_m)
        self.worst_horizontal_m = max(self.worst_horizontal_m, err.horizontal_m)
        self.worst_vertical_m = max(self.worst_vertical_m, err.vertical_m)
        self.worst_lateness_s = max(self.worst_lateness_s, abs(err.lateness_s))
        if not self.deviating:
            if not err.beyond():
                self._beyond_since = None
                return False
            if self._beyond_since is None:
                self._beyond_since = time_s
            if time_s - self._beyond_since >= self.raise_s:
                self.deviating, self._within_since = True, None
                return True
            return False
        if err.beyond(CLEAR_FRACTION):
            self._within_since = None
        elif self._within_since is None:
            self._within_since = time_s
        elif time_s - self._within_since >= self.raise_s:
            self.deviating, self._beyond_since = False, None
        return False

    def percentile_horizontal_m(self, fraction: float) -> float:
        """The horizontal error below which ``fraction`` of the samples lie (0 without samples)."""
        if not self.horizontal_m:
            return 0.0
        ordered = sorted(self.horizontal_m)
        return ordered[min(len(ordered) - 1, int(fraction * len(ordered)))]

    def reset(self) -> None:
        """A new schedule is on board: judge it afresh."""
        self.deviating = False
        self._beyond_since = self._within_since = None
