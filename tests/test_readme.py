"""The README's mission example is a valid mission, and .ci/run runs the README's own commands."""

from __future__ import annotations

import re
import subprocess
from pathlib import Path

from planner.missionfile.loader import parse_mission

ROOT = Path(__file__).resolve().parent.parent


def test_readme_mission_example_loads() -> None:
    readme = (ROOT / "README.md").read_text()
    block = re.search(r"```yaml\n(.*?)```", readme, re.S)
    assert block is not None
    mission = parse_mission(block.group(1), "README.md")
    assert mission.name == "demo"
    assert len(mission.drones) == 5
    assert {e.kind for e in mission.events} == {"wind", "obstacle", "traffic", "goal"}


def test_ci_runs_the_readme_blocks() -> None:
    script = ROOT / ".ci" / "run"
    # Print what .ci/run would run, without running it: its extract function over the README.
    probe = f'source <(sed -n "/^extract()/,/^}}/p" {script}); cd {ROOT}; extract ci:install; echo ---; extract ci:test'
    out = subprocess.run(["bash", "-c", probe + "; echo ---; extract ci:ardupilot"], capture_output=True, text=True,
                         check=True).stdout
    install, test, ardupilot = out.split("---\n")
    assert "pip install -e '.[test]'" in install
    assert test.strip() == 'python -m pytest -q -n 2 -m "not alone" && python -m pytest -q -m alone'
    assert ardupilot.strip() == "../shared/ardupilot/loopback python -m pytest -q -m ardupilot tests/ardupilot"
    run = script.read_text()
    assert 'extract ci:ardupilot' in run and 'bash -euo pipefail -c "$ardupilot_cmd"' in run
