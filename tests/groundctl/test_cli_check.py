"""`groundctl check`: a summary and exit 0 for a valid file, else one file:line:column: field line, exit 2."""

from __future__ import annotations

from pathlib import Path

import pytest
from click.testing import CliRunner

from groundctl.cli import groundctl

DATA = Path(__file__).resolve().parents[1] / "data" / "missions"
MISSIONS = Path(__file__).resolve().parents[2] / "missions"

# At least ten kinds of malformed file, each with the line, column and field it must point at.
MALFORMED = [
    ("bad_yaml.yaml", "5:1: broken YAML"),
    ("bad_type.yaml", "3:13: fuel.capacity: expected a number"),
    ("bad_unknown_key.yaml", "2:1: obstacels: unknown key"),
    ("bad_outside_grid.yaml", "7:14: fleet.drones[2].goal: cell (31, 4, 2) is outside the 30x30x30 grid"),
    ("bad_start_in_obstacle.yaml", "6:22: fleet.drones[0].start: start (1, 1, 0) is inside an obstacle"),
    ("bad_goal_in_obstacle.yaml", "8:13: fleet.drones[0].goal: goal (9, 9, 0) is inside an obstacle"),
    ("bad_negative_fuel.yaml", "2:30: fuel.refuel: must not be negative"),
    ("bad_duplicate_id.yaml", "5:12: fleet.drones[1].id: duplicate drone id 'a'"),
    ("bad_missing_field.yaml", "4:7: fleet.drones[0].goal: required field is missing"),
    ("bad_enum.yaml", "6:14: run.objective: expected one of fuel, steps, got 'fastest'"),
    ("bad_alpha.yaml", "3:33: turbulence[0].alpha: must be greater than 1"),
    ("bad_storm_steps.yaml", "3:49: storms[0].to_step: to_step 8 must be greater than from_step 8"),
    ("bad_goal_event_drone.yaml", "6:34: events[0].drone: unknown drone 'b'"),
    ("bad_duplicate_key.yaml", "3:1: fuel: duplicate key"),
]


@pytest.mark.parametrize(("name", "expected"), MALFORMED, ids=[m[0] for m in MALFORMED])
def test_malformed_file_gives_one_line_and_exit_2(name: str, expected: str) -> None:
    path = DATA / name
    result = CliRunner().invoke(groundctl, ["check", str(path)])
    assert result.exit_code == 2
    assert result.stdout == ""
    lines = result.stderr.splitlines()
    assert len(lines) == 1
    assert lines[0].startswith(f"{path}:{expected}")


def test_missing_file_gives_one_line_and_exit_2(tmp_path: Path) -> None:
    path = tmp_path / "absent.yaml"
    result = CliRunner().invoke(groundctl, ["check", str(path)])
    assert result.exit_code == 2
    assert result.stderr == f"{path}: no such file\n"


@pytest.mark.parametrize("name", ["fleet1.yaml", "fleet5.yaml"])
def test_valid_file_prints_summary_and_exits_0(name: str) -> None:
    path = MISSIONS / name
    result = CliRunner().invoke(groundctl, ["check", str(path)])
    assert result.exit_code == 0, result.output
    assert result.stdout.startswith(f"{path}: ok: mission '{name[:-5]}', grid 30x30x30")
    assert "3 stations" in result.stdout and "fuel 20/10" in result.stdout
    assert f"{ {'fleet1.yaml': 1, 'fleet5.yaml': 5}[name] } drones" in result.stdout


def test_summary_counts_every_feature() -> None:
    result = CliRunner().invoke(groundctl, ["check", str(DATA / "small.yaml")])
    assert result.exit_code == 0
    for part in (
        "grid 8x8x4",
        "26 obstacle cells",
        "1 stations",
        "2 safe zones",
        "1 storms",
        "wind 2 epochs",
        "4 drones",
        "5 events",
    ):
        assert part in result.stdout


def test_main_is_the_console_entry_point() -> None:
    from groundctl.cli import main

    with pytest.raises(SystemExit) as stopped:
        main(["check", str(DATA / "bad_enum.yaml")])
    assert stopped.value.code == 2
