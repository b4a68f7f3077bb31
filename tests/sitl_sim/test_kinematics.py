"""ArduCopter-like continuous flight: take-off timing, target following within limits, landing."""

from __future__ import annotations

import math

import pytest

from sitl_sim.kinematics import LAND_SPEED_M_S, SPOOL_S, TAKEOFF_CLIMB_M_S, Kinematics, Limits


def steer_east(kin: Kinematics, speed_m_s: float, until_s: float, period_s: float = 0.25, offset_m: float = 0.0
               ) -> None:
    """Targets due east at ``speed_m_s`` through x = ``offset_m`` at t = 0, renewed every ``period_s`` as groundctl
    sends them."""
    t = kin.t_s
    while t < until_s - 1e-9:
        kin.set_target((offset_m + speed_m_s * t, 0.0, 10.0), (speed_m_s, 0.0, 0.0), (0.0, 0.0, 0.0), t)
        t = min(until_s, t + period_s)
        kin.advance(t)


def test_take_off_spools_up_then_climbs_at_the_measured_rate() -> None:
    kin = Kinematics((0.0, 0.0, 0.0), 0.0, Limits)
    kin.take_off(7.5, 0.0)
    kin.advance(SPOOL_S)
    assert kin.pos[2] == pytest.approx(0.0, abs=0.05)
    kin.advance(SPOOL_S + 2.0)
    assert kin.pos[2] == pytest.approx(2.0 * TAKEOFF_CLIMB_M_S, abs=0.05)
    kin.advance(20.0)
    assert kin.pos[2] == pytest.approx(7.5) and kin.phase == "hold"


def test_follows_a_moving_target_and_is_limited_by_wpnav() -> None:
    kin = Kinematics((0.0, 0.0, 10.0), 0.0, lambda: Limits(acc_xy_m_s2=2.5, jerk_xy_m_s3=20.0))
    kin.phase = "hold"
    steer_east(kin, 5.0, 1.0)
    assert kin.vel[0] <= 2.5 * 1.0 + 1e-6  # no faster than WPNAV_ACCEL allows
    steer_east(kin, 5.0, 20.0)
    assert kin.pos[0] == pytest.approx(100.0, abs=0.5) and kin.vel[0] == pytest.approx(5.0, abs=0.05)
    slow = Kinematics((0.0, 0.0, 10.0), 0.0, lambda: Limits(speed_xy_m_s=3.0))
    slow.phase = "hold"
    steer_east(slow, 5.0, 10.0)
    assert math.hypot(slow.vel[0], slow.vel[1]) <= 3.0 + 1e-9  # WPNAV_SPEED


def test_land_descends_at_land_speed_to_the_ground() -> None:
    kin = Kinematics((0.0, 0.0, 0.0), 0.0, Limits)  # on the ground at 0 m
    kin.pos, kin.phase = (0.0, 0.0, 5.0), "hold"
    kin.land(0.0)
    kin.advance(2.0)
    assert kin.pos[2] == pytest.approx(5.0 - 2.0 * LAND_SPEED_M_S)
    kin.advance(20.0)
    assert kin.on_ground and kin.pos[2] == pytest.approx(0.0, abs=1e-6)


def test_a_start_from_rest_lags_as_sitl_does_then_the_leg_is_held() -> None:
    """groundctl's blended start (3.5 m/s^2 for 2 s to 7 m/s, a diagonal at 10 m cells and 2 s steps): ArduCopter
    SITL is over a metre behind in the first second (the lean comes late) and holds the straight leg within 0.1 m
    once the velocity integrator holds the drag. The emulator lags by the drag and the delay (with neither it
    tracks within 0.3 m)."""
    kin = Kinematics((0.0, 0.0, 10.0), 0.0, lambda: Limits(acc_xy_m_s2=4.4, jerk_xy_m_s3=20.0))
    kin.phase = "hold"

    def scheduled(t: float) -> tuple[float, float, float]:
        return (1.75 * t * t, 3.5 * t, 3.5) if t < 2.0 else (7.0 + 7.0 * (t - 2.0), 7.0, 0.0)

    worst, t = 0.0, 0.0
    while t < 12.0 - 1e-9:
        pos, vel, acc = scheduled(t)
        kin.set_target((pos, 0.0, 10.0), (vel, 0.0, 0.0), (acc, 0.0, 0.0), t)
        for _ in range(5):
            t += 0.05
            kin.advance(t)
            worst = max(worst, scheduled(t)[0] - kin.pos[0])
    assert 0.5 < worst < 3.0
    assert abs(scheduled(t)[0] - kin.pos[0]) < 0.1


def test_wind_pushes_a_hovering_copter_until_the_integrator_holds_it() -> None:
    kin = Kinematics((0.0, 0.0, 10.0), 0.0, Limits)
    kin.phase = "hold"
    kin.hover(0.0)
    kin.wind = (0.0, 10.0, 0.0)  # a gust of 10 m/s blowing north
    worst = 0.0
    for k in range(1, 101):
        kin.advance(k * 0.1)
        worst = max(worst, kin.pos[1])
    assert worst > 0.5  # it drifts with the wind at first
    assert abs(kin.pos[1]) < 0.1  # and is back over its target once the integrator holds the push


def test_a_stale_guided_target_stops_after_the_guided_timeout() -> None:
    """SITL at 5 m/s, targets stopped: below 0.3 m/s 5.1 s after the last one, 21.7 m past it (docs/links.md)."""
    kin = Kinematics((0.0, 0.0, 10.0), 0.0, lambda: Limits(acc_xy_m_s2=2.5, jerk_xy_m_s3=5.0))
    kin.phase = "hold"
    steer_east(kin, 5.0, 20.0)
    last_x = 5.0 * (20.0 - 0.25)
    stopped_s, stopped_m = None, 0.0
    for k in range(1, 201):
        kin.advance(20.0 + k * 0.1)
        if stopped_s is None and k > 10 and math.hypot(kin.vel[0], kin.vel[1]) < 0.3:
            stopped_s, stopped_m = 0.25 + k * 0.1, kin.pos[0] - last_x
    assert stopped_s is not None and 4.0 < stopped_s < 7.5
    assert 17.0 < stopped_m < 24.0
    assert abs(kin.pos[0] - last_x - 15.0) < 0.5  # it holds where the target stopped: 3 s of run-on
