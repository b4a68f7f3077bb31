"""The emulator over real loopback UDP with pymavlink clients: missions under loss, arming, wind, the
referee, kills and signing."""

from __future__ import annotations

import json
import time

import pytest

from planner.missionfile.model import DroneSpec, Event
from planner.world.types import Cell
from planner.world.wind import WindEpoch, uniform_field
from sitl_sim.mav import AUTO, GUIDED, mavlink
from sitl_sim.referee import read_summary
from tests.sitl_sim.helpers import (
    Client,
    download_mission,
    fly,
    make_mission,
    route_items,
    running_emulator,
    upload_mission,
    wait_for,
    wait_ready,
)

pytestmark = pytest.mark.sitl
SIZE = (8, 8, 4)
ARM = mavlink.MAV_CMD_COMPONENT_ARM_DISARM


def summary_of(run):
    return read_summary(run.summary_path) if run.summary_path.exists() else {"counts": {}, "vehicles": {}}


def test_mission_round_trip_under_20_percent_loss(tmp_path):
    mission = make_mission([DroneSpec("a", Cell(1, 1, 1), Cell(6, 6, 2))])
    with running_emulator(mission, tmp_path, loss=0.2, seed=7) as run:
        client = Client(run.base_port)
        client.heartbeat()
        cells = [Cell(1 + k, 1 + k, 1 + k // 4) for k in range(1, 6)] + [Cell(6, 6, 2), Cell(6, 6, 2)]
        items = route_items(1, mission.world.frame, Cell(1, 1, 1), cells, Cell(6, 6, 2), waits={7})
        assert upload_mission(client, 1, items) == mavlink.MAV_MISSION_ACCEPTED
        back = download_mission(client, 1)
        assert back is not None and len(back) == len(items)
        for sent, got in zip(items[1:], back[1:], strict=True):
            assert (got.command, got.x, got.y, got.param1) == (sent.command, sent.x, sent.y, sent.param1)
            assert abs(got.z - sent.z) < 1e-3
            assert got.frame == mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT  # stored as ArduPilot does
        assert back[0].frame == mavlink.MAV_FRAME_GLOBAL  # item 0 is home
        assert run.server.faults.dropped_in > 0 and run.server.faults.dropped_out > 0
        client.close()


def test_arming_refused_before_ready_accepted_after(tmp_path):
    mission = make_mission([DroneSpec("a", Cell(1, 1, 1), Cell(3, 1, 1))])
    with running_emulator(mission, tmp_path, boot_s=1.5) as run:
        client = Client(run.base_port)
        client.heartbeat()
        assert client.recv("HEARTBEAT", 2.0) is not None
        assert client.set_mode(1, GUIDED).result == mavlink.MAV_RESULT_ACCEPTED
        ack = client.command(1, ARM, 1)
        assert ack is not None and ack.result == mavlink.MAV_RESULT_FAILED
        text = client.recv("STATUSTEXT", 1.0, cond=lambda m: m.text.startswith("PreArm"))
        assert text is not None
        for msg_id in (
            mavlink.MAVLINK_MSG_ID_GPS_RAW_INT,
            mavlink.MAVLINK_MSG_ID_EKF_STATUS_REPORT,
            mavlink.MAVLINK_MSG_ID_SYS_STATUS,
        ):
            client.command(1, mavlink.MAV_CMD_REQUEST_MESSAGE, msg_id)
        assert client.recv("GPS_RAW_INT", 1.0).fix_type < 3
        ekf = client.recv("EKF_STATUS_REPORT", 1.0)
        assert not ekf.flags & mavlink.EKF_POS_HORIZ_ABS
        sys_status = client.recv("SYS_STATUS", 1.0)
        assert not sys_status.onboard_control_sensors_health & mavlink.MAV_SYS_STATUS_PREARM_CHECK
        home = client.command(1, mavlink.MAV_CMD_GET_HOME_POSITION)
        assert home.result == mavlink.MAV_RESULT_TEMPORARILY_REJECTED
        assert wait_ready(client, 1)
        assert client.recv("HOME_POSITION", 2.0) is not None
        client.command(1, mavlink.MAV_CMD_REQUEST_MESSAGE, mavlink.MAVLINK_MSG_ID_GPS_RAW_INT)
        assert client.recv("GPS_RAW_INT", 1.0).fix_type >= 3
        assert client.command(1, ARM, 1).result == mavlink.MAV_RESULT_ACCEPTED
        assert client.command(1, ARM, 1).result == mavlink.MAV_RESULT_ACCEPTED  # repeated: harmless
        client.command(1, mavlink.MAV_CMD_REQUEST_MESSAGE, mavlink.MAVLINK_MSG_ID_HEARTBEAT)
        hb = client.recv("HEARTBEAT", 2.0, cond=lambda m: m.base_mode & mavlink.MAV_MODE_FLAG_SAFETY_ARMED)
        assert hb is not None and hb.system_status == mavlink.MAV_STATE_ACTIVE
        # not taking off: ArduCopter's 10 s auto-disarm, in sim time (0.5 wall s at 20 steps/s)
        assert (
            client.recv("HEARTBEAT", 3.0, cond=lambda m: not m.base_mode & mavlink.MAV_MODE_FLAG_SAFETY_ARMED)
            is not None
        )
        assert client.command(1, 31000, 0).result == mavlink.MAV_RESULT_UNSUPPORTED
        client.close()


def test_wind_change_pushes_the_vehicle_off_its_route(tmp_path):
    headwind = Event("wind", 1, announced=False, wind=WindEpoch(1, uniform_field(SIZE, (-1, 0, 0))))
    mission = make_mission([DroneSpec("a", Cell(1, 1, 1), Cell(4, 1, 1))], events=(headwind,))
    with running_emulator(mission, tmp_path) as run:
        client = Client(run.base_port)
        client.heartbeat()
        route = [Cell(2, 1, 1), Cell(3, 1, 1), Cell(4, 1, 1)]
        fly(client, 1, route_items(1, mission.world.frame, Cell(1, 1, 1), route, Cell(4, 1, 1)))
        client.command(1, mavlink.MAV_CMD_SET_MESSAGE_INTERVAL, mavlink.MAVLINK_MSG_ID_WIND, 100_000)
        assert wait_for(lambda: (run.sim.mission_step() or 0) >= 4, 3.0)
        summary = summary_of(run)
        assert summary["vehicles"]["a"]["cell"] == [2, 1, 1]  # planned: landed at (4,1,1) by step 3
        assert summary["counts"]["arrivals"] == 0
        client.drain()
        wind = client.recv("WIND", 2.0)
        assert wind is not None, "no WIND"
        assert abs(wind.direction - 90.0) < 1e-3, (
            wind.to_dict(),
            run.sim.world_step(),
            run.sim.vehicles[0],
        )  # from the east
        assert abs(wind.speed - 10.0) < 1e-3  # one 10 m cell per 1 s step
        client.close()


def test_staged_collision_is_counted_by_the_referee(tmp_path):
    mission = make_mission(
        [DroneSpec("a", Cell(1, 1, 1), Cell(5, 1, 1)), DroneSpec("b", Cell(5, 1, 1), Cell(1, 1, 1))]
    )
    with running_emulator(mission, tmp_path) as run:
        a, b = Client(run.base_port), Client(run.base_port + 1)
        a.heartbeat()
        b.heartbeat()
        frame = mission.world.frame
        items_a = route_items(
            1, frame, Cell(1, 1, 1), [Cell(2, 1, 1), Cell(3, 1, 1), Cell(4, 1, 1)], Cell(4, 1, 1)
        )
        items_b = route_items(
            2, frame, Cell(5, 1, 1), [Cell(4, 1, 1), Cell(3, 1, 1), Cell(2, 1, 1)], Cell(2, 1, 1)
        )
        assert upload_mission(a, 1, items_a) == 0 and upload_mission(b, 2, items_b) == 0
        # start both at one known step: T0 in the future, so packet timing cannot shift one of them
        assert wait_ready(a, 1) and wait_ready(b, 2)
        for c, sysid in ((a, 1), (b, 2)):
            assert c.set_mode(sysid, GUIDED).result == 0 and c.command(sysid, ARM, 1).result == 0
        t0 = run.sim.sim_step + 4
        a.send(mavlink.MAVLink_param_set_message(1, 1, b"SIM_T0", float(t0), mavlink.MAV_PARAM_TYPE_REAL32))
        assert a.recv("PARAM_VALUE", 1.0, cond=lambda m: m.param_id == "SIM_T0").param_value == t0
        assert a.set_mode(1, AUTO).result == 0 and b.set_mode(2, AUTO).result == 0
        assert run.sim.t0 == t0
        assert wait_for(lambda: summary_of(run)["counts"].get("vertex_collisions", 0) >= 1, 3.0)
        summary = summary_of(run)
        collision = [i for i in summary["incidents"] if i["kind"] == "vertex_collision"]
        assert collision[0]["step"] == 2 and collision[0]["vehicles"] == ["a", "b"]
        assert collision[0]["cell"] == [3, 1, 1]
        a.close()
        b.close()


def test_killed_vehicle_stops_answering_but_keeps_flying(tmp_path):
    mission = make_mission([DroneSpec("a", Cell(1, 1, 1), Cell(6, 1, 1))])
    with running_emulator(mission, tmp_path, kills={"a": 2}) as run:
        client = Client(run.base_port)
        client.heartbeat()
        route = [Cell(x, 1, 1) for x in range(2, 7)]
        fly(client, 1, route_items(1, mission.world.frame, Cell(1, 1, 1), route, Cell(6, 1, 1)))
        assert wait_for(lambda: summary_of(run)["counts"].get("arrivals", 0) == 1, 3.0)
        client.drain()
        client.heartbeat()
        assert client.recv("HEARTBEAT", 1.5) is None
        client.close()


def test_signing_rejects_unsigned_and_wrongly_signed_commands(tmp_path):
    key = bytes(range(32))
    mission = make_mission([DroneSpec("a", Cell(1, 1, 1), Cell(3, 1, 1))])
    with running_emulator(mission, tmp_path, signing_key=key) as run:
        unsigned = Client(run.base_port)
        unsigned.heartbeat()
        # An unsigned sender is not a client: the vehicle does not learn its address, so it hears nothing.
        assert unsigned.recv("HEARTBEAT", 1.5) is None
        assert unsigned.command(1, mavlink.MAV_CMD_DO_SET_MODE, 1, GUIDED, timeout=0.3, retries=2) is None
        unsigned.close()
        wrong = Client(run.base_port, signing_key=bytes(32))
        assert wrong.command(1, mavlink.MAV_CMD_DO_SET_MODE, 1, GUIDED, timeout=0.3, retries=2) is None
        wrong.close()
        good = Client(run.base_port, signing_key=key)
        ack = good.command(1, mavlink.MAV_CMD_DO_SET_MODE, 1, GUIDED)
        assert ack is not None and ack.result == mavlink.MAV_RESULT_ACCEPTED
        assert ack.get_signed()  # signed with the right key, checked by the client
        assert run.sim.vehicles[0].mode == GUIDED
        assert wait_for(lambda: summary_of(run)["counts"].get("rejected_messages", 0) >= 5, 2.0)
        assert summary_of(run)["rejected_by_vehicle"]["a"] >= 5
        good.close()


def test_summary_is_valid_json_while_running(tmp_path):
    mission = make_mission([DroneSpec("a", Cell(1, 1, 1), Cell(3, 1, 1))])
    with running_emulator(mission, tmp_path) as run:
        client = Client(run.base_port)
        client.heartbeat()
        fly(
            client,
            1,
            route_items(1, mission.world.frame, Cell(1, 1, 1), [Cell(2, 1, 1), Cell(3, 1, 1)], Cell(3, 1, 1)),
        )
        deadline = time.monotonic() + 2.0
        while time.monotonic() < deadline:
            if run.summary_path.exists():
                json.loads(run.summary_path.read_text())  # never half-written
        assert summary_of(run)["counts"]["arrivals"] == 1
        client.close()


def types_for(client: Client, seconds: float) -> list[str]:
    client.drain()
    deadline = time.monotonic() + seconds
    while time.monotonic() < deadline:
        client._pump()
    got = [m.get_type() for m in client.pending]
    client.pending.clear()
    return got


def test_only_heartbeat_until_streams_are_asked_for(tmp_path):
    mission = make_mission([DroneSpec("a", Cell(1, 1, 1), Cell(3, 1, 1))])
    with running_emulator(mission, tmp_path) as run, Client(run.base_port) as client:
        client.heartbeat()
        assert client.recv("HEARTBEAT", 2.0) is not None
        assert set(types_for(client, 1.2)) <= {"HEARTBEAT", "HOME_POSITION"}
        client.send(
            mavlink.MAVLink_request_data_stream_message(1, 1, mavlink.MAV_DATA_STREAM_POSITION, 10, 1)
        )
        got = types_for(client, 1.0)
        assert got.count("GLOBAL_POSITION_INT") >= 6 and "LOCAL_POSITION_NED" in got
        assert "ATTITUDE" not in got and "SYS_STATUS" not in got
        client.send(
            mavlink.MAVLink_request_data_stream_message(1, 1, mavlink.MAV_DATA_STREAM_POSITION, 10, 0)
        )
        ack = client.command(1, mavlink.MAV_CMD_SET_MESSAGE_INTERVAL, mavlink.MAVLINK_MSG_ID_ATTITUDE, 50_000)
        assert ack.result == mavlink.MAV_RESULT_ACCEPTED
        got = types_for(client, 1.0)
        assert "GLOBAL_POSITION_INT" not in got and got.count("ATTITUDE") >= 10
        unknown = client.command(1, mavlink.MAV_CMD_SET_MESSAGE_INTERVAL, 9999, 100_000)
        assert unknown.result == mavlink.MAV_RESULT_UNSUPPORTED


def test_stream_defaults_start_the_usual_streams(tmp_path):
    mission = make_mission([DroneSpec("a", Cell(1, 1, 1), Cell(3, 1, 1))])
    with running_emulator(mission, tmp_path, stream_defaults=True) as run, Client(run.base_port) as client:
        client.heartbeat()
        got = set(types_for(client, 1.0))
        assert {
            "SYS_STATUS",
            "GLOBAL_POSITION_INT",
            "BATTERY_STATUS",
            "WIND",
            "ATTITUDE",
            "VFR_HUD",
            "EXTENDED_SYS_STATE",
            "MISSION_CURRENT",
            "GPS_RAW_INT",
        } <= got


def test_latency_delays_both_ways(tmp_path):
    mission = make_mission([DroneSpec("a", Cell(1, 1, 1), Cell(3, 1, 1))])
    with running_emulator(mission, tmp_path, latency_ms=150) as run, Client(run.base_port) as client:
        client.heartbeat()
        assert client.recv("HEARTBEAT", 2.0) is not None
        client.drain()
        start = time.monotonic()
        ack = client.command(1, mavlink.MAV_CMD_DO_SET_MODE, 1, GUIDED, timeout=2.0, retries=1)
        rtt = time.monotonic() - start
        assert ack is not None and ack.result == mavlink.MAV_RESULT_ACCEPTED
        assert rtt >= 0.3  # 150 ms in, 150 ms out


def test_an_upload_before_the_vehicle_is_ready_gets_no_space(tmp_path):
    """As ArduCopter 4.5.6 SITL: MISSION_ACK NO_SPACE at once, no request, during boot; accepted once ready."""
    mission = make_mission([DroneSpec("a", Cell(1, 1, 1), Cell(4, 1, 1))])
    with running_emulator(mission, tmp_path, boot_s=3.0) as run, Client(run.base_port) as client:
        client.heartbeat()
        items = route_items(1, mission.world.frame, Cell(1, 1, 1), [Cell(2, 1, 1)], Cell(2, 1, 1))
        assert upload_mission(client, 1, items, timeout=1.0, retry_until_ready=False) == mavlink.MAV_MISSION_NO_SPACE
        assert upload_mission(client, 1, items, timeout=10.0) == mavlink.MAV_MISSION_ACCEPTED
