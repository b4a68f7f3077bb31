"""Pilot tests of the terminal UI driving the real FleetController on the bundled emulator (loopback UDP).

One flight of fleet5 at a fast rate, steered through the UI: drones appear and progress, a click selects,
the altitude keys move the slice, a goal is reassigned through the dialog (the controller replans and the
table shows the new goal), the fleet is paused and resumed; then the flight ends and q exits with the
report's code, having written the same flight.tlog, events.jsonl and report.json as headless mode.
"""

from __future__ import annotations

import json
from itertools import product
from pathlib import Path

import pytest

from groundctl.controller import FleetController
from groundctl.tui.app import GroundctlApp
from groundctl.tui.screens.goal_dialog import GoalDialog
from groundctl.tui.screens.main_screen import MainScreen
from groundctl.tui.widgets.fleet_table import FleetStatusTable
from groundctl.tui.widgets.header_bar import HeaderBar
from planner.missionfile.loader import load_mission
from planner.missionfile.model import Mission
from planner.world.types import Cell
from tests.groundctl.tui.pilot_helpers import run, wait_until

REPO = Path(__file__).resolve().parents[3]
RATE = 4.0
"""Steps per second: fast enough to keep the test short, slow enough to pause and reassign mid-flight."""
SIZE = (160, 50)

pytestmark = pytest.mark.sitl


def free_goal_near(mission: Mission, goal: Cell, taken: set[Cell]) -> Cell:
    """An open cell next to ``goal`` that no drone has as its goal."""
    world = mission.world
    offsets = sorted(product((-1, 0, 1), repeat=3), key=lambda d: (abs(d[0]) + abs(d[1]) + abs(d[2]), d))
    for dx, dy, dz in offsets[1:]:
        cell = Cell(goal.x + dx, goal.y + dy, goal.z + dz)
        if world.in_bounds(cell) and world.is_open(cell, 0) and cell not in taken:
            return cell
    raise AssertionError(f"no free cell next to {goal}")


def header_text(app: GroundctlApp) -> str:
    return app.main.query_one(HeaderBar).render().plain


def test_fleet5_flown_and_steered_through_the_ui(tmp_path: Path) -> None:
    mission = load_mission(REPO / "missions" / "fleet5.yaml")
    controller = FleetController(mission, out_dir=tmp_path, rate=RATE, timeout_s=120)

    async def scenario() -> None:
        app = GroundctlApp(controller)
        async with app.run_test(size=SIZE) as pilot:
            screen = app.main
            table = screen.fleet_table
            await wait_until(pilot, lambda: table.row_count == 5, 60, "five drones in the table")
            await wait_until(pilot, lambda: screen.snapshot is not None and screen.snapshot.step >= 1, 30,
                             "the first steps")
            assert "fleet5" in header_text(app)

            # Goal reassignment through the dialog: the controller replans and the table shows the new goal.
            # The drone with the longest way to go, so it is still flying when the dialog is submitted.
            target = max(screen.snapshot.drones, key=lambda d: d.eta_steps or 0).id
            screen.selected = target
            goals = {Cell(*d.goal) for d in mission.drones}
            old_goal = Cell(*next(d.goal for d in mission.drones if d.id == target))
            new_goal = free_goal_near(mission, old_goal, goals)
            await pilot.press("g")
            await wait_until(pilot, lambda: isinstance(app.screen, GoalDialog), 5, "the goal dialog")
            dialog = app.screen
            assert isinstance(dialog, GoalDialog)
            dialog.input.value = f"{new_goal.x},{new_goal.y},{new_goal.z}"
            await pilot.press("enter")
            await pilot.pause(0.2)
            assert isinstance(app.screen, MainScreen), f"dialog still open: {dialog.error.render()}"
            shown = f"{new_goal.x},{new_goal.y},{new_goal.z}"
            await wait_until(pilot, lambda: table.cell_text(target, "goal").strip() == shown, 30,
                             f"{target}'s new goal {shown} in the table")

            # Selection by a click on the third row.
            await pilot.click(FleetStatusTable, offset=(4, 1 + 1 + 2))
            await wait_until(pilot, lambda: screen.selected == "d3", 5, "d3 selected by a click")

            # Altitude keys move the slice.
            amap = screen.airspace_map
            before = amap.altitude
            await pilot.press("plus", "plus")
            assert amap.altitude == before + 2
            await pilot.press("minus")
            assert amap.altitude == before + 1

            # Pause: the header says so; resume: the fleet continues.
            await pilot.press("space")
            await wait_until(pilot, lambda: "PAUSED" in header_text(app), 10, "PAUSED")
            await pilot.press("space")
            await wait_until(pilot, lambda: "PAUSED" not in header_text(app), 10, "resumed")

            await wait_until(pilot, lambda: app.flight_done, 120, "the flight to end")
            # The last events reach the screen as a message after the flight ends: wait for them to be shown.
            arrivals = sum(r.kind == "arrival" for r in controller.events.records)
            await wait_until(pilot, lambda: screen.event_log.kinds.get("arrival", 0) >= arrivals, 10,
                             "every arrival on screen")
            assert "FINISHED" in header_text(app)
            arrivals_on_screen = screen.event_log.kinds.get("arrival", 0)
            await pilot.press("q")
            await wait_until(pilot, lambda: app._exit, 10, "exit")  # noqa: SLF001
        report = json.loads((tmp_path / "report.json").read_text())
        assert app.return_code == report["exit_code"]
        assert app.return_code == 0, (report.get("referee"), [(d.get("id"), d.get("status")) for d in report["drones"]])
        assert (tmp_path / "flight.tlog").stat().st_size > 0
        events = [json.loads(line) for line in (tmp_path / "events.jsonl").read_text().splitlines()]
        kinds = {e["kind"] for e in events}
        assert {"arrival", "operator"} <= kinds
        assert any(e["kind"] == "replan" and e.get("drone") == target for e in events)
        # The event log on screen showed the same arrivals as the file.
        assert arrivals_on_screen == sum(e["kind"] == "arrival" for e in events) > 0

    run(scenario())
