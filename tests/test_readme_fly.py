"""The README's own headless fly command, exactly as written, from the root of a fresh clone (relative paths)."""

from __future__ import annotations

import json
import re
import subprocess
from pathlib import Path

import pytest

from tests.fresh_clone import ReadmeFlight, clone_env, fresh_clone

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
