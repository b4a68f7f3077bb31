"""Continuous flight like ArduCopter's, for ``sitl-sim --kinematics ardupilot`` (no I/O, no clock).

The grid emulator moves a vehicle one cell per step. With this model a vehicle in GUIDED follows the
position, velocity and acceleration targets it is sent (SET_POSITION_TARGET_GLOBAL_INT) as ArduCopter does:
the target runs on by its velocity and acceleration between messages, the vehicle's acceleration is the
target's (taken up with ArduCopter's jerk limit, PSC_JERK_XY) plus a correction of its position and
velocity error, limited by WPNAV_ACCEL / WPNAV_ACCEL_Z and reached after a delay, its speed limited by
WPNAV_SPEED, _UP and _DN.
The air drags the copter (quadratic in its airspeed, so the true wind pushes it and flying costs lean
that no feedforward supplies); ArduCopter's velocity integrator (PSC_VELXY_I) learns that push, so a
copter lags its target when it changes speed and drifts when the wind changes, as SITL's does. A take-off
spools up, then climbs at ArduCopter SITL's measured rate; LAND descends at LAND_SPEED. Numbers from
ArduCopter 4.5.6 SITL, measured (docs/emulator.md). Positions are metres east, north, up from the
mission frame's origin; times are mission seconds (the emulator's sim time).
"""

from __future__ import annotations

import math
from collections import deque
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
VEL_I_GAIN = 1.0
"""1/s^2: the velocity loop's integrator (PSC_VELXY_I 1.0)."""
VEL_I_MAX_M_S2 = 10.0
"""The integrator's bound (PSC_VELXY_IMAX 1000 cm/s^2)."""
DRAG_PER_M = 0.02
"""1/m: drag acceleration = DRAG_PER_M * airspeed^2 against the airspeed. Fitted with ACC_DELAY_S to SITL's
tracking errors in calm air and in a 5 m/s wind (SITL's frame model itself needs 45 degrees of lean at 15 m/s,
0.043 / m, but with that the emulator lagged less in a tailwind than SITL does; docs/emulator.md)."""
ACC_DELAY_S = 0.4
"""Seconds from the controller's acceleration demand to the lean that starts to give it (a pure delay: target
shaping, the attitude loops and the motors). Fitted to SITL's tracking of groundctl's trajectories: SITL lags
1.1 m one second after a start from rest and 2.3 m at its peak, then holds the straight legs within 0.1 m
(docs/emulator.md)."""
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
    guided_timeout_s: float = 3.0
    """GUID_TIMEOUT: a target that has not been renewed for this long stops running on (the copter brakes)."""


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
        self.wind: Vec = (0.0, 0.0, 0.0)
        """The true wind at the vehicle (m/s east, north, up; the vertical part is not simulated)."""
        self._integ: tuple[float, float] = (0.0, 0.0)
        self._ff: Vec = (0.0, 0.0, 0.0)
        """The target's acceleration as the jerk limit lets it through (the feedforward)."""
        self._demands: deque[tuple[float, float, float]] = deque()
        """The controller's acceleration demands of the last ACC_DELAY_S, oldest first (what the lean reaches next)."""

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
                # The climb is flown in place: the integrator holds the wind's push by then (SITL drifts a
                # little while it climbs and is back over its take-off point at the top).
                push = drag((0.0, 0.0), self.wind)
                self._integ = (-push[0], -push[1])
                self.acc = (self._integ[0], self._integ[1], 0.0)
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
        if self.t_s - target.t_s > lim.guided_timeout_s and any(target.vel + target.acc):
            target = self._target = stop_target(target, lim)
        t_pos, t_vel = target.at(self.t_s)
        off = (t_pos[0] - self.pos[0], t_pos[1] - self.pos[1])
        gain = sqrt_gain(math.hypot(*off), lim.acc_xy_m_s2)
        vel_error = [t_vel[0] + gain * off[0] - self.vel[0], t_vel[1] + gain * off[1] - self.vel[1],
                     t_vel[2] + POS_GAIN * (t_pos[2] - self.pos[2]) - self.vel[2]]
        # The target's acceleration is taken up with the jerk limit's lag (acceleration / jerk): it shapes the
        # feedforward; the feedback below is not lagged by it (a lagged feedback loop would oscillate).
        lag_s = max(DT_S, lim.acc_xy_m_s2 / max(lim.jerk_xy_m_s3, 1e-3) / 4.0)
        self._ff = tuple(self._ff[j] + (target.acc[j] - self._ff[j]) * min(1.0, dt / lag_s)  # type: ignore[assignment]
                         for j in range(3))
        want = [self._ff[j] + VEL_GAIN * vel_error[j] + (self._integ[j] if j < 2 else 0.0) for j in range(3)]
        horizontal = math.hypot(want[0], want[1])
        if horizontal > lim.acc_xy_m_s2:
            want[0], want[1] = want[0] * lim.acc_xy_m_s2 / horizontal, want[1] * lim.acc_xy_m_s2 / horizontal
        else:  # the integrator holds still while the demand is limited (ArduCopter's limit flags: no wind-up)
            self._integ = (max(-VEL_I_MAX_M_S2, min(VEL_I_MAX_M_S2, self._integ[0] + VEL_I_GAIN * vel_error[0] * dt)),
                           max(-VEL_I_MAX_M_S2, min(VEL_I_MAX_M_S2, self._integ[1] + VEL_I_GAIN * vel_error[1] * dt)))
        want[2] = max(-lim.acc_z_m_s2, min(lim.acc_z_m_s2, want[2]))
        # The lean gives the demand ACC_DELAY_S later.
        self._demands.append((want[0], want[1], want[2]))
        acc = self._demands[0]
        while len(self._demands) > max(1, round(ACC_DELAY_S / DT_S)):
            acc = self._demands.popleft()
        push = drag((self.vel[0], self.vel[1]), self.wind)
        vel = [self.vel[0] + (acc[0] + push[0]) * dt, self.vel[1] + (acc[1] + push[1]) * dt,
               self.vel[2] + acc[2] * dt]
        speed = math.hypot(vel[0], vel[1])
        if speed > lim.speed_xy_m_s:
            vel[0], vel[1] = vel[0] * lim.speed_xy_m_s / speed, vel[1] * lim.speed_xy_m_s / speed
        vel[2] = max(-lim.speed_dn_m_s, min(lim.speed_up_m_s, vel[2]))
        self.acc = acc
        self.vel = (vel[0], vel[1], vel[2])
        self.pos = (self.pos[0] + vel[0] * dt, self.pos[1] + vel[1] * dt,
                    max(self.ground_m, self.pos[2] + vel[2] * dt))


