"""The README's own headless fly command, exactly as written, from the root of a fresh clone (relative paths)."""

from __future__ import annotations

import json
import os
import re
import shutil
import subprocess
from pathlib import Path

import pytest

from groundctl.event_recorder import read_events
from tests.fresh_clone import ReadmeFlight, clone_env, fresh_clone
from tests.groundctl.test_controller_e2e import assert_clean_referee

pytestmark = [pytest.mark.sitl, pytest.mark.slow, pytest.mark.timeout(420)]


def test_readme_fly_command_runs_as_written_in_a_fresh_clone(readme_flight: ReadmeFlight) -> None:
    assert readme_flight.command == "groundctl fly missions/fleet5.yaml --headless --rate 10 --out out/"
    run = readme_flight.run
    assert run.returncode == 0, run.stdout[-3000:] + run.stderr[-3000:]
    report = json.loads((readme_flight.out / "report.json").read_text())
    assert [d["status"] for d in report["drones"]] == ["arrived"] * 5
    assert report["referee"]["arrivals"] == 5
    assert (readme_flight.out / "flight.tlog").stat().st_size > 0
    assert re.search(r"^Result: OK$", run.stdout, re.M)


def test_the_readme_flight_records_table1_events_and_the_mavlink_traffic(readme_flight: ReadmeFlight) -> None:
    out = readme_flight.out
    assert "Table 1 (as flown)" in readme_flight.run.stdout
    assert "Referee: arrivals 5" in readme_flight.run.stdout
    report = json.loads((out / "report.json").read_text())
    assert report["exit_code"] == 0
    assert_clean_referee(report["referee"])
    table = report["table1"]
    assert table["average_path_length_steps"] >= table["average_optimal_length_steps"] > 0
    assert table["optimality_ratio"] >= 1.0
    assert report["timing"]["stale_plan_steps"] == 0
    kinds = [e["kind"] for e in read_events(out / "events.jsonl")]
    assert kinds.count("plan") == 6 and kinds.count("arrival") == 5
    assert kinds.count("upload") >= 5
    mavlogdump = shutil.which("mavlogdump.py")
    assert mavlogdump is not None
    dump = subprocess.run([mavlogdump, "--types", "MISSION_ITEM_INT,GLOBAL_POSITION_INT", str(out / "flight.tlog")],
                          capture_output=True, text=True, timeout=60, env={**os.environ, "MAVLINK20": "1"})
    assert dump.returncode == 0, dump.stderr
    assert dump.stdout.count("MISSION_ITEM_INT") >= sum(d["path_length_steps"] for d in report["drones"])
    assert "GLOBAL_POSITION_INT" in dump.stdout


def test_default_output_folder_is_relative_to_where_fly_runs(tmp_path: Path) -> None:
    """Without --out the files go to ./flight-out/<mission name>; the emulator writes its summary there too."""
    clone = fresh_clone(tmp_path / "clone")
    run = subprocess.run(["groundctl", "fly", "missions/fleet1.yaml", "--headless", "--rate", "10"], cwd=clone,
                         env=clone_env(clone), capture_output=True, text=True, timeout=300)
    assert run.returncode == 0, run.stdout[-3000:] + run.stderr[-3000:]
    out = clone / "flight-out" / "fleet1"
    report = json.loads((out / "report.json").read_text())
    assert [d["status"] for d in report["drones"]] == ["arrived"]
    assert (out / "referee.json").is_file()
