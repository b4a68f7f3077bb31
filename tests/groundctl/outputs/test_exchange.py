"""Exchange files round-trip through real consumers: MAVProxy (wp load into the emulator), pymavlink's
waypoint loader, json and XML parsers; every coordinate is checked against the plan's cells."""

from __future__ import annotations

import json
import os
import queue
import subprocess
import sys
import threading
import time
from collections.abc import Callable
from pathlib import Path

import pytest
from click.testing import CliRunner
from lxml import etree

from groundctl.cli import groundctl
from groundctl.exchange import parse_wpl
from planner.missionfile.loader import load_mission
from planner.plandoc.document import read_plan_document
from planner.world.types import Cell
from tests.sitl_sim.helpers import free_port_block, read_mavproxy_lines

REPO = Path(__file__).resolve().parents[3]
TINY = REPO / "tests" / "data" / "missions" / "tiny.yaml"
MAV_CMD_NAV_WAYPOINT, MAV_CMD_NAV_LAND, MAV_CMD_NAV_TAKEOFF = 16, 21, 22
DEG_TOL = 2e-7
"""Degrees: the files carry 8 decimals and MISSION_ITEM_INT 7."""


@pytest.fixture(scope="module")
def exported(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, dict[str, list[Cell]]]:
    out = tmp_path_factory.mktemp("export")
    result = CliRunner().invoke(groundctl, ["plan", str(TINY), "--json", str(out / "plan.json"),
                                            "--export", str(out / "routes")])
    assert result.exit_code == 0, result.output
    assert "exported 2 routes" in result.output
    _, drones = read_plan_document(out / "plan.json")
    routes = {spec.id: [Cell(*s.cell) for s in route.steps] for spec, route in drones if route is not None}
    assert set(routes) == {"a", "b"}
    return out / "routes", routes


def _geo(cell: Cell) -> tuple[float, float, float]:
    return load_mission(TINY).world.frame.cell_to_geo(cell)


def _home_alt_m() -> float:
    return load_mission(TINY).world.frame.origin_alt_m


def _check_points(points: list[tuple[float, float, float]], cells: list[Cell], what: str) -> None:
    """(lat, lon, alt AMSL) of each route step against its cell's centre."""
    assert len(points) == len(cells), what
    for k, ((lat, lon, alt), cell) in enumerate(zip(points, cells, strict=True)):
        want = _geo(cell)
        assert abs(lat - want[0]) < DEG_TOL and abs(lon - want[1]) < DEG_TOL, (what, k, cell)
        assert abs(alt - want[2]) < 1e-3, (what, k, cell, alt, want[2])


def test_qgc_plan_files_parse_as_json_with_every_step(exported: tuple[Path, dict[str, list[Cell]]]) -> None:
    folder, routes = exported
    for drone, cells in routes.items():
        doc = json.loads((folder / f"{drone}.plan").read_text())
        assert doc["fileType"] == "Plan" and doc["mission"]["version"] == 2
        items = doc["mission"]["items"]
        home_lat, home_lon, home_alt = doc["mission"]["plannedHomePosition"]
        assert abs(home_lat - _geo(cells[0])[0]) < DEG_TOL and home_alt == _home_alt_m()
        assert [i["command"] for i in items] == [MAV_CMD_NAV_TAKEOFF] + [MAV_CMD_NAV_WAYPOINT] * (
            len(cells) - 1) + [MAV_CMD_NAV_LAND]
        assert [i["doJumpId"] for i in items] == list(range(1, len(items) + 1))
        points = [(i["params"][4], i["params"][5], home_alt + i["params"][6]) for i in items[:-1]]
        _check_points(points, cells, f"{drone}.plan")
        land = items[-1]["params"]
        assert abs(land[4] - _geo(cells[-1])[0]) < DEG_TOL


def test_waypoint_files_load_in_pymavlink_as_mavproxy_reads_them(
        exported: tuple[Path, dict[str, list[Cell]]]) -> None:
    # mavwp reads the text format; mavutil's wire version (MAVLINK20) does not matter to it.
    from pymavlink import mavwp

    folder, routes = exported
    for drone, cells in routes.items():
        path = folder / f"{drone}.waypoints"
        loader = mavwp.MAVWPLoader()
        assert loader.load(str(path)) == len(cells) + 2
        waypoints = [loader.wp(i) for i in range(loader.count())]
        home_alt = waypoints[0].z
        assert waypoints[0].frame == 0 and waypoints[0].current == 1
        _check_points([(w.x, w.y, home_alt + w.z) for w in waypoints[1:-1]], cells, str(path))
        # our own reader agrees with pymavlink's
        ours = parse_wpl(path.read_text(), source=str(path))
        assert [(i.command, i.x) for i in ours] == [(w.command, round(w.x * 1e7)) for w in waypoints]


