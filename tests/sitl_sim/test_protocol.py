"""The protocol layer without sockets: telemetry semantics, parameters, commands, modes, events."""

from __future__ import annotations

import math
from typing import Any

from planner.missionfile.model import DroneSpec, Event
from planner.world.grid import empty_world
from planner.world.types import Cell
from planner.world.wind import WindEpoch, WindSchedule, uniform_field
from sitl_sim.mav import AUTO, GUIDED, LAND, LOITER, RTL, mavlink
from sitl_sim.params import vehicle_params
from tests.sitl_sim.flying import NOW, launch, load_route, make_sim, run_steps
from tests.sitl_sim.helpers import make_mission

SIZE = (8, 8, 4)
PARSER = mavlink.MAVLink(None, srcSystem=255, srcComponent=190)


def sent(link: Any) -> list[Any]:
    """Everything the link has packed since the last call, decoded."""
    out = []
    for data in link.take_output():
        out.extend(PARSER.parse_buffer(data) or [])
    return out


def of(msgs: list[Any], kind: str) -> list[Any]:
    return [m for m in msgs if m.get_type() == kind]


def connected_sim(tmp_path, drones=None, world=None, events=()):
    mission = make_mission(drones or [DroneSpec("a", Cell(1, 1, 1), Cell(4, 1, 1))], world, events)
    sim = make_sim(mission, tmp_path)
    for link in sim.links:
        link.has_client = True
    return sim


def test_position_battery_and_velocity_semantics(tmp_path):
    sim = connected_sim(tmp_path)
    link, v = sim.links[0], sim.vehicles[0]
    frame = sim.truth.world.frame
    ground = link.telemetry.build("GLOBAL_POSITION_INT", NOW)
    lat, lon, _ = frame.cell_to_geo(Cell(1, 1, 1))
    assert (ground.lat, ground.lon) == (round(lat * 1e7), round(lon * 1e7))
    assert ground.relative_alt == 0 and ground.alt == round(frame.origin_alt_m * 1000)
    load_route(sim, 0, [Cell(2, 1, 1), Cell(3, 2, 1), Cell(4, 2, 1)])
    launch(sim, 0)
    run_steps(sim, 2)
    pos = link.telemetry.build("GLOBAL_POSITION_INT", NOW)
    lat, lon, alt = frame.cell_to_geo(Cell(3, 2, 1))
    assert (pos.lat, pos.lon, pos.alt) == (round(lat * 1e7), round(lon * 1e7), round(alt * 1000))
    assert pos.relative_alt == round((alt - frame.origin_alt_m) * 1000)
    step_s = sim.step_s
    assert (pos.vx, pos.vy, pos.vz) == (
        round(frame.cell_m / step_s * 100),
        round(frame.cell_m / step_s * 100),
        0,
    )
    ned = link.telemetry.build("LOCAL_POSITION_NED", NOW)
    assert math.isclose(ned.x, 1 * frame.cell_m) and math.isclose(ned.y, 2 * frame.cell_m)
    assert math.isclose(ned.z, -(1.5 * frame.cell_up_m))
    batt = link.telemetry.build("BATTERY_STATUS", NOW)
    assert v.fuel == 18.0
    assert batt.current_consumed == 200 and batt.battery_remaining == 90 and batt.energy_consumed == -1
    assert batt.voltages[0] == 12600
    assert link.telemetry.build("SYS_STATUS", NOW).battery_remaining == 90
    ext = link.telemetry.build("EXTENDED_SYS_STATE", NOW)
    assert ext.landed_state == mavlink.MAV_LANDED_STATE_IN_AIR
    hb = link.telemetry.build("HEARTBEAT", NOW)
    assert hb.custom_mode == AUTO and hb.base_mode & mavlink.MAV_MODE_FLAG_SAFETY_ARMED
    assert hb.type == mavlink.MAV_TYPE_QUADROTOR and hb.autopilot == mavlink.MAV_AUTOPILOT_ARDUPILOTMEGA


