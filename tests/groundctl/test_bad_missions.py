"""Missions the system cannot serve are refused on load by check, plan and fly alike: one line, exit 2, fast."""

from __future__ import annotations

import time
from pathlib import Path

import pytest
from click.testing import CliRunner

from groundctl.cli import groundctl

BASE = """\
name: {name}
grid:
  size: {size}
  frame: {{origin_lat_deg: 47.3977, origin_lon_deg: 8.5456, origin_alt_m: {alt}, cell_m: {cell_m}, cell_up_m: 5.0}}
wind: {{model: seeded, seed: {seed}, period: 5, epochs: 4, bands: {bands}, variation: 0.1}}
fuel: {{capacity: {capacity}, refuel: 10}}
fleet:
  drones:
    - {{id: {drone_id}, start: [0, 0, 1], goal: [7, 7, 1], start_step: {start_step}}}
run: {{step_s: {step_s}, rate: {rate}, horizon: 60}}
"""
DEFAULTS = {"name": "small", "size": "[8, 8, 4]", "alt": 408.0, "cell_m": 10.0, "seed": 5, "bands": 2,
            "capacity": 20, "drone_id": "a", "start_step": 0, "step_s": 1.0, "rate": 1.0}

BAD = {
    "wind bands 1e9": ({"bands": 1000000000}, "wind.bands"),
    "start_step 1e12": ({"start_step": 1000000000000}, "start_step"),
    "rate 1e-300": ({"rate": "1.0e-300"}, "run.rate"),
    "rate 1e300": ({"rate": "1.0e+300"}, "run.rate"),
    "origin_alt_m huge": ({"alt": "1.0e+12"}, "origin_alt_m"),
    "cell_m huge": ({"cell_m": "1.0e+9"}, "cell_m"),
    "step_s huge": ({"step_s": "1.0e+9"}, "run.step_s"),
    "256^3 grid": ({"size": "[256, 256, 256]"}, "grid: a 256x256x256 grid"),
    "seed -1": ({"seed": -1}, "wind.seed"),
    "NUL in the name": ({"name": '"a\\0b"'}, "name: contains the control character U+0000"),
    "escape in a drone id": ({"drone_id": '"\\e[2Jx"'}, "control character U+001B"),
    "capacity 1e300": ({"capacity": "1.0e+300"}, "fuel.capacity"),
    "name ../../x": ({"name": "../../x"}, "is not a plain name"),
}


def mission_text(**changes: object) -> str:
    return BASE.format(**{**DEFAULTS, **changes})


def test_the_base_mission_is_good(tmp_path: Path) -> None:
    path = tmp_path / "m.yaml"
    path.write_text(mission_text())
    result = CliRunner().invoke(groundctl, ["check", str(path)])
    assert result.exit_code == 0, result.output


@pytest.mark.parametrize("command", ["check", "plan", "fly"])
@pytest.mark.parametrize("case", sorted(BAD))
def test_bad_mission_is_one_line_and_exit_2(tmp_path: Path, case: str, command: str) -> None:
    changes, expected = BAD[case]
    path = tmp_path / "m.yaml"
    path.write_text(mission_text(**changes))
    args = [command, str(path)] + (["--headless", "--out", str(tmp_path / "out")] if command == "fly" else [])
    began = time.perf_counter()
    result = CliRunner().invoke(groundctl, args)
    took_s = time.perf_counter() - began
    assert result.exit_code == 2, (result.output, result.exception)
    lines = [ln for ln in result.output.splitlines() if ln.strip()]
    assert len(lines) == 1, lines
    assert expected in lines[0] and lines[0].startswith(f"{path}:"), lines[0]
    assert took_s < 5.0, took_s
    assert not (tmp_path / "x").exists()


def test_a_5000_deep_list_is_refused_without_a_traceback(tmp_path: Path) -> None:
    path = tmp_path / "deep.yaml"
    path.write_text(mission_text() + "description: " + "[" * 5000 + "]" * 5000 + "\n")
    result = CliRunner().invoke(groundctl, ["check", str(path)])
    assert result.exit_code == 2, (result.output, result.exception)
    assert "nested deeper than 64 levels" in result.output
    assert len(result.output.strip().splitlines()) == 1


def test_a_mission_at_the_limits_is_checked_and_planned(tmp_path: Path) -> None:
    """What check accepts at the edges of the ranges, plan handles (exit 0 or 1, never a traceback or hang)."""
    path = tmp_path / "edge.yaml"
    path.write_text(mission_text(alt=9000.0, cell_m=1000.0, step_s=3600.0, rate=1000.0, seed=2**32 - 1,
                                 bands=4, capacity=100000, start_step=59))
    check = CliRunner().invoke(groundctl, ["check", str(path)])
    assert check.exit_code == 0, check.output
    plan = CliRunner().invoke(groundctl, ["plan", str(path)])
    assert plan.exit_code in (0, 1), (plan.output, plan.exception)
    assert plan.exception is None or isinstance(plan.exception, SystemExit)
