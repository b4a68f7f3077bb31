"""VehicleTelemetry from hand-built messages: fields, units, readiness rules, fuel and wind conversions."""

from __future__ import annotations

import math
from typing import Any

import pytest
from pymavlink.dialects.v20 import ardupilotmega as M

from groundctl.telemetry import EKF_READY_FLAGS, PREARM_CHECK_BIT, VehicleTelemetry, parse_obstacle_text
from planner.world.types import Cell

mav = M.MAVLink(None, srcSystem=1, srcComponent=1)


def decoded(msg: Any) -> Any:
    """Pack and parse, so the test sees what a link delivers (field types, trimmed strings)."""
    return M.MAVLink(None).parse_buffer(bytes(msg.pack(mav)))[0]


def feed(tel: VehicleTelemetry, *msgs: Any) -> None:
    for msg in msgs:
        tel.update(decoded(msg))


def ready_messages(ekf: int = EKF_READY_FLAGS, health: int = PREARM_CHECK_BIT, fix: int = 3,
                   home: bool = True) -> list[Any]:
    msgs = [mav.sys_status_encode(0, 0, health, 0, 12600, -1, 80, 0, 0, 0, 0, 0, 0),
            mav.ekf_status_report_encode(ekf, 0, 0, 0, 0, 0),
            mav.gps_raw_int_encode(0, fix, 470000000, 80000000, 400000, 0, 0, 0, 0, 10)]
    if home:
        msgs.append(mav.home_position_encode(470000000, 80000000, 400000, 0, 0, 0, [1, 0, 0, 0], 0, 0, 0))
    return msgs


def test_heartbeat_position_battery_mission_fields() -> None:
    tel = VehicleTelemetry(clock=lambda: 5.0)
    feed(tel,
         mav.heartbeat_encode(M.MAV_TYPE_QUADROTOR, M.MAV_AUTOPILOT_ARDUPILOTMEGA,
                              M.MAV_MODE_FLAG_SAFETY_ARMED | M.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, 3,
                              M.MAV_STATE_ACTIVE),
         mav.global_position_int_encode(12000, 470001234, 80005678, 412500, 12500, 100, -50, 0, 9000),
         mav.local_position_ned_encode(12000, 15.0, 25.0, -12.5, 1.0, 0.0, 0.0),
         mav.battery_status_encode(0, 0, 0, 32767, [12600] + [65535] * 9, -1, 350, -1, 82),
         mav.mission_current_encode(4),
         mav.mission_item_reached_encode(3), mav.mission_item_reached_encode(3),
         mav.mission_item_reached_encode(4),
         mav.extended_sys_state_encode(0, M.MAV_LANDED_STATE_IN_AIR))
    assert tel.armed and tel.custom_mode == 3 and tel.system_status == M.MAV_STATE_ACTIVE
    assert (tel.lat_deg, tel.lon_deg) == (47.0001234, 8.0005678)
    assert tel.alt_m == 412.5 and tel.relative_alt_m == 12.5 and tel.time_boot_ms == 12000
    assert tel.velocity_m_s == (1.0, -0.5, 0.0)
    assert tel.local_ned_m == (15.0, 25.0, -12.5)
    assert tel.current_consumed_mah == 350 and tel.battery_remaining_pct == 82
    assert tel.fuel(20.0) == pytest.approx(16.5)
    assert tel.mission_seq == 4 and tel.reached == [3, 4]
    assert tel.airborne and tel.last_update_s == 5.0
    assert tel.counts["MISSION_ITEM_REACHED"] == 3


def test_gcs_heartbeats_do_not_overwrite_the_vehicle_state() -> None:
    tel = VehicleTelemetry()
    feed(tel, mav.heartbeat_encode(M.MAV_TYPE_QUADROTOR, M.MAV_AUTOPILOT_ARDUPILOTMEGA, 0, 4, 3),
         mav.heartbeat_encode(M.MAV_TYPE_GCS, M.MAV_AUTOPILOT_INVALID, 0, 0, 4))
    assert tel.custom_mode == 4 and tel.vehicle_type == M.MAV_TYPE_QUADROTOR and tel.heartbeats == 1


