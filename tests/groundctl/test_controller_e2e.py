"""End to end: the controller flies missions against the emulator over loopback UDP (marked sitl).

The dynamic scenario runs the FleetController with 20% packet loss and a vehicle that stops answering, and
checks that the expected replans happened for the expected reasons. fleet5 through the real command line is
tests/test_readme_fly.py (the README's own line).
"""

from __future__ import annotations

import asyncio
import json
from pathlib import Path

import pytest

from groundctl.controller import FleetController
from planner.missionfile.loader import load_mission
from planner.world.types import Cell
from sitl_sim.world_truth import TrueWorld

ROOT = Path(__file__).resolve().parents[2]
FAILURE_COUNTS = ("collisions", "vertex_collisions", "swap_collisions", "traffic_collisions", "obstacle_crashes",
                  "fuel_outs")

pytestmark = [pytest.mark.sitl, pytest.mark.slow, pytest.mark.alone, pytest.mark.timeout(240)]


def assert_clean_referee(referee: dict[str, object]) -> None:
    for key in FAILURE_COUNTS:
        assert referee[key] == 0, (key, referee)


def test_dynamic_scenario_under_loss_and_a_silent_vehicle(tmp_path: Path) -> None:
    mission = load_mission(ROOT / "missions" / "dynamic.yaml")
    controller = FleetController(mission, out_dir=tmp_path, loss=0.2, timeout_s=200, boot_s=0.3,
                                 emulator_args=("--kill", "e@6"))
    report = asyncio.run(controller.run())
    summary = "\n".join(f"{r.step} {r.kind} {r.drone} {r.message}" for r in controller.events.records)
    assert report.exit_code() == 0, summary
    assert {d.id: d.status for d in report.drones} == dict.fromkeys("abcde", "arrived"), summary
    assert report.referee is not None
    assert report.referee["arrivals"] == 5
    assert_clean_referee(report.referee)
    reasons = report.replans_by_reason
    for reason in ("wind", "closure", "goal", "traffic", "deviation"):
        assert reasons.get(reason, 0) >= 1, (reason, reasons, summary)
    replans = {(r.drone, r.data.get("reason")) for r in controller.events.records if r.kind == "replan"}
    assert ("c", "goal") in replans  # the announced reassignment
    assert ("c", "closure") in replans  # its first route crossed the announced storm
    assert any(r.kind == "airspace" and "obstacle reported at (4, 11, 2)" in r.message
               for r in controller.events.records), summary
    assert any(r.kind == "airspace" and "traffic TFC01" in r.message for r in controller.events.records)
    assert any(r.kind == "conflict" for r in controller.events.records)  # the traffic's predicted conflict
    lost = [r for r in controller.events.records if r.kind == "link-lost" and r.drone == "e"]
    assert lost, summary
    assert controller.drones["c"].goal == (13, 12, 2)
    # Every wind learnt from a deviation is the true wind of that cell (TrueWorld: the emulator's world).
    learnt = [(tuple(r.data["cell"]), tuple(r.data["wind"]), r.data["from_step"]) for r in controller.events.records
              if r.kind == "airspace" and "learnt from its deviation" in r.message]
    print("winds learnt from deviations (cell, wind, step):", learnt)
    truth = TrueWorld(mission).world
    assert [w for w in learnt if tuple(truth.wind_at(Cell(*w[0]), w[2])) != w[1]] == [], summary
    assert json.loads((tmp_path / "report.json").read_text())["exit_code"] == 0
