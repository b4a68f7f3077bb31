"""ArduCopter-like continuous flight: take-off timing, target following within limits, landing."""

from __future__ import annotations

import math

import pytest

from sitl_sim.kinematics import LAND_SPEED_M_S, SPOOL_S, TAKEOFF_CLIMB_M_S, Kinematics, Limits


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
    kin.set_target((0.0, 0.0, 10.0), (5.0, 0.0, 0.0), (0.0, 0.0, 0.0), 0.0)
    kin.advance(1.0)
    assert kin.vel[0] <= 2.5 * 1.0 + 1e-6  # no faster than WPNAV_ACCEL allows
    kin.advance(20.0)
    assert kin.pos[0] == pytest.approx(100.0, abs=0.5) and kin.vel[0] == pytest.approx(5.0, abs=0.05)
    slow = Kinematics((0.0, 0.0, 10.0), 0.0, lambda: Limits(speed_xy_m_s=3.0))
    slow.phase = "hold"
    slow.set_target((0.0, 0.0, 10.0), (5.0, 0.0, 0.0), (0.0, 0.0, 0.0), 0.0)
    slow.advance(10.0)
    assert math.hypot(slow.vel[0], slow.vel[1]) <= 3.0 + 1e-9  # WPNAV_SPEED


def test_land_descends_at_land_speed_to_the_ground() -> None:
    kin = Kinematics((0.0, 0.0, 0.0), 0.0, Limits)  # on the ground at 0 m
    kin.pos, kin.phase = (0.0, 0.0, 5.0), "hold"
    kin.land(0.0)
    kin.advance(2.0)
    assert kin.pos[2] == pytest.approx(5.0 - 2.0 * LAND_SPEED_M_S)
    kin.advance(20.0)
    assert kin.on_ground and kin.pos[2] == pytest.approx(0.0, abs=1e-6)