def test_wind_message_is_the_true_wind_blowing_from(tmp_path):
    wind = WindSchedule(SIZE, (WindEpoch(0, uniform_field(SIZE, (0, 1, 1))),))
    sim = connected_sim(tmp_path, world=empty_world(SIZE, wind=wind))
    sim.t0 = 0
    msg = sim.links[0].telemetry.build("WIND", NOW)
    frame = sim.truth.world.frame
    assert math.isclose(msg.direction, 180.0)  # blowing north: from the south
    assert math.isclose(msg.speed, frame.cell_m / sim.step_s)
    assert math.isclose(msg.speed_z, frame.cell_up_m / sim.step_s)  # positive up


def test_parameters_list_read_set_and_sim_t0():
    t0 = [-1.0]
    table = vehicle_params(3, 2000.0, 1.0, 20.0, lambda: t0[0], lambda v: t0.__setitem__(0, v))
    all_values = table.handle(mavlink.MAVLink_param_request_list_message(3, 1))
    names = [m.param_id for m in all_values]
    assert (
        "SYSID_THISMAV" in names
        and "SIM_T0" in names
        and all(m.param_count == len(names) for m in all_values)
    )
    read = table.handle(mavlink.MAVLink_param_request_read_message(3, 1, b"SYSID_THISMAV", -1))
    assert read[0].param_value == 3.0
    by_index = table.handle(mavlink.MAVLink_param_request_read_message(3, 1, b"", 0))
    assert by_index[0].param_id == names[0]
    ack = table.handle(
        mavlink.MAVLink_param_set_message(3, 1, b"SIM_T0", 42.0, mavlink.MAV_PARAM_TYPE_REAL32)
    )
    assert ack[0].param_value == 42.0 and t0[0] == 42.0
    ro = table.handle(mavlink.MAVLink_param_set_message(3, 1, b"SYSID_THISMAV", 9.0, 4))
    assert ro[0].param_value == 3.0
    assert table.handle(mavlink.MAVLink_param_set_message(3, 1, b"NO_SUCH", 1.0, 9)) == []


def test_sim_t0_param_sets_the_world_launch_step(tmp_path):
    sim = connected_sim(
        tmp_path,
        drones=[DroneSpec("a", Cell(1, 1, 1), Cell(4, 1, 1)), DroneSpec("b", Cell(1, 5, 1), Cell(4, 5, 1))],
    )
    sim.sim_step = 10
    sim.links[1].params.handle(mavlink.MAVLink_param_set_message(2, 1, b"SIM_T0", 12.0, 9))
    assert sim.t0 == 12 and sim.mission_step() == -2
    assert sim.links[0].params.get("SIM_T0") == 12.0  # world-wide, read back on any vehicle
    load_route(sim, 0, [Cell(2, 1, 1), Cell(3, 1, 1)])
    launch(sim, 0)
    assert sim.t0 == 12  # AUTO does not move an explicit T0


