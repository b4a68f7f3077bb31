"""Continuous flight like ArduCopter's, for ``sitl-sim --kinematics ardupilot`` (no I/O, no clock).

The grid emulator moves a vehicle one cell per step. With this model a vehicle in GUIDED follows the
position, velocity and acceleration targets it is sent (SET_POSITION_TARGET_GLOBAL_INT) as ArduCopter does:
the target runs on by its velocity and acceleration between messages, the vehicle's acceleration is the
target's plus a correction of its position and velocity error, limited by WPNAV_ACCEL / WPNAV_ACCEL_Z and
reached with a lag (ArduCopter's jerk limit, PSC_JERK_XY), its speed limited by WPNAV_SPEED, _UP and _DN.
A take-off spools up, then climbs at ArduCopter SITL's measured rate; LAND descends at LAND_SPEED. Numbers
from ArduCopter 4.5.6 SITL, measured (docs/emulator.md). Positions are metres east, north, up from the
mission frame's origin; times are mission seconds (the emulator's sim time).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

Vec = tuple[float, float, float]

SPOOL_S = 2.4
"""Seconds from NAV_TAKEOFF to lift-off (SITL: 7.5 m reached 8.0 s after arming, 1.4 m/s once climbing)."""
TAKEOFF_CLIMB_M_S = 1.4
"""Climb rate of a take-off (SITL: 0.7 m to 10 m in 6.6 s)."""
LAND_SPEED_M_S = 0.5
"""ArduCopter's LAND_SPEED (50 cm/s) for the final descent."""
POS_GAIN = 1.0
"""1/s: PSC_POSXY_P's default."""
VEL_GAIN = 2.0
"""1/s: the velocity loop's (PSC_VELXY_P 2.0)."""
DT_S = 0.02
"""Integration step (ArduCopter's position controller runs at 50 Hz or more)."""


@dataclass
class Limits:
    """The vehicle's limits in SI units (from its WPNAV_* and PSC_JERK_XY parameters)."""

    speed_xy_m_s: float = 10.0
    speed_up_m_s: float = 2.5
    speed_dn_m_s: float = 1.5
    acc_xy_m_s2: float = 2.5
    acc_z_m_s2: float = 1.0
    jerk_xy_m_s3: float = 5.0


@dataclass
class _Target:
    pos: Vec
    vel: Vec
    acc: Vec
    t_s: float

    def at(self, t_s: float) -> tuple[Vec, Vec]:
        dt = t_s - self.t_s
        pos = tuple(self.pos[j] + self.vel[j] * dt + 0.5 * self.acc[j] * dt * dt for j in range(3))
        vel = tuple(self.vel[j] + self.acc[j] * dt for j in range(3))
        return pos, vel  # type: ignore[return-value]


