"""`groundctl plan`: the table and totals, exit codes, and the plan document it writes."""

from __future__ import annotations

import json
from pathlib import Path

from click.testing import CliRunner

from groundctl.cli import groundctl
from planner.missionfile.loader import load_mission
from planner.plandoc.document import read_plan_document
from planner.search.validate import validate_route

DATA = Path(__file__).resolve().parents[1] / "data" / "missions"
MISSIONS = Path(__file__).resolve().parents[2] / "missions"


def test_plan_prints_a_row_per_drone_and_totals() -> None:
    result = CliRunner().invoke(groundctl, ["plan", str(DATA / "tiny.yaml"), "--independent"])
    assert result.exit_code == 0, result.output
    lines = result.stdout.splitlines()
    assert lines[0].split() == ["drone", "steps", "fuel", "refuels", "plan", "ms", "status"]
    rows = {line.split()[0]: line.split() for line in lines[1:3]}
    assert set(rows) == {"a", "b"} and all(row[-1] == "planned" for row in rows.values())
    assert int(rows["a"][1]) >= 7  # a must go round the wall: never fewer moves than the Chebyshev distance
    assert "drones: 2, planned: 2, infeasible: 0" in result.stdout
    assert "planning ms: total" in result.stdout and "average steps:" in result.stdout


def test_infeasible_drone_exits_1_with_reason(tmp_path: Path) -> None:
    out = tmp_path / "p.json"
    result = CliRunner().invoke(groundctl, ["plan", str(DATA / "walled.yaml"), "--independent", "--json", str(out)])
    assert result.exit_code == 1
    row = next(line for line in result.stdout.splitlines() if line.startswith("b "))
    assert "infeasible (unreachable" in row
    assert "planned: 1, infeasible: 1" in result.stdout
    doc = json.loads(out.read_text())
    assert doc["drones"][1]["status"] == "infeasible" and doc["drones"][1]["route"] == []


def test_bad_mission_exits_2() -> None:
    result = CliRunner().invoke(groundctl, ["plan", str(DATA / "bad_alpha.yaml")])
    assert result.exit_code == 2
    assert len(result.stderr.splitlines()) == 1 and "turbulence[0].alpha" in result.stderr


def test_unwritable_json_path_exits_2(tmp_path: Path) -> None:
    target = tmp_path / "no-such-dir" / "p.json"
    result = CliRunner().invoke(groundctl, ["plan", str(DATA / "tiny.yaml"), "--json", str(target)])
    assert result.exit_code == 2
    assert result.stderr.startswith(f"{target}: cannot write the plan document")


def test_fleet5_plan_document_is_complete_and_valid(tmp_path: Path) -> None:
    out = tmp_path / "p.json"
    result = CliRunner().invoke(
        groundctl, ["plan", str(MISSIONS / "fleet5.yaml"), "--independent", "--json", str(out)]
    )
    assert result.exit_code == 0, result.output
    assert "drones: 5, planned: 5, infeasible: 0" in result.stdout
    doc = json.loads(out.read_text())
    assert doc["format"] == "groundctl-plan/1"
    assert set(doc["world"]) >= {
        "size",
        "frame",
        "blocked",
        "stations",
        "safe_zones",
        "turbulence",
        "closures",
        "wind",
        "fuel",
        "separation",
    }
    assert len(doc["world"]["blocked"]) == round(0.15 * 30**3) and len(doc["world"]["stations"]) == 3
    assert [e["from_step"] for e in doc["world"]["wind"]][:3] == [0, 5, 10]
    mission = load_mission(MISSIONS / "fleet5.yaml")
    world, drones = read_plan_document(out)
    assert [spec for spec, _ in drones] == list(mission.drones)
    for spec, route in drones:
        assert route is not None
        assert (
            validate_route(
                world,
                route,
                start=spec.start,
                goal=spec.goal,
                start_step=spec.start_step,
                horizon_step=spec.start_step + mission.options.horizon,
            )
            == []
        )
        assert (
            validate_route(mission.world, route, start=spec.start, goal=spec.goal, start_step=spec.start_step)
            == []
        )


def test_format_table_matches_what_plan_prints() -> None:
    from groundctl.cli import format_table, plan_independent

    mission = load_mission(DATA / "walled.yaml")
    seen: list[str] = []
    plans = plan_independent(mission, lambda p: seen.append(p.drone.id))
    assert seen == ["a", "b"]
    printed = CliRunner().invoke(groundctl, ["plan", str(DATA / "walled.yaml"), "--independent"]).stdout.splitlines()
    table = format_table(plans)
    assert [line.split()[:4] for line in table[:3]] == [line.split()[:4] for line in printed[:3]]
    assert table[-3] == printed[-3] and table[-1] == printed[-1]


def test_fleet_plan_is_collision_free_and_reports_table1(tmp_path: Path) -> None:
    """The default plan is the coordinated fleet plan: Table 1 printed, the document passes validate_fleet."""
    from planner.search.validate import validate_fleet

    out = tmp_path / "fleet.json"
    result = CliRunner().invoke(groundctl, ["plan", str(DATA / "tiny.yaml"), "--json", str(out)])
    assert result.exit_code == 0, result.output
    for metric in ("Total path planning time", "Average optimal length", "Optimality ratio",
                   "Total number of refuels", "Conflicts resolved"):
        assert metric in result.stdout
    assert "Validator                           valid" in result.stdout
    world, drones = read_plan_document(out)
    routes = {spec.id: route for spec, route in drones if route is not None}
    assert len(routes) == 2
    assert validate_fleet(world, routes, {spec.id: spec.goal for spec, _ in drones}) == []
    assert json.loads(out.read_text())["fleet"]["coordinated"] is True


def test_fleet_plan_with_an_unreachable_drone_exits_1(tmp_path: Path) -> None:
    result = CliRunner().invoke(groundctl, ["plan", str(DATA / "walled.yaml")])
    assert result.exit_code == 1
    assert "infeasible" in next(line for line in result.stdout.splitlines() if line.startswith("b "))
