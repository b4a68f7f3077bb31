"""groundctl.records on a hand-built output folder: a tlog written packet by packet, known cells and steps."""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import pytest
from pymavlink.dialects.v20 import ardupilotmega as mavlink2

from groundctl.mission_client import route_to_items
from groundctl.records import MISSION_COPY, RecordError, load_flight
from groundctl.tlog import TlogWriter
from planner.missionfile.loader import load_mission
from planner.world.route import Route, RouteStep
from planner.world.types import Cell

TINY = Path(__file__).resolve().parents[2] / "data" / "missions" / "tiny.yaml"
SIM_T0 = 100
RATE = 10.0
"""Emulator steps per wall second in the fake log (the wall stamps run 10x slower than mission time)."""
ROUTE_A = [Cell(0, 0, 0), Cell(1, 0, 0), Cell(2, 0, 1), Cell(2, 0, 1), Cell(3, 1, 2)]


class FakeLog:
    """Packets from the ground station (sysid 255) and vehicles, stamped by a settable wall clock."""

    def __init__(self, path: Path) -> None:
        self.wall_s = 1_800_000_000.0
        self.writer = TlogWriter(path, clock=lambda: self.wall_s)
        self.links: dict[int, mavlink2.MAVLink] = {}

    def send(self, sysid: int, message: mavlink2.MAVLink_message) -> None:
        link = self.links.setdefault(sysid, mavlink2.MAVLink(None, srcSystem=sysid, srcComponent=1))
        self.writer.write(bytes(message.pack(link)))


def _route(cells: list[Cell]) -> Route:
    return Route(tuple(RouteStep(k, c, 10.0 - k) for k, c in enumerate(cells)))


def make_folder(tmp_path: Path, *, real_endpoint: bool = False) -> Path:
    """A flight of tiny.yaml: drone a flies ROUTE_A from step 0, one position and battery report a step.

    With ``real_endpoint`` there is no SIM_T0 and the vehicle's clock has its own zero (5000 s): the ground
    station's AUTO command marks step 0 by the log clock, and the vehicle reports once a wall second from then.
    """
    mission = load_mission(TINY)
    frame = mission.world.frame
    out = tmp_path / "flight"
    out.mkdir()
    shutil.copy(TINY, out / MISSION_COPY)
    log = FakeLog(out / "flight.tlog")
    # Noise the reader must skip: a heartbeat from each side.
    log.send(255, mavlink2.MAVLink_heartbeat_message(6, 8, 0, 0, 4, 3))
    log.send(1, mavlink2.MAVLink_heartbeat_message(2, 3, 0, 0, 4, 3))
    items = route_to_items(_route(ROUTE_A), frame)
    log.send(255, mavlink2.MAVLink_mission_count_message(1, 1, len(items), 0))
    for item in items:
        log.send(255, mavlink2.MAVLink_mission_item_int_message(1, 1, item.seq, item.frame, item.command, 0, 1,
                                                                item.param1, 0, 0, 0, item.x, item.y, item.z, 0))
    if real_endpoint:
        log.send(255, mavlink2.MAVLink_command_long_message(1, 1, 176, 0, 1, 3, 0, 0, 0, 0, 0))
        log.wall_s -= 1.0  # the loop adds a second before each report: the first one is at the AUTO command
    else:
        log.send(255, mavlink2.MAVLink_param_set_message(1, 1, b"SIM_T0", float(SIM_T0), 9))
    for k, cell in enumerate(ROUTE_A):
        log.wall_s += 1.0 if real_endpoint else 1.0 / RATE
        lat, lon, alt = frame.cell_to_geo(cell)
        boot_ms = int((5000 + k) * 1000) if real_endpoint else int((SIM_T0 + k) * 1000)
        log.send(1, mavlink2.MAVLink_global_position_int_message(boot_ms, int(round(lat * 1e7)),
                                                                 int(round(lon * 1e7)), int(alt * 1000), 0, 0,
                                                                 0, 0, 0))
        consumed = 100 * k  # 1 fuel unit = 100 mAh (the emulator's scale)
        log.send(1, mavlink2.MAVLink_battery_status_message(0, 0, 1, 0, [65535] * 10, -1, consumed, -1, 80))
    log.writer.close()
    report = {"mission": "tiny", "final_step": 6, "exit_code": 0,
              "drones": [{"id": "a", "status": "arrived", "goal": [3, 1, 2], "start_step": 0, "end_step": 4},
                         {"id": "b", "status": "failed", "goal": [6, 2, 1], "start_step": 1, "end_step": None}]}
    (out / "report.json").write_text(json.dumps(report))
    events = [{"step": 2, "kind": "refuel", "drone": "a", "message": "fuel up", "data": {}},
              {"step": 3, "kind": "replan", "drone": "a", "message": "wind", "data": {"reason": "wind"}}]
    (out / "events.jsonl").write_text("".join(json.dumps(e) + "\n" for e in events))
    return out