def test_commands_acks_and_modes(tmp_path):
    sim = connected_sim(tmp_path)
    link, v = sim.links[0], sim.vehicles[0]
    assert (
        link.run_command(mavlink.MAV_CMD_DO_SET_MODE, [1, AUTO, 0, 0, 0, 0, 0], NOW)
        == mavlink.MAV_RESULT_FAILED
    )  # no mission
    assert (
        link.run_command(mavlink.MAV_CMD_NAV_TAKEOFF, [0, 0, 0, 0, 0, 0, 10], NOW)
        == mavlink.MAV_RESULT_FAILED
    )  # not armed, not GUIDED
    assert (
        link.run_command(mavlink.MAV_CMD_DO_SET_MODE, [1, 99, 0, 0, 0, 0, 0], NOW)
        == mavlink.MAV_RESULT_FAILED
    )
    assert link.set_mode(LOITER)
    assert (
        link.run_command(mavlink.MAV_CMD_COMPONENT_ARM_DISARM, [1, 0, 0, 0, 0, 0, 0], NOW)
        == mavlink.MAV_RESULT_ACCEPTED
    )
    assert link.set_mode(GUIDED)
    alt_m = (1 + 0.5) * sim.truth.world.frame.cell_up_m
    assert (
        link.run_command(mavlink.MAV_CMD_NAV_TAKEOFF, [0, 0, 0, 0, 0, 0, alt_m], NOW)
        == mavlink.MAV_RESULT_ACCEPTED
    )
    assert v.airborne and v.cell == Cell(1, 1, 1)
    assert (
        link.run_command(mavlink.MAV_CMD_NAV_TAKEOFF, [0, 0, 0, 0, 0, 0, alt_m], NOW)
        == mavlink.MAV_RESULT_ACCEPTED
    )  # a repeat changes nothing
    assert (
        link.run_command(mavlink.MAV_CMD_COMPONENT_ARM_DISARM, [0, 0, 0, 0, 0, 0, 0], NOW)
        == mavlink.MAV_RESULT_FAILED
    )  # no disarm in flight
    assert (
        link.run_command(mavlink.MAV_CMD_DO_CHANGE_SPEED, [1, 5, -1, 0, 0, 0, 0], NOW)
        == mavlink.MAV_RESULT_ACCEPTED
        and v.speed_m_s == 5
    )
    assert link.run_command(42999, [0] * 7, NOW) == mavlink.MAV_RESULT_UNSUPPORTED
    sent(link)
    msg = mavlink.MAVLink_command_int_message(
        1,
        1,
        0,
        mavlink.MAV_CMD_REQUEST_MESSAGE,
        0,
        0,
        mavlink.MAVLINK_MSG_ID_BATTERY_STATUS,
        0,
        0,
        0,
        0,
        0,
        0,
    )
    msg._header = mavlink.MAVLink_header(msg.id, srcSystem=255, srcComponent=190)
    link.handle(msg, NOW)
    out = sent(link)
    assert [m.get_type() for m in out] == ["COMMAND_ACK", "BATTERY_STATUS"]  # the ACK first
    assert out[0].result == mavlink.MAV_RESULT_ACCEPTED and out[0].target_system == 255


def test_rtl_flies_home_and_lands(tmp_path):
    sim = connected_sim(tmp_path)
    load_route(sim, 0, [Cell(2, 1, 1), Cell(3, 1, 1), Cell(4, 1, 1), Cell(5, 1, 1)])
    launch(sim, 0)
    run_steps(sim, 2)
    assert sim.links[0].set_mode(RTL)
    trace = run_steps(sim, 4)
    assert trace[0][0] == Cell(2, 1, 1) and trace[1][0] == Cell(1, 1, 1) and trace[2][0] is None
    summary = sim.referee.summary(sim.summary_extra(False))
    assert summary["counts"]["landed_elsewhere"] == 1 and summary["vehicles"]["a"]["state"] == "landed"
    assert not sim.vehicles[0].armed  # disarmed 2 steps after touchdown


def test_land_mode_lands_where_it_is(tmp_path):
    sim = connected_sim(tmp_path)
    load_route(sim, 0, [Cell(2, 1, 1), Cell(3, 1, 1), Cell(4, 1, 1)])
    launch(sim, 0)
    run_steps(sim, 1)
    sim.links[0].run_command(mavlink.MAV_CMD_NAV_LAND, [0] * 7, NOW)
    assert sim.vehicles[0].mode == LAND
    trace = run_steps(sim, 1)
    assert trace[0][0] is None and sim.vehicles[0].cell == Cell(2, 1, 1)


def test_takeoff_reports_items_and_current(tmp_path):
    sim = connected_sim(tmp_path)
    load_route(sim, 0, [Cell(2, 1, 1), Cell(3, 1, 1)])
    sent(sim.links[0])
    launch(sim, 0)
    out = sent(sim.links[0])
    assert [m.seq for m in of(out, "MISSION_ITEM_REACHED")] == [1]
    assert of(out, "MISSION_CURRENT")[-1].seq == 2
    run_steps(sim, 2)
    out = sent(sim.links[0])
    assert [m.seq for m in of(out, "MISSION_ITEM_REACHED")] == [2, 3, 4]
    assert "Reached command #4" in [m.text for m in of(out, "STATUSTEXT")]