def drag(vel_m_s: tuple[float, float], wind_m_s: Vec) -> tuple[float, float]:
    """The air's horizontal acceleration on a copter flying at ``vel_m_s`` (ground) in ``wind_m_s``."""
    air = (vel_m_s[0] - wind_m_s[0], vel_m_s[1] - wind_m_s[1])
    speed = math.hypot(*air)
    return -DRAG_PER_M * speed * air[0], -DRAG_PER_M * speed * air[1]


def stop_target(target: _Target, lim: Limits) -> _Target:
    """ArduCopter's guided timeout: the target's velocity and acceleration are zeroed where it has run to; the
    copter brakes past it and comes back (SITL at 5 m/s: below 0.3 m/s 5.1 s after the last target, 21.7 m on,
    then holding 15.0 m on: three seconds of run-on)."""
    when = target.t_s + lim.guided_timeout_s
    pos, _ = target.at(when)
    return _Target(pos, (0.0, 0.0, 0.0), (0.0, 0.0, 0.0), when)


def sqrt_gain(distance_m: float, acc_m_s2: float) -> float:
    """The position loop's gain at ``distance_m`` off: POS_GAIN close in, then ArduCopter's sqrt controller (the
    correction speed a copter can still stop from at ``acc_m_s2``), so a far target is approached without
    overshoot."""
    linear_m = acc_m_s2 / (POS_GAIN * POS_GAIN)
    if distance_m <= linear_m:
        return POS_GAIN
    return math.sqrt(2.0 * acc_m_s2 * (distance_m - linear_m / 2.0)) / distance_m