class Kinematics:
    """One vehicle's continuous state; ``advance(t)`` integrates it up to mission time ``t``."""

    def __init__(self, pos_m: Vec, t_s: float, limits: Callable[[], Limits]) -> None:
        self.pos: Vec = pos_m
        self.vel: Vec = (0.0, 0.0, 0.0)
        self.acc: Vec = (0.0, 0.0, 0.0)
        self.t_s = t_s
        self._limits = limits
        self.phase = "ground"
        """ground, spool, climb, hold (at a target), land."""
        self._target: _Target | None = None
        self._climb_to_m = 0.0
        self._spool_until_s = 0.0
        self.ground_m = pos_m[2]

    # --- commands ------------------------------------------------------------------------------------

    def take_off(self, up_m: float, t_s: float) -> None:
        self.advance(t_s)
        self.phase, self._climb_to_m, self._spool_until_s = "spool", up_m, t_s + SPOOL_S
        self._target = None

    def set_target(self, pos: Vec, vel: Vec, acc: Vec, t_s: float) -> None:
        """A GUIDED target (position, velocity, acceleration) as of mission time ``t_s``."""
        self.advance(t_s)
        if self.phase in ("ground", "land"):
            return
        self.phase = "hold"
        self._target = _Target(pos, vel, acc, t_s)

    def hover(self, t_s: float) -> None:
        """Hold where it is (LOITER, BRAKE, a mode without targets)."""
        self.advance(t_s)
        if self.phase not in ("ground", "land", "spool", "climb"):
            self.phase, self._target = "hold", _Target(self.pos, (0.0, 0.0, 0.0), (0.0, 0.0, 0.0), t_s)

    def land(self, t_s: float) -> None:
        self.advance(t_s)
        if self.phase != "ground":
            self.phase, self._target = "land", None

    @property
    def on_ground(self) -> bool:
        return self.phase == "ground"

    # --- integration ---------------------------------------------------------------------------------

    def advance(self, t_s: float) -> None:
        while self.t_s < t_s - 1e-9:
            dt = min(DT_S, t_s - self.t_s)
            self._step(dt)
            self.t_s += dt

    def _step(self, dt: float) -> None:
        lim = self._limits()
        if self.phase == "ground":
            self.vel = self.acc = (0.0, 0.0, 0.0)
            return
        if self.phase == "spool":
            if self.t_s + dt >= self._spool_until_s:
                self.phase = "climb"
            return
        if self.phase == "climb":
            up = min(self._climb_to_m, self.pos[2] + TAKEOFF_CLIMB_M_S * dt)
            self.vel = (0.0, 0.0, (up - self.pos[2]) / dt)
            self.pos = (self.pos[0], self.pos[1], up)
            if up >= self._climb_to_m - 1e-6:
                self.phase, self.vel = "hold", (0.0, 0.0, 0.0)
                self._target = _Target(self.pos, (0.0, 0.0, 0.0), (0.0, 0.0, 0.0), self.t_s)
            return
        if self.phase == "land":
            down = max(self.ground_m, self.pos[2] - LAND_SPEED_M_S * dt)
            self.vel = (0.0, 0.0, (down - self.pos[2]) / dt)
            self.pos = (self.pos[0], self.pos[1], down)
            if down <= self.ground_m + 1e-6:
                self.phase, self.vel, self.acc = "ground", (0.0, 0.0, 0.0), (0.0, 0.0, 0.0)
            return
        target = self._target
        if target is None:
            return
        t_pos, t_vel = target.at(self.t_s)
        want = [target.acc[j] + VEL_GAIN * (t_vel[j] + POS_GAIN * (t_pos[j] - self.pos[j]) - self.vel[j])
                for j in range(3)]
        horizontal = math.hypot(want[0], want[1])
        if horizontal > lim.acc_xy_m_s2:
            want[0], want[1] = want[0] * lim.acc_xy_m_s2 / horizontal, want[1] * lim.acc_xy_m_s2 / horizontal
        want[2] = max(-lim.acc_z_m_s2, min(lim.acc_z_m_s2, want[2]))
        # The lean angle follows with a lag: the jerk limit's time constant (acceleration / jerk).
        lag_s = max(DT_S, lim.acc_xy_m_s2 / max(lim.jerk_xy_m_s3, 1e-3) / 4.0)
        acc = tuple(self.acc[j] + (want[j] - self.acc[j]) * min(1.0, dt / lag_s) for j in range(3))
        vel = [self.vel[j] + acc[j] * dt for j in range(3)]
        speed = math.hypot(vel[0], vel[1])
        if speed > lim.speed_xy_m_s:
            vel[0], vel[1] = vel[0] * lim.speed_xy_m_s / speed, vel[1] * lim.speed_xy_m_s / speed
        vel[2] = max(-lim.speed_dn_m_s, min(lim.speed_up_m_s, vel[2]))
        self.acc = acc  # type: ignore[assignment]
        self.vel = (vel[0], vel[1], vel[2])
        self.pos = (self.pos[0] + vel[0] * dt, self.pos[1] + vel[1] * dt,
                    max(self.ground_m, self.pos[2] + vel[2] * dt))