def test_reupload_in_flight_and_set_current(tmp_path):
    sim = connected_sim(tmp_path)
    load_route(sim, 0, [Cell(2, 1, 1), Cell(3, 1, 1), Cell(4, 1, 1)])
    launch(sim, 0)
    run_steps(sim, 1)
    load_route(sim, 0, [Cell(2, 1, 1), Cell(2, 2, 1), Cell(2, 3, 1)])  # a replan, same start
    assert (
        sim.links[0].run_command(mavlink.MAV_CMD_DO_SET_MISSION_CURRENT, [3, 0, 0, 0, 0, 0, 0], NOW)
        == mavlink.MAV_RESULT_ACCEPTED
    )
    trace = run_steps(sim, 2)
    assert [t[0] for t in trace] == [Cell(2, 2, 1), None]  # (2,3,1) is the new goal: landed there
    assert sim.vehicles[0].cell == Cell(2, 3, 1) and sim.arrived == set()  # not the referee's goal


def test_announced_event_is_told_on_every_link_at_its_known_step(tmp_path):
    storm = Event("storm", 3, announced=True, notice_steps=2, cells=frozenset({Cell(6, 6, 2)}), to_step=5)
    quiet = Event("obstacle", 2, announced=False, cells=frozenset({Cell(6, 6, 3)}))
    sim = connected_sim(
        tmp_path,
        drones=[DroneSpec("a", Cell(1, 1, 1), Cell(4, 1, 1)), DroneSpec("b", Cell(1, 5, 1), Cell(4, 5, 1))],
        events=(storm, quiet),
    )
    sim.t0 = 0
    for link in sim.links:
        sent(link)
    texts = []
    for _ in range(3):
        sim.tick(NOW)
        texts.append([[m.text for m in of(sent(link), "STATUSTEXT")] for link in sim.links])
    assert texts[0] == [["Event: storm step 3-5 1 cells"]] * 2  # known at step 1
    assert texts[1] == [[], []]  # the unannounced obstacle is not told
    assert sim.truth.world.is_closed(Cell(6, 6, 3), 2)


def test_guided_position_target_flies_cell_by_cell(tmp_path):
    sim = connected_sim(tmp_path)
    link, v = sim.links[0], sim.vehicles[0]
    frame = sim.truth.world.frame
    assert link.set_mode(GUIDED)
    link.run_command(mavlink.MAV_CMD_COMPONENT_ARM_DISARM, [1, 0, 0, 0, 0, 0, 0], NOW)
    link.run_command(mavlink.MAV_CMD_NAV_TAKEOFF, [0, 0, 0, 0, 0, 0, 1.5 * frame.cell_up_m], NOW)
    lat, lon, alt = frame.cell_to_geo(Cell(4, 3, 1))
    msg = mavlink.MAVLink_set_position_target_global_int_message(
        0,
        1,
        1,
        mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT,
        0b110111111000,
        round(lat * 1e7),
        round(lon * 1e7),
        alt - frame.origin_alt_m,
        0,
        0,
        0,
        0,
        0,
        0,
        0,
        0,
    )
    msg._header = mavlink.MAVLink_header(msg.id, srcSystem=255, srcComponent=190)
    link.handle(msg, NOW)
    trace = run_steps(sim, 4)
    assert [t[0] for t in trace] == [Cell(2, 2, 1), Cell(3, 3, 1), Cell(4, 3, 1), Cell(4, 3, 1)]
    assert v.fuel == 20.0 - 3 - 1  # three moves, then a hover


def test_traffic_is_broadcast_as_adsb_once_per_step(tmp_path):
    from planner.missionfile.model import Traffic

    plane = Traffic("N42", 0xA1B2C3, Cell(0, 6, 2), (1, 0, 1), from_step=1, to_step=3)
    sim = connected_sim(
        tmp_path,
        drones=[DroneSpec("a", Cell(1, 1, 1), Cell(4, 1, 1)), DroneSpec("b", Cell(1, 5, 1), Cell(4, 5, 1))],
        events=(Event("traffic", 1, traffic=plane),),
    )
    sim.t0 = 0
    for link in sim.links:
        sent(link)
    per_step = []
    for _ in range(4):
        sim.tick(NOW)
        per_step.append([of(sent(link), "ADSB_VEHICLE") for link in sim.links])
    # in the airspace at steps 1 and 2 (to_step 3 is excluded); every link gets one report per step
    assert [len(step[0]) for step in per_step] == [1, 1, 0, 0] == [len(step[1]) for step in per_step]
    msg = per_step[0][1][0]
    frame = sim.truth.world.frame
    lat, lon, alt = frame.cell_to_geo(Cell(0, 6, 2))
    assert msg.ICAO_address == 0xA1B2C3 and msg.callsign == "N42"
    assert (msg.lat, msg.lon, msg.altitude) == (round(lat * 1e7), round(lon * 1e7), round(alt * 1000))
    assert msg.heading == 9000 and msg.hor_velocity == round(frame.cell_m / sim.step_s * 100)
    assert msg.ver_velocity == round(frame.cell_up_m / sim.step_s * 100)
    assert msg.flags & mavlink.ADSB_FLAGS_VALID_COORDS and msg.flags & mavlink.ADSB_FLAGS_VALID_CALLSIGN


