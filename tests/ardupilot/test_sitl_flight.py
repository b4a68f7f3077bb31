"""groundctl flies real ArduCopter 4.5.6 SITL copters it starts itself (speedup 5): crossing routes, a replan
in flight, a goal change; every drone lands at its goal with no deviation replan, judged by SITL's own truth."""

from __future__ import annotations

import dataclasses
import json
import os
import shutil
import subprocess
from pathlib import Path

import pytest

from groundctl import conformance

ROOT = Path(__file__).resolve().parents[2]
pytestmark = [pytest.mark.ardupilot, pytest.mark.slow]


def fly(mission: str, tmp: Path) -> tuple[subprocess.CompletedProcess[str], dict[str, object], list[dict[str, object]]]:
    """``groundctl fly missions/MISSION --headless --out out/NAME`` as the README shows it, in a scratch copy."""
    (tmp / "missions").mkdir()
    shutil.copy(ROOT / "missions" / mission, tmp / "missions" / mission)
    out = f"out/{Path(mission).stem}"
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    proc = subprocess.run(["groundctl", "fly", f"missions/{mission}", "--headless", "--out", out],
                          capture_output=True, text=True, env=env, timeout=300, cwd=tmp)
    report = json.loads((tmp / out / "report.json").read_text())
    events = [json.loads(line) for line in (tmp / out / "events.jsonl").read_text().splitlines()]
    return proc, report, events


def check_flown_well(proc: subprocess.CompletedProcess[str], report: dict[str, object],
                     events: list[dict[str, object]], goals: dict[str, list[int]]) -> None:
    assert proc.returncode == 0, proc.stdout[-2000:] + proc.stderr[-2000:]
    drones = {d["id"]: d for d in report["drones"]}  # type: ignore[attr-defined]
    assert {k: (d["status"], d["goal"]) for k, d in drones.items()} == {k: ("arrived", g) for k, g in goals.items()}
    assert [e for e in events if e["kind"] == "deviation"] == []
    real = report["real"]
    assert isinstance(real, dict)
    for name, figures in real["vehicles"].items():
        assert figures["worst_horizontal_m"] < conformance.HORIZONTAL_TOLERANCE_M, name
        assert figures["worst_vertical_m"] < conformance.VERTICAL_TOLERANCE_M, name
        assert figures["samples"] > 50 and figures["targets_sent"] > 50, name
    truth = real["separation"]["simstate"]
    estimate = real["separation"]["telemetry"]
    # The simulator's truth and the station's estimate agree to a metre; the crossing keeps them apart.
    assert truth["min_pair_m"] > 10.0
    assert abs(truth["min_pair_m"] - estimate["min_pair_m"]) < 1.0
    # One SITL instance per drone, each with its own directory and SYSID, all stopped at the end.
    sitl = real["sitl"]
    assert len(sitl["pids"]) == len(goals) == len(set(sitl["endpoints"]))
    for index, pid in enumerate(sitl["pids"]):
        assert not Path(f"/proc/{pid}").exists() or "arducopter" not in Path(f"/proc/{pid}/cmdline").read_text()
        run_dir = Path(sitl["workdir"]) / f"sitl{index + 1}"
        assert (run_dir / "eeprom.bin").is_file()
        assert f"SYSID_THISMAV {index + 1}" in (run_dir / "groundctl.parm").read_text()


def test_two_sitl_copters_on_crossing_routes_land_at_their_goals(tmp_path: Path) -> None:
    proc, report, events = fly("sitl2.yaml", tmp_path)
    check_flown_well(proc, report, events, {"d1": [15, 12, 1], "d2": [2, 12, 1]})
    texts = [e["message"] for e in events]
    assert any("limits" in t and "PSC_JERK_XY 20" in t for t in texts)
    assert sum("at its start cell" in t for t in texts) == 2  # the launch waited for both climbs
    # Fuel is the battery through the mission's map, within its tolerance of the plan.
    for figures in report["real"]["vehicles"].values():  # type: ignore[index]
        assert figures["worst_fuel_error"] <= 2.0


def test_replan_in_flight_and_goal_change_keep_the_copters_flying(tmp_path: Path) -> None:
    proc, report, events = fly("sitl2_events.yaml", tmp_path)
    check_flown_well(proc, report, events, {"d1": [15, 12, 1], "d2": [0, 14, 1]})
    replans = [e for e in events if e["kind"] == "replan"]
    assert {(e["drone"], e["message"].split(":")[0]) for e in replans} == {("d1", "closure"), ("d2", "goal")}
    assert report["replans_by_reason"] == {"closure": 1, "goal": 1}


def test_ui_flies_sitl_copters_started_by_the_user(tmp_path: Path) -> None:
    """The terminal UI, and endpoints given by the user (as with sim_vehicle.py): the speedup is read from the
    vehicles' clocks."""
    from groundctl.controller import FleetController
    from groundctl.sitl_launcher import SitlFleet, SitlOptions, home_of_cell
    from groundctl.tui.app import GroundctlApp
    from planner.missionfile.loader import load_mission
    from planner.world.types import Cell
    from tests.groundctl.tui.pilot_helpers import run, wait_until

    mission = load_mission(ROOT / "missions" / "sitl2.yaml")
    homes = [home_of_cell(mission.world.frame, Cell(*d.start)) for d in mission.drones]
    options = SitlOptions(Path(os.environ["ARDUPILOT_BIN"]), speedup=5.0)
    with SitlFleet(options, homes, workdir=tmp_path / "user-sitl") as sitl:
        drones = tuple(dataclasses.replace(d, endpoint=e) for d, e in zip(mission.drones, sitl.endpoints, strict=True))
        mine = dataclasses.replace(mission, ardupilot=None, drones=drones)
        controller = FleetController(mine, out_dir=tmp_path / "out", timeout_s=200)
        assert controller.ardupilot is not None and controller.ardupilot.sitl is None

        async def scenario() -> None:
            app = GroundctlApp(controller)
            async with app.run_test(size=(160, 50)) as pilot:
                await wait_until(pilot, lambda: app.main.fleet_table.row_count == 2, 60, "two drones in the table")
                await wait_until(pilot, lambda: app.flight_done, 180, "the flight to end")
                await pilot.press("q")
                await wait_until(pilot, lambda: app._exit, 10, "exit")  # noqa: SLF001
            assert app.return_code == 0

        run(scenario())
        assert all(p.poll() is None for p in sitl.processes)  # the user's SITL is not the station's to stop
    report = json.loads((tmp_path / "out" / "report.json").read_text())
    events = [json.loads(line) for line in (tmp_path / "out" / "events.jsonl").read_text().splitlines()]
    assert {d["id"]: d["status"] for d in report["drones"]} == {"d1": "arrived", "d2": "arrived"}
    assert [e for e in events if e["kind"] == "deviation"] == []
    assert report["real"]["sitl"] is None
    # Timed on the vehicles' clocks at speedup 5: a 13-step route of 2 s steps (26 s) arrives on time.
    for figures in report["real"]["vehicles"].values():
        assert abs(figures["arrival_s"] - figures["planned_arrival_s"]) < 1.0
