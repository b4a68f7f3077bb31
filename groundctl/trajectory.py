"""A route as a flyable trajectory: position, velocity and acceleration in metres at any mission time.

Pure. The route is a schedule (a cell centre at each step); a copter cannot turn a corner in no time, so
each corner is blended: over the half step before and the half step after a step boundary the velocity
changes linearly from the leg before to the leg after (constant acceleration). The blended path passes
``step_s * dv / 8`` metres inside each corner and is back on the straight leg half a step after it, so a
vehicle on it is inside the scheduled cell at every step boundary when that is more than that far from
the cell's faces (10 m cells, 2 s steps, a 90 degree turn at 5 m/s: 1.8 m). Measured against ArduCopter
4.5.6 SITL flying it in GUIDED: docs/links.md.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from planner.grid import Frame
from planner.route import Route

Vec = tuple[float, float, float]
"""East, north, up (metres or metres per second) in the mission frame."""


@dataclass(frozen=True)
class Target:
    """Where the vehicle should be at one instant."""

    pos_m: Vec
    vel_m_s: Vec
    acc_m_s2: Vec


@dataclass(frozen=True)
class LegNeeds:
    """What flying a route needs of the autopilot (the largest over its legs), and where."""

    horizontal_m_s: float
    up_m_s: float
    down_m_s: float
    horizontal_acc_m_s2: float
    vertical_acc_m_s2: float
    worst_leg: dict[str, int]
    """For each need above, the route index of the leg (0 = the move out of the start) that needs it."""


class Trajectory:
    """The blended trajectory of one route in the mission frame (metres east, north, up from the origin)."""

    def __init__(self, route: Route, frame: Frame, step_s: float) -> None:
        if step_s <= 0:
            raise ValueError("step_s must be positive")
        self.step_s = step_s
        self.first_step = route.start.step
        self.points: list[Vec] = [frame.cell_to_local_m(s.cell) for s in route.steps]

    @property
    def last_step(self) -> int:
        return self.first_step + len(self.points) - 1

    def _vel(self, leg: int) -> Vec:
        """Velocity on leg ``leg`` (from point leg to leg + 1); zero before the first and after the last."""
        if leg < 0 or leg >= len(self.points) - 1:
            return (0.0, 0.0, 0.0)
        a, b = self.points[leg], self.points[leg + 1]
        return ((b[0] - a[0]) / self.step_s, (b[1] - a[1]) / self.step_s, (b[2] - a[2]) / self.step_s)

    def at(self, time_s: float) -> Target:
        """The target at mission time ``time_s`` (step k begins at ``k * step_s``)."""
        k = time_s / self.step_s - self.first_step
        last = len(self.points) - 1
        if k <= -0.5:
            return Target(self.points[0], (0.0, 0.0, 0.0), (0.0, 0.0, 0.0))
        if k >= last + 0.5:
            return Target(self.points[-1], (0.0, 0.0, 0.0), (0.0, 0.0, 0.0))
        corner = min(last, max(0, math.floor(k + 0.5)))
        u = k - corner  # -0.5 .. 0.5 around the corner
        vin, vout = self._vel(corner - 1), self._vel(corner)
        c = self.points[corner]
        s = self.step_s
        w = (u + 0.5) ** 2 / 2.0
        pos = tuple(c[j] + s * (vin[j] * u + (vout[j] - vin[j]) * w) for j in range(3))
        vel = tuple(vin[j] + (vout[j] - vin[j]) * (u + 0.5) for j in range(3))
        acc = tuple((vout[j] - vin[j]) / s for j in range(3))
        return Target(pos, vel, acc)  # type: ignore[arg-type]

    def needs(self) -> LegNeeds:
        """The largest horizontal speed, climb and descent rates and accelerations the route asks for."""
        best = {"horizontal_m_s": 0.0, "up_m_s": 0.0, "down_m_s": 0.0, "horizontal_acc_m_s2": 0.0,
                "vertical_acc_m_s2": 0.0}
        where = dict.fromkeys(best, 0)

        def note(key: str, value: float, leg: int) -> None:
            if value > best[key] + 1e-9:
                best[key], where[key] = value, leg

        for leg in range(len(self.points) - 1):
            v = self._vel(leg)
            note("horizontal_m_s", math.hypot(v[0], v[1]), leg)
            note("up_m_s", max(0.0, v[2]), leg)
            note("down_m_s", max(0.0, -v[2]), leg)
        for corner in range(len(self.points)):
            vin, vout = self._vel(corner - 1), self._vel(corner)
            leg = min(corner, len(self.points) - 2) if len(self.points) > 1 else 0
            note("horizontal_acc_m_s2", math.hypot(vout[0] - vin[0], vout[1] - vin[1]) / self.step_s, leg)
            note("vertical_acc_m_s2", abs(vout[2] - vin[2]) / self.step_s, leg)
        return LegNeeds(best["horizontal_m_s"], best["up_m_s"], best["down_m_s"], best["horizontal_acc_m_s2"],
                        best["vertical_acc_m_s2"], where)