def test_tracks_fuel_and_uploads_come_back_at_their_cells_and_steps(tmp_path: Path) -> None:
    flight = load_flight(make_folder(tmp_path))
    a, b = flight.drones
    assert flight.t0_source == "SIM_T0"
    assert a.sysid == 1 and b.sysid == 2
    assert a.track_step.tolist() == [0.0, 1.0, 2.0, 3.0, 4.0]
    assert [tuple(round(v) for v in xyz) for xyz in a.track_xyz] == [tuple(c) for c in ROUTE_A]
    assert abs(a.track_xyz - a.track_xyz.round()).max() < 0.01  # cell centres land on whole numbers
    assert a.fuel.tolist() == [12.0, 11.0, 10.0, 9.0, 8.0]  # capacity 12 minus 100 mAh a step
    assert a.planned == tuple(ROUTE_A)
    assert a.upload_at(0.0) is not None and a.upload_at(0.0).cell_at(3) == ROUTE_A[3]
    assert a.refuel_steps == [2] and a.replan_steps == [3]
    assert len(b.track_step) == 0 and b.uploads == [] and b.status == "failed"
    # the upload was sent before SIM_T0, and the log's clock runs at the emulator's rate: before step 0
    assert a.uploads[0].step < 0
    assert flight.closed_at(0) and not flight.closed_at(3)  # tiny.yaml's storm, steps 0-2


def test_without_sim_t0_step_0_is_the_auto_command_by_the_log_clock(tmp_path: Path) -> None:
    flight = load_flight(make_folder(tmp_path, real_endpoint=True))
    a = flight.drones[0]
    assert flight.t0_source == "AUTO"
    assert [round(s, 6) for s in a.track_step] == [0.0, 1.0, 2.0, 3.0, 4.0]  # step_s 1: one report a wall second
    assert a.planned == tuple(ROUTE_A)


def test_a_torn_tlog_tail_is_ignored(tmp_path: Path) -> None:
    out = make_folder(tmp_path)
    tlog = out / "flight.tlog"
    tlog.write_bytes(tlog.read_bytes()[:-7])
    flight = load_flight(out)
    # the last packet (step 4's battery reading) is cut: everything before it is read
    assert flight.drones[0].track_step.tolist() == [0.0, 1.0, 2.0, 3.0, 4.0]
    assert flight.drones[0].fuel.tolist() == [12.0, 11.0, 10.0, 9.0]


@pytest.mark.parametrize("broken, message", [
    ("report.json", "report.json: no such file"),
    ("mission.yaml", "give the mission flown with --mission"),
])
def test_missing_records_are_named(tmp_path: Path, broken: str, message: str) -> None:
    out = make_folder(tmp_path)
    (out / broken).unlink()
    with pytest.raises(RecordError, match=message):
        load_flight(out)


def test_malformed_report_names_file_line_and_column(tmp_path: Path) -> None:
    out = make_folder(tmp_path)
    (out / "report.json").write_text('{"mission": "tiny",\n  "drones": [}\n')
    with pytest.raises(RecordError, match=r"report\.json:2:\d+: not valid JSON"):
        load_flight(out)
