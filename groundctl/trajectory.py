"""A route as a flyable trajectory: position, velocity and acceleration in metres at any mission time.

Pure. The route is a schedule (a cell centre at each step); a copter cannot turn a corner in no time, so
each corner is blended: the trajectory is the schedule averaged over a sliding window (one step, or longer
for a sharp corner), so over the half window before and after a step boundary the velocity changes
linearly from the leg before to the leg after (constant acceleration). The blended path passes
``window * dv / 8`` metres inside a corner and is back on the straight leg half a window after it (10 m
cells, 2 s steps, a 90 degree turn at 5 m/s: 1.8 m; the vehicle is still inside the scheduled cell at the
step boundary). Measured against ArduCopter 4.5.6 SITL flying it in GUIDED: docs/links.md.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from planner.world.grid import Frame
from planner.world.route import Route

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


ACC_BUDGET_M_S2 = 4.0
"""Acceleration a trajectory may ask for (horizontal and vertical): ArduCopter accepts WPNAV_ACCEL up to
5 m/s^2, and a copter at its very limit does not keep to the schedule (the 1.25 margin of the limits)."""
MAX_CUT_FRACTION = 0.45
"""The blended path may pass at most this fraction of a cell's edge from a corner cell's centre: it stays
inside the scheduled cell at the step boundary."""


class Trajectory:
    """The blended trajectory of one route in the mission frame (metres east, north, up from the origin).

    The schedule (each cell centre at its step's start, straight legs between) averaged over a sliding window
    of ``window_s``: the velocity is the mean over the window, so at a corner it changes linearly over the
    window (constant acceleration dv / window). The window is one step, or longer where a corner would need
    more than ``ACC_BUDGET_M_S2`` (a 90 degree turn between diagonals, a reversal): ``dv / budget``.
    """

    def __init__(self, route: Route, frame: Frame, step_s: float, acc_budget_m_s2: float = ACC_BUDGET_M_S2
                 ) -> None:
        if step_s <= 0:
            raise ValueError("step_s must be positive")
        self.step_s = step_s
        self.first_step = route.start.step
        self.points: list[Vec] = [frame.cell_to_local_m(s.cell) for s in route.steps]
        self.t0_s = self.first_step * step_s
        self._cum: list[Vec] = [(0.0, 0.0, 0.0)]
        for i in range(len(self.points) - 1):
            a, b = self.points[i], self.points[i + 1]
            last = self._cum[-1]
            self._cum.append(tuple(last[j] + step_s * (a[j] + b[j]) / 2.0 for j in range(3)))  # type: ignore[arg-type]
        dv_h = dv_z = 0.0
        for corner in range(len(self.points)):
            vin, vout = self._vel(corner - 1), self._vel(corner)
            dv_h = max(dv_h, math.hypot(vout[0] - vin[0], vout[1] - vin[1]))
            dv_z = max(dv_z, abs(vout[2] - vin[2]))
        self.window_s = max(step_s, dv_h / acc_budget_m_s2, dv_z / acc_budget_m_s2)
        self.max_cut_m = (MAX_CUT_FRACTION * frame.cell_m, MAX_CUT_FRACTION * frame.cell_up_m)

    @property
    def last_step(self) -> int:
        return self.first_step + len(self.points) - 1

    @property
    def end_s(self) -> float:
        """Mission time from which it is at rest at the route's end."""
        return self.last_step * self.step_s + self.window_s / 2.0

    def _vel(self, leg: int) -> Vec:
        """Velocity on leg ``leg`` (from point leg to leg + 1); zero before the first and after the last."""
        if leg < 0 or leg >= len(self.points) - 1:
            return (0.0, 0.0, 0.0)
        a, b = self.points[leg], self.points[leg + 1]
        return ((b[0] - a[0]) / self.step_s, (b[1] - a[1]) / self.step_s, (b[2] - a[2]) / self.step_s)

    def _leg_at(self, t_s: float) -> int:
        return math.floor((t_s - self.t0_s) / self.step_s + 1e-12)

    def _pos(self, t_s: float) -> Vec:
        """The schedule itself (piecewise linear) at ``t_s``."""
        k = (t_s - self.t0_s) / self.step_s
        if k <= 0:
            return self.points[0]
        if k >= len(self.points) - 1:
            return self.points[-1]
        i = math.floor(k)
        f = k - i
        a, b = self.points[i], self.points[i + 1]
        return (a[0] + (b[0] - a[0]) * f, a[1] + (b[1] - a[1]) * f, a[2] + (b[2] - a[2]) * f)

    def _integral(self, t_s: float) -> Vec:
        """The schedule's integral from its first point's time (constant before and after it)."""
        last = len(self.points) - 1
        k = (t_s - self.t0_s) / self.step_s
        if k <= 0:
            return tuple(self.points[0][j] * (t_s - self.t0_s) for j in range(3))  # type: ignore[return-value]
        if k >= last:
            extra = t_s - (self.t0_s + last * self.step_s)
            return tuple(self._cum[last][j] + self.points[-1][j] * extra for j in range(3))  # type: ignore[return-value]
        i = math.floor(k)
        dt = t_s - (self.t0_s + i * self.step_s)
        a, b = self.points[i], self.points[i + 1]
        return tuple(self._cum[i][j] + dt * a[j] + dt * dt / (2.0 * self.step_s) * (b[j] - a[j])
                     for j in range(3))  # type: ignore[return-value]

    def at(self, time_s: float) -> Target:
        """The target at mission time ``time_s`` (step k begins at ``k * step_s``)."""
        h = self.window_s / 2.0
        lo, hi = self._integral(time_s - h), self._integral(time_s + h)
        pos = tuple((hi[j] - lo[j]) / self.window_s for j in range(3))
        p_lo, p_hi = self._pos(time_s - h), self._pos(time_s + h)
        vel = tuple((p_hi[j] - p_lo[j]) / self.window_s for j in range(3))
        v_lo, v_hi = self._vel(self._leg_at(time_s - h)), self._vel(self._leg_at(time_s + h))
        acc = tuple((v_hi[j] - v_lo[j]) / self.window_s for j in range(3))
        return Target(pos, vel, acc)  # type: ignore[arg-type]

    def needs(self) -> LegNeeds:
        """The largest horizontal speed, climb and descent rates (by leg) and accelerations (of the blended
        trajectory, sampled at a twentieth of a step) the route asks for, each with the leg where it is largest."""
        best = {"horizontal_m_s": 0.0, "up_m_s": 0.0, "down_m_s": 0.0, "horizontal_acc_m_s2": 0.0,
                "vertical_acc_m_s2": 0.0}
        where = dict.fromkeys(best, 0)
        last_leg = max(0, len(self.points) - 2)
        h = self.window_s / 2.0
        n = max(1, round((self.end_s - (self.t0_s - h)) / (self.step_s / 20.0)))

        def note(key: str, value: float, leg: int) -> None:
            if value > best[key] + 1e-9:
                best[key], where[key] = value, leg

        for leg in range(len(self.points) - 1):  # speeds by leg: a long leg is flown at its schedule's speed
            v = self._vel(leg)
            note("horizontal_m_s", math.hypot(v[0], v[1]), leg)
            note("up_m_s", max(0.0, v[2]), leg)
            note("down_m_s", max(0.0, -v[2]), leg)
        for i in range(n + 1):
            t = self.t0_s - h + i * (self.end_s - (self.t0_s - h)) / n
            a = self.at(t).acc_m_s2
            leg = max(0, min(last_leg, self._leg_at(t)))
            note("horizontal_acc_m_s2", math.hypot(a[0], a[1]), leg)
            note("vertical_acc_m_s2", abs(a[2]), leg)
        return LegNeeds(best["horizontal_m_s"], best["up_m_s"], best["down_m_s"], best["horizontal_acc_m_s2"],
                        best["vertical_acc_m_s2"], where)

    def corner_cut(self) -> tuple[float, float, int]:
        """The farthest the trajectory is from a scheduled cell centre at its step's start: horizontal and
        vertical metres, and the route index where the horizontal one is largest."""
        worst_h = worst_v = 0.0
        at_index = 0
        for i, point in enumerate(self.points):
            pos = self.at(self.t0_s + i * self.step_s).pos_m
            d_h = math.hypot(pos[0] - point[0], pos[1] - point[1])
            if d_h > worst_h:
                worst_h, at_index = d_h, i
            worst_v = max(worst_v, abs(pos[2] - point[2]))
        return worst_h, worst_v, at_index