def test_ready_to_arm_needs_all_four_conditions() -> None:
    tel = VehicleTelemetry()
    assert not tel.ready_to_arm and len(tel.not_ready_reasons()) == 4
    feed(tel, *ready_messages())
    assert tel.ready_to_arm and tel.not_ready_reasons() == []


@pytest.mark.parametrize(("kwargs", "fragment"), [
    ({"ekf": EKF_READY_FLAGS & ~M.EKF_PRED_POS_HORIZ_ABS}, "EKF flags"),
    ({"health": 0}, "pre-arm"),
    ({"fix": 2}, "GPS fix type 2"),
    ({"home": False}, "HOME_POSITION"),
])
def test_each_missing_condition_blocks_arming(kwargs: dict[str, Any], fragment: str) -> None:
    tel = VehicleTelemetry()
    feed(tel, *ready_messages(**kwargs))
    assert not tel.ready_to_arm
    reasons = tel.not_ready_reasons()
    assert len(reasons) == 1 and fragment in reasons[0]


@pytest.mark.parametrize(("direction_deg", "speed", "speed_z", "cells"), [
    (270.0, 10.0, 0.0, (1, 0, 0)),    # from the west: blows east, one 10 m cell per 1 s step
    (0.0, 10.0, 0.0, (0, -1, 0)),     # from the north: blows south
    (225.0, 14.142, 5.0, (1, 1, 1)),  # from the south-west, and up one 5 m layer
    (90.0, 2.0, 0.0, (0, 0, 0)),      # a breeze below half a cell per step
])
def test_wind_report_to_cells(direction_deg: float, speed: float, speed_z: float,
                              cells: tuple[int, int, int]) -> None:
    tel = VehicleTelemetry()
    feed(tel, mav.wind_encode(direction_deg, speed, speed_z))
    assert tel.wind_cells(10.0, 5.0, 1.0) == cells
    east, north, _ = tel.wind_velocity_m_s  # type: ignore[misc]
    assert math.hypot(east, north) == pytest.approx(speed, rel=1e-4)


def test_statustext_obstacles_and_adsb() -> None:
    tel = VehicleTelemetry(max_statustexts=2)
    feed(tel, mav.statustext_encode(M.MAV_SEVERITY_INFO, b"Reached command #2"),
         mav.statustext_encode(M.MAV_SEVERITY_WARNING, b"Obstacle at 4,5,1: holding"),
         mav.statustext_encode(M.MAV_SEVERITY_DEBUG, b"chatter"),
         mav.adsb_vehicle_encode(0xABCDEF, 470000000, 80000000, M.ADSB_ALTITUDE_TYPE_GEOMETRIC, 430000, 9000,
                                 1000, -100, b"TFC1", M.ADSB_EMITTER_TYPE_LIGHT, 1, 0x1F, 0))
    assert [s.text for s in tel.statustexts] == ["Obstacle at 4,5,1: holding", "chatter"]
    assert tel.obstacles == [Cell(4, 5, 1)]
    report = tel.adsb[0xABCDEF]
    assert report.callsign == "TFC1" and report.alt_m == 430.0 and report.heading_deg == 90.0
    assert (report.hor_velocity_m_s, report.ver_velocity_m_s) == (10.0, -1.0)


def test_parse_obstacle_text() -> None:
    assert parse_obstacle_text("Obstacle at 0,12,3: holding") == Cell(0, 12, 3)
    assert parse_obstacle_text("Obstacle ahead") is None


def test_unknown_battery_leaves_fuel_unknown() -> None:
    tel = VehicleTelemetry()
    feed(tel, mav.battery_status_encode(0, 0, 0, 32767, [65535] * 10, -1, -1, -1, -1))
    assert tel.fuel(20.0) is None and tel.battery_remaining_pct is None
