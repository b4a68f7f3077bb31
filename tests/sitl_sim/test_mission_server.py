"""The vehicle side of the mission protocol, driven with injected time (no sockets)."""

from __future__ import annotations

from typing import Any

from sitl_sim.items import StoredItem
from sitl_sim.mav import mavlink
from sitl_sim.mission_server import MissionServer

GCS = (255, 190)
HOME = StoredItem(0, mavlink.MAV_FRAME_GLOBAL, mavlink.MAV_CMD_NAV_WAYPOINT, x=473977000, y=85456000, z=0.0)


class Recorder:
    def __init__(self) -> None:
        self.commits: list[tuple[int, list[StoredItem]]] = []
        self.current = 0

    def server(self) -> MissionServer:
        return MissionServer(
            home=lambda: HOME,
            on_commit=lambda t, items: self.commits.append((t, items)),
            on_set_current=self._set,
            current=lambda: self.current,
        )

    def _set(self, seq: int) -> None:
        self.current = seq


def msg(m: Any) -> Any:
    """Give a hand-built message the source ids a received one has."""
    m._header = mavlink.MAVLink_header(m.id, srcSystem=GCS[0], srcComponent=GCS[1])
    return m


def count(n: int, mission_type: int = 0) -> Any:
    return msg(mavlink.MAVLink_mission_count_message(1, 1, n, mission_type))


def item(
    seq: int,
    lat: int = 473978000,
    frame: int = mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT,
    mission_type: int = 0,
    command: int = mavlink.MAV_CMD_NAV_WAYPOINT,
) -> Any:
    return msg(
        mavlink.MAVLink_mission_item_int_message(
            1, 1, seq, frame, command, 0, 1, 0, 0, 0, 0, lat, 85457000, 7.5, mission_type
        )
    )


def only(replies: list[Any]) -> Any:
    assert len(replies) == 1
    return replies[0]


def test_upload_requests_each_item_then_acks():
    rec = Recorder()
    srv = rec.server()
    r = only(srv.handle(count(3), 0.0))
    assert r.get_type() == "MISSION_REQUEST_INT" and r.seq == 0 and r.target_system == 255
    assert only(srv.handle(item(0), 0.01)).seq == 1
    assert only(srv.handle(item(1), 0.02)).seq == 2
    ack = only(srv.handle(item(2), 0.03))
    assert ack.get_type() == "MISSION_ACK" and ack.type == mavlink.MAV_MISSION_ACCEPTED
    items = srv.items(0)
    assert len(items) == 3 and items[0] == HOME  # item 0 is home whatever was sent
    assert items[1].frame == mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT  # frame 6 reads back as 3 (ArduPilot)
    assert rec.commits[-1][0] == 0


def test_out_of_sequence_item_is_requested_again():
    srv = Recorder().server()
    srv.handle(count(3), 0.0)
    srv.handle(item(0), 0.0)
    r = only(srv.handle(item(2), 0.0))
    assert r.get_type() == "MISSION_REQUEST_INT" and r.seq == 1
    r = only(srv.handle(item(0), 0.0))  # a duplicate
    assert r.seq == 1


def test_timeouts_re_request_then_cancel_and_keep_the_old_mission():
    rec = Recorder()
    srv = rec.server()
    srv.handle(count(2), 0.0)
    srv.handle(item(0), 0.0)
    srv.handle(item(1, lat=473979000), 0.0)
    old = srv.items(0)
    srv.handle(count(3), 10.0)
    assert srv.poll(10.0 + 1.4) == []  # first item: 1500 ms
    assert only(srv.poll(10.0 + 1.6)).seq == 0
    srv.handle(item(0), 11.7)
    assert srv.poll(11.7 + 0.2) == []  # later items: 250 ms
    t = 11.7
    for _ in range(5):
        t += 0.3
        r = only(srv.poll(t))
        assert r.get_type() == "MISSION_REQUEST_INT" and r.seq == 1
    ack = only(srv.poll(t + 0.3))
    assert ack.get_type() == "MISSION_ACK" and ack.type == mavlink.MAV_MISSION_OPERATION_CANCELLED
    assert srv.items(0) == old and len(rec.commits) == 1


def test_lost_final_ack_is_repeated_when_the_last_item_comes_again():
    srv = Recorder().server()
    srv.handle(count(2), 0.0)
    srv.handle(item(0), 0.0)
    assert only(srv.handle(item(1), 0.0)).get_type() == "MISSION_ACK"
    again = only(srv.handle(item(1), 0.5))
    assert again.get_type() == "MISSION_ACK" and again.type == mavlink.MAV_MISSION_ACCEPTED


def test_download_clear_and_set_current():
    rec = Recorder()
    srv = rec.server()
    srv.handle(count(2), 0.0)
    srv.handle(item(0), 0.0)
    srv.handle(item(1, lat=473979000), 0.0)
    c = only(srv.handle(msg(mavlink.MAVLink_mission_request_list_message(1, 1, 0)), 1.0))
    assert c.get_type() == "MISSION_COUNT" and c.count == 2
    it = only(srv.handle(msg(mavlink.MAVLink_mission_request_int_message(1, 1, 1, 0)), 1.0))
    assert it.get_type() == "MISSION_ITEM_INT" and it.x == 473979000
    legacy = only(srv.handle(msg(mavlink.MAVLink_mission_request_message(1, 1, 1, 0)), 1.0))
    assert legacy.get_type() == "MISSION_ITEM" and abs(legacy.x - 47.3979) < 1e-6
    bad = only(srv.handle(msg(mavlink.MAVLink_mission_request_int_message(1, 1, 5, 0)), 1.0))
    assert bad.get_type() == "MISSION_ACK" and bad.type == mavlink.MAV_MISSION_INVALID_SEQUENCE
    srv.handle(msg(mavlink.MAVLink_mission_set_current_message(1, 1, 1)), 1.0)
    assert rec.current == 1
    ack = only(srv.handle(msg(mavlink.MAVLink_mission_clear_all_message(1, 1, 0)), 2.0))
    assert ack.type == mavlink.MAV_MISSION_ACCEPTED and srv.items(0) == [HOME]


def test_fence_and_rally_are_separate_lists():
    srv = Recorder().server()
    fence = mavlink.MAV_MISSION_TYPE_FENCE
    srv.handle(count(1, fence), 0.0)
    ack = only(
        srv.handle(item(0, mission_type=fence, command=mavlink.MAV_CMD_NAV_FENCE_CIRCLE_INCLUSION), 0.0)
    )
    assert ack.type == mavlink.MAV_MISSION_ACCEPTED and ack.mission_type == fence
    assert len(srv.items(fence)) == 1 and srv.items(0) == [HOME]
    c = only(
        srv.handle(
            msg(mavlink.MAVLink_mission_request_list_message(1, 1, mavlink.MAV_MISSION_TYPE_RALLY)), 0.0
        )
    )
    assert c.count == 0


def test_unsupported_frame_is_refused_and_the_old_mission_kept():
    srv = Recorder().server()
    srv.handle(count(2), 0.0)
    srv.handle(item(0), 0.0)
    ack = only(srv.handle(item(1, frame=mavlink.MAV_FRAME_GLOBAL_TERRAIN_ALT_INT), 0.0))
    assert ack.type == mavlink.MAV_MISSION_UNSUPPORTED_FRAME
    assert srv.items(0) == [HOME]
