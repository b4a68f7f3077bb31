"""The safety rules in flight (marked sitl): drones held (LOITER) rather than lost, then resumed.

A late closure replan: the planner process is killed at launch, so the replan for the announced storm wall
(3 steps of notice at 10 steps/s) can only come after a new process has been started: the drones must hold
before the wall, be replanned from their holds and resume AUTO, and land at their goals with a clean referee.

A late traffic sighting: the replan finds no route from the end of the drone's lead; the drone is held where
it is and replanned from there instead of being landed.
"""

from __future__ import annotations

import asyncio
import os
import signal
from pathlib import Path

import pytest

from groundctl.controller import FleetController
from groundctl.fleet_state import EventRecord
from planner.missionfile.loader import load_mission

ROOT = Path(__file__).resolve().parents[2]
FAILURES = ("collisions", "obstacle_crashes", "fuel_outs", "landed_elsewhere")

pytestmark = [pytest.mark.sitl, pytest.mark.timeout(120)]


def test_a_late_storm_replan_holds_the_drones_short_of_it_and_resumes_them(tmp_path: Path) -> None:
    mission = load_mission(ROOT / "tests" / "data" / "missions" / "storm_wall.yaml")
    controller = FleetController(mission, out_dir=tmp_path, timeout_s=100, boot_s=0.3)
    killed: list[int] = []

    def kill_the_planner(record: EventRecord) -> None:
        replanner = controller.replanner
        if record.kind == "launch" and record.drone is None and replanner is not None and replanner.pid:
            killed.append(replanner.pid)
            os.kill(replanner.pid, signal.SIGKILL)

    controller.add_listener(kill_the_planner)
    report = asyncio.run(controller.run())
    records = controller.events.records
    summary = "\n".join(f"{r.step} {r.kind} {r.drone} {r.message}" for r in records)
    assert killed, summary
    assert report.exit_code() == 0, summary
    assert {d.id: d.status for d in report.drones} == {"a": "arrived", "b": "arrived"}, summary
    assert report.referee is not None
    for key in FAILURES:
        assert report.referee[key] == 0, (key, summary)
    planner = [r.message for r in records if r.kind == "planner"]
    assert any("died" in m for m in planner) and any("running again" in m for m in planner), summary
    for drone in ("a", "b"):
        safety = [r for r in records if r.kind == "safety" and r.drone == drone]
        holds = [r for r in safety if "holding" in r.message]
        assert holds, summary
        # Held before the storm starts, at the latest one step before it would have entered it.
        assert holds[0].step < 6 and holds[0].step < holds[0].data["danger_step"], summary
        assert any("AUTO again" in r.message for r in safety), summary
    assert report.replans_by_reason.get("deviation", 0) >= 2, summary  # each replanned from its hold


def test_a_drone_with_no_route_from_its_lead_is_held_and_replanned_not_landed(tmp_path: Path) -> None:
    mission = load_mission(ROOT / "tests" / "data" / "missions" / "traffic_late.yaml")
    controller = FleetController(mission, out_dir=tmp_path, timeout_s=60, boot_s=0.3)
    report = asyncio.run(controller.run())
    records = controller.events.records
    summary = "\n".join(f"{r.step} {r.kind} {r.drone} {r.message}" for r in records)
    assert report.exit_code() == 0, summary
    assert {d.id: d.status for d in report.drones} == {"a": "arrived"}, summary
    assert report.referee is not None
    for key in (*FAILURES, "traffic_collisions"):
        assert report.referee[key] == 0, (key, summary)
    safety = [r.message for r in records if r.kind == "safety" and r.drone == "a"]
    # Held where it is, by the meeting rule (its committed route moves into the aircraft's buffer) or, when the
    # replan finds no route first, by the no-safe-route rule.
    assert any("holding" in m and ("no safe route" in m or "predicted to meet LATE1" in m) for m in safety), summary
    assert any("AUTO again" in m for m in safety), summary
    assert not any(r.kind == "failed" for r in records), summary