def test_auto_after_a_loiter_pause_resumes_the_active_item(tmp_path):
    """As ArduCopter with MIS_RESTART=0: re-entering AUTO continues the mission, it does not restart it."""
    sim = connected_sim(tmp_path)
    load_route(sim, 0, [Cell(2, 1, 1), Cell(3, 1, 1), Cell(4, 1, 1), Cell(5, 1, 1)])
    launch(sim, 0)
    run_steps(sim, 2)
    assert sim.links[0].set_mode(LOITER)
    held = run_steps(sim, 2)
    assert held[0][0] == held[1][0] == Cell(3, 1, 1)
    assert sim.links[0].set_mode(AUTO)
    trace = run_steps(sim, 2)
    assert trace[0][0] == Cell(4, 1, 1) and trace[1][0] is None  # the last waypoint, then it lands there
    assert sim.vehicles[0].cell == Cell(5, 1, 1)


def gcs_heartbeat() -> Any:
    msg = mavlink.MAVLink_heartbeat_message(mavlink.MAV_TYPE_GCS, mavlink.MAV_AUTOPILOT_INVALID, 0, 0, 0, 3)
    msg._header = mavlink.MAVLink_header(msg.id, srcSystem=255, srcComponent=190)
    return msg


def test_gcs_failsafe_lands_a_copter_that_hears_no_station(tmp_path):
    """As ArduCopter 4.5.6 SITL with FS_GCS_ENABLE 5: FS_GCS_TIMEOUT vehicle seconds after the last GCS HEARTBEAT it
    switches to LAND and says "GCS Failsafe"; with the default FS_GCS_ENABLE 0 it hovers on (docs/links.md)."""
    for enable, timeout_s in ((5, 4.0), (0, 4.0)):
        sim = connected_sim(tmp_path)
        link, v = sim.links[0], sim.vehicles[0]
        frame = sim.truth.world.frame
        for name, value in (("FS_GCS_ENABLE", enable), ("FS_GCS_TIMEOUT", timeout_s)):
            set_msg = mavlink.MAVLink_param_set_message(1, 1, name.encode(), value, mavlink.MAV_PARAM_TYPE_REAL32)
            link.params.handle(set_msg)
        assert link.params.get("FS_GCS_ENABLE") == enable
        assert link.set_mode(GUIDED)
        link.run_command(mavlink.MAV_CMD_COMPONENT_ARM_DISARM, [1, 0, 0, 0, 0, 0, 0], NOW)
        link.run_command(mavlink.MAV_CMD_NAV_TAKEOFF, [0, 0, 0, 0, 0, 0, 1.5 * frame.cell_up_m], NOW)
        heard_s = sim.time_boot_ms(NOW) / 1000.0
        link.handle(gcs_heartbeat(), NOW)
        sent(link)
        modes = []
        for _ in range(8):
            sim.tick(NOW)
            modes.append((sim.time_boot_ms(NOW) / 1000.0 - heard_s, v.mode))
        texts = [m.text for m in of(sent(link), "STATUSTEXT")]
        if enable:
            first_land = next(t for t, mode in modes if mode == LAND)
            assert timeout_s < first_land <= timeout_s + sim.step_s
            assert "GCS Failsafe" in texts
        else:
            assert {mode for _, mode in modes} == {GUIDED} and "GCS Failsafe" not in texts