def test_geojson_lines_are_lon_lat_alt(exported: tuple[Path, dict[str, list[Cell]]]) -> None:
    folder, routes = exported
    doc = json.loads((folder / "tiny.geojson").read_text())
    assert doc["type"] == "FeatureCollection"
    lines = {f["properties"]["drone"]: f for f in doc["features"] if f["geometry"]["type"] == "LineString"}
    assert set(lines) == set(routes)
    for drone, feature in lines.items():
        coordinates = feature["geometry"]["coordinates"]
        _check_points([(lat, lon, alt) for lon, lat, alt in coordinates], routes[drone], f"geojson {drone}")
    pads = [f["properties"]["cell"] for f in doc["features"] if f["geometry"]["type"] == "Point"]
    assert sorted(pads) == [[0, 7, 0], [5, 7, 0]]  # tiny.yaml's safe pad and station


def test_kml_parses_with_a_placemark_per_drone(exported: tuple[Path, dict[str, list[Cell]]]) -> None:
    folder, routes = exported
    tree = etree.parse(str(folder / "tiny.kml"))
    ns = {"k": "http://www.opengis.net/kml/2.2"}
    marks = {m.findtext("k:name", namespaces=ns): m for m in tree.iterfind(".//k:Placemark", ns)}
    for drone, cells in routes.items():
        line = marks[drone].find("k:LineString", ns)
        assert line is not None and line.findtext("k:altitudeMode", namespaces=ns) == "absolute"
        text = line.findtext("k:coordinates", namespaces=ns) or ""
        points = [tuple(float(v) for v in p.split(",")) for p in text.split()]
        _check_points([(lat, lon, alt) for lon, lat, alt in points], cells, f"kml {drone}")


@pytest.mark.sitl
@pytest.mark.slow
def test_mavproxy_wp_load_uploads_the_route_to_the_emulator(
        exported: tuple[Path, dict[str, list[Cell]]], tmp_path: Path) -> None:
    folder, routes = exported
    base = free_port_block(2)
    env = {**os.environ, "PYTHONPATH": str(REPO)}
    emulator = subprocess.Popen([sys.executable, "-m", "sitl_sim", str(TINY), "--base-port", str(base),
                                 "--boot-s", "0.2", "--summary", str(tmp_path / "summary.json")],
                                cwd=tmp_path, env=env, text=True, stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    mavproxy = None
    try:
        assert emulator.stdout is not None and "vehicles on" in emulator.stdout.readline()
        import MAVProxy

        workdir = tmp_path / "mavproxy"
        workdir.mkdir()
        mavproxy = subprocess.Popen(
            [sys.executable, "-u", str(Path(MAVProxy.__file__).parent / "mavproxy.py"),
             f"--master=udpout:127.0.0.1:{base}", "--default-modules=param,wp,mode,cmdlong"],
            cwd=workdir, env=env, stdin=subprocess.PIPE, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
        lines: queue.Queue[str] = queue.Queue()
        threading.Thread(target=read_mavproxy_lines, args=(mavproxy.stdout, lines), daemon=True).start()
        seen: list[str] = []

        def until(pred: Callable[[str], bool], timeout_s: float) -> bool:
            deadline = time.monotonic() + timeout_s
            while time.monotonic() < deadline:
                try:
                    seen.append(lines.get(timeout=0.1))
                except queue.Empty:
                    continue
                if pred(seen[-1]):
                    return True
            return False

        def command(text: str) -> None:
            assert mavproxy is not None and mavproxy.stdin is not None
            mavproxy.stdin.write(text + "\n")
            mavproxy.stdin.flush()

        assert until(lambda line: "Received" in line and "parameters" in line, 30.0), "".join(seen)
        cells = routes["a"]
        command(f"wp load {folder / 'a.waypoints'}")
        assert until(lambda line: line.startswith(f"Loaded {len(cells) + 2} waypoints in"), 20.0), "".join(seen)
        seen.clear()
        command("wp list")  # read back from the vehicle
        assert until(lambda line: line.startswith("Saved") and "waypoints" in line, 20.0), "".join(seen)
        listed = [line.split() for line in seen if line.split()[:1] in (["16"], ["21"], ["22"])]
        assert [int(w[0]) for w in listed] == [16, 22] + [16] * (len(cells) - 1) + [21]
        home_alt = _home_alt_m()
        _check_points([(float(w[2]), float(w[3]), home_alt + float(w[4])) for w in listed[1:-1]], cells,
                      "downloaded from the emulator")
    finally:
        if mavproxy is not None:
            mavproxy.kill()
            mavproxy.communicate(timeout=10)
        emulator.terminate()
        emulator.communicate(timeout=20)
