"""Pilot tests of the terminal UI against the fake controller: behaviour, not layout."""

from __future__ import annotations

import asyncio

import pytest

from groundctl.tui.app import GroundctlApp
from groundctl.tui.screens.goal_dialog import GoalDialog
from groundctl.tui.screens.main_screen import MainScreen
from groundctl.tui.screens.quit_dialog import QuitDialog
from groundctl.tui.widgets.airspace_map import AirspaceMap
from groundctl.tui.widgets.fleet_table import FleetStatusTable
from groundctl.tui.widgets.header_bar import HeaderBar
from planner.world.types import Cell
from tests.groundctl.tui.fake_controller import FakeController, FakeReport
from tests.groundctl.tui.pilot_helpers import run, wait_until

SIZE = (160, 50)


def cell_text(table: FleetStatusTable, drone_id: str, column: str) -> str:
    return table.cell_text(drone_id, column).strip()


def header_text(app: GroundctlApp) -> str:
    rendered = app.main.query_one(HeaderBar).render()
    return rendered.plain


def test_drones_appear_and_progress() -> None:
    async def scenario() -> None:
        fake = FakeController(5, step_interval_s=0.02)
        app = GroundctlApp(fake)
        async with app.run_test(size=SIZE) as pilot:
            table = app.main.fleet_table
            await wait_until(pilot, lambda: table.row_count == 5, what="five rows")
            first = cell_text(table, "d1", "cell")
            await wait_until(pilot, lambda: cell_text(table, "d1", "cell") != first, what="d1 to move")
            assert fake.step >= 1
            assert "fake-fleet" in header_text(app)
            assert "links 5/5" in header_text(app)
            log = app.main.event_log
            await wait_until(pilot, lambda: log.kinds.get("arrival", 0) >= 1, what="an arrival")
            # Snapshots are coalesced: the fake publishes two per step, the screen gets at most one per tick.
            assert app.frames < fake.snapshots_published
    run(scenario())


def test_clicking_a_row_or_a_drone_on_the_map_selects_it() -> None:
    async def scenario() -> None:
        fake = FakeController(5, step_interval_s=None)
        app = GroundctlApp(fake)
        async with app.run_test(size=SIZE) as pilot:
            screen = app.main
            await wait_until(pilot, lambda: screen.fleet_table.row_count == 5, what="rows")
            assert screen.selected == "d1"
            # Row 0 of the body is the table's second line (after the header), inside the border.
            await pilot.click(FleetStatusTable, offset=(4, 1 + 1 + 2))
            await wait_until(pilot, lambda: screen.selected == "d3", what="d3 selected by a click")
            assert screen.airspace_map.selected == "d3"
            assert "d3" in screen.detail.body.render().plain  # type: ignore[union-attr]
            target = fake.drone("d4").cell
            screen.airspace_map.altitude = target.z
            await pilot.pause()
            rows = fake.size[1]
            await pilot.click(AirspaceMap, offset=(1 + 2 * target.x, 1 + rows - 1 - target.y))
            await wait_until(pilot, lambda: screen.selected == "d4", what="d4 selected on the map")
            assert screen.fleet_table.cursor_row == 3
    run(scenario())


def test_altitude_view_wind_and_follow_keys() -> None:
    async def scenario() -> None:
        fake = FakeController(5, step_interval_s=None)
        app = GroundctlApp(fake)
        async with app.run_test(size=SIZE) as pilot:
            screen = app.main
            amap = screen.airspace_map
            await wait_until(pilot, lambda: amap.snapshot is not None, what="the map")
            assert amap.altitude == 0
            await pilot.press("plus", "plus", "equals_sign")
            assert amap.altitude == 3
            await pilot.press("minus")
            assert amap.altitude == 2
            await pilot.press(*["minus"] * 5)
            assert amap.altitude == 0  # clamped at the ground
            amap.altitude = 40
            assert amap.altitude == 29  # clamped at the top of the grid
            assert "z=29/29" in str(amap.border_title)
            await pilot.press("v")
            assert amap.view == "top"
            await pilot.press("v", "v")
            assert amap.view == "side"
            await pilot.press("v")
            assert amap.view == "slice"
            await pilot.press("w")
            assert amap.show_wind
            await pilot.press("f")
            z = fake.drone("d1").cell.z
            assert screen.follow and amap.altitude == z
            fake.advance()
            await wait_until(pilot, lambda: screen.snapshot is not None and screen.snapshot.step == 1,
                             what="step 1")
            assert amap.altitude == fake.drone("d1").cell.z
            await pilot.press("plus")
            assert not screen.follow  # a manual change stops following
    run(scenario())


def test_goal_reassignment_through_the_dialog() -> None:
    async def scenario() -> None:
        fake = FakeController(5, step_interval_s=None)
        app = GroundctlApp(fake)
        async with app.run_test(size=SIZE) as pilot:
            screen = app.main
            await wait_until(pilot, lambda: screen.fleet_table.row_count == 5, what="rows")
            screen.selected = "d2"
            await pilot.press("g")
            await wait_until(pilot, lambda: isinstance(app.screen, GoalDialog), what="the goal dialog")
            dialog = app.screen
            assert isinstance(dialog, GoalDialog)
            dialog.input.value = ""
            await pilot.press(*"99,0,0", "enter")
            assert isinstance(app.screen, GoalDialog)
            assert "outside the grid" in str(dialog.error.render())
            obstacle = sorted(fake.obstacles)[0]
            dialog.input.value = f"{obstacle.x},{obstacle.y},{obstacle.z}"
            await pilot.press("enter")
            assert isinstance(app.screen, GoalDialog)
            assert "obstacle" in str(dialog.error.render())
            assert not any(c[0] == "reassign_goal" for c in fake.commands)  # checked locally first
            new_goal = Cell(28, 1, 5)
            dialog.input.value = "28, 1, 5"
            await pilot.press("enter")
            await wait_until(pilot, lambda: isinstance(app.screen, MainScreen), what="the dialog to close")
            assert fake.commands[-1] == ("reassign_goal", "d2", new_goal)
            await wait_until(pilot, lambda: cell_text(screen.fleet_table, "d2", "goal") == "28,1,5",
                             what="the new goal in the table")
            assert cell_text(screen.fleet_table, "d2", "replans") == "1"
            await wait_until(pilot, lambda: screen.event_log.kinds.get("replan", 0) >= 1,
                             what="the replan event")
            # Escape cancels without a command.
            count = len(fake.commands)
            await pilot.press("g")
            await wait_until(pilot, lambda: isinstance(app.screen, GoalDialog), what="the dialog again")
            await pilot.press("escape")
            await wait_until(pilot, lambda: isinstance(app.screen, MainScreen), what="cancel")
            assert len(fake.commands) == count
    run(scenario())


def test_pause_and_resume() -> None:
    async def scenario() -> None:
        fake = FakeController(5, step_interval_s=0.02)
        app = GroundctlApp(fake)
        async with app.run_test(size=SIZE) as pilot:
            await wait_until(pilot, lambda: fake.step >= 2, what="flight")
            await pilot.press("space")
            assert fake.commands == [("pause",)]
            await wait_until(pilot, lambda: "PAUSED" in header_text(app), what="PAUSED in the header")
            held = fake.step
            await pilot.pause(0.2)
            assert fake.step == held
            assert cell_text(app.main.fleet_table, "d1", "state") in ("holding", "landed")
            await pilot.press("space")
            assert fake.commands == [("pause",), ("resume",)]
            await wait_until(pilot, lambda: fake.step > held, what="the fleet to continue")
            await wait_until(pilot, lambda: "PAUSED" not in header_text(app), what="the header")
    run(scenario())


def test_replan_all_land_and_link_loss() -> None:
    async def scenario() -> None:
        fake = FakeController(5, step_interval_s=None)
        app = GroundctlApp(fake)
        async with app.run_test(size=SIZE) as pilot:
            screen = app.main
            await wait_until(pilot, lambda: screen.fleet_table.row_count == 5, what="rows")
            await pilot.press("r")
            assert ("replan_all",) in fake.commands
            await wait_until(pilot, lambda: screen.event_log.kinds.get("replan", 0) == 5, what="5 replans")
            await pilot.press("l")
            assert fake.commands[-1] == ("land", "d1")
            fake.advance()
            await wait_until(pilot, lambda: cell_text(screen.fleet_table, "d1", "state") == "landed",
                             what="d1 landed")
            fake.set_link("d3", False)
            await wait_until(pilot, lambda: cell_text(screen.fleet_table, "d3", "link") == "LOST",
                             what="LOST")
            assert "links 4/5" in header_text(app)
            assert screen.event_log.kinds.get("link-lost") == 1
    run(scenario())


@pytest.mark.parametrize(("key", "land_all"), [("l", True), ("k", False)])
def test_quit_asks_whether_to_land_or_leave(key: str, land_all: bool) -> None:
    async def scenario() -> None:
        fake = FakeController(5, step_interval_s=None)  # a flight that lasts until shut down
        app = GroundctlApp(fake)
        async with app.run_test(size=SIZE) as pilot:
            await wait_until(pilot, lambda: app.frames >= 1, what="the first frame")
            await pilot.press("q")
            await wait_until(pilot, lambda: isinstance(app.screen, QuitDialog), what="the quit dialog")
            await pilot.press("escape")
            await wait_until(pilot, lambda: isinstance(app.screen, MainScreen), what="cancel")
            assert not any(c[0] == "shutdown" for c in fake.commands)
            await pilot.press("ctrl+c")  # in raw mode Ctrl-C is a key: it asks too
            await wait_until(pilot, lambda: isinstance(app.screen, QuitDialog), what="the quit dialog")
            await pilot.press(key)
            await wait_until(pilot, lambda: app._exit, what="the app to exit")  # noqa: SLF001
        assert ("shutdown", land_all) in fake.commands
        assert app.quit_choice == ("land" if land_all else "leave")
        # The fake reports a cut-short flight as a failure; the app exits with the report's code.
        assert app.return_code == 1
    run(scenario())


def test_after_the_flight_q_exits_with_the_reports_code() -> None:
    async def scenario() -> None:
        fake = FakeController(3, size=(6, 6, 4), step_interval_s=0.01)
        app = GroundctlApp(fake)
        async with app.run_test(size=SIZE) as pilot:
            await wait_until(pilot, lambda: app.flight_done, what="the flight to finish")
            await wait_until(pilot, lambda: "FINISHED" in header_text(app), what="FINISHED")
            await pilot.press("q")
            await wait_until(pilot, lambda: app._exit, what="exit")  # noqa: SLF001
        assert app.return_code == 0
        assert not any(c[0] == "shutdown" for c in fake.commands)
    run(scenario())


class FailingController(FakeController):
    async def run(self) -> FakeReport:  # type: ignore[override]
        await asyncio.sleep(0.05)
        raise RuntimeError("link layer exploded")


def test_a_controller_failure_is_shown_and_exits_1() -> None:
    async def scenario() -> None:
        app = GroundctlApp(FailingController(3, step_interval_s=None))
        async with app.run_test(size=SIZE) as pilot:
            await wait_until(pilot, lambda: app.flight_done, what="the failure")
            log = app.main.event_log
            await wait_until(pilot, lambda: log.kinds.get("error", 0) == 1, what="the error line")
            assert any("link layer exploded" in line for line in log.lines_text())
            assert "FINISHED (exit 1)" in header_text(app)
            await pilot.press("q")
            await wait_until(pilot, lambda: app._exit, what="exit")  # noqa: SLF001
        assert app.return_code == 1
    run(scenario())


def test_the_flight_ending_under_the_quit_dialog_still_exits() -> None:
    async def scenario() -> None:
        fake = FakeController(3, step_interval_s=None)
        app = GroundctlApp(fake)
        async with app.run_test(size=SIZE) as pilot:
            await wait_until(pilot, lambda: app.frames >= 1, what="the first frame")
            await pilot.press("q")
            await wait_until(pilot, lambda: isinstance(app.screen, QuitDialog), what="the quit dialog")
            fake.advance(40)  # everybody lands while the operator reads the dialog
            await wait_until(pilot, lambda: app.flight_done, what="the flight to end")
            await pilot.press("k")
            await wait_until(pilot, lambda: app._exit, what="exit")  # noqa: SLF001
        assert app.return_code == 0
        assert not any(c[0] == "shutdown" for c in fake.commands)
    run(scenario())


class SpawningController(FakeController):
    """Starts a worker process the way FleetController starts its planner process (spawn context)."""

    async def run(self) -> FakeReport:  # type: ignore[override]
        import multiprocessing
        from concurrent.futures import ProcessPoolExecutor

        with ProcessPoolExecutor(1, mp_context=multiprocessing.get_context("spawn")) as pool:
            self.child_result = await asyncio.get_running_loop().run_in_executor(pool, abs, -7)
        return FakeReport(exit_code=0, steps=0)


def test_the_controller_can_spawn_processes_inside_the_app() -> None:
    """Inside a running app stderr is Textual's capture (fileno -1); without the app's preparation the
    first spawn fails with "bad value(s) in fds_to_keep"."""
    async def scenario() -> None:
        fake = SpawningController(2, step_interval_s=None)
        app = GroundctlApp(fake)
        async with app.run_test(size=SIZE) as pilot:
            await wait_until(pilot, lambda: app.flight_done, 30, "the controller's run")
        assert fake.child_result == 7
        assert app.flight_exit_code == 0
    run(scenario())


def test_wire_strings_reach_the_screen_with_their_control_characters_escaped() -> None:
    from tests.groundctl.tui.fake_controller import with_drone

    async def scenario() -> None:
        fake = FakeController(5, step_interval_s=None)
        app = GroundctlApp(fake)
        async with app.run_test(size=SIZE) as pilot:
            screen = app.main
            await wait_until(pilot, lambda: screen.fleet_table.row_count == 5, what="rows")
            fake._emit("airspace", "d1", "Obstacle at \x1b[2J\x07 holding")  # a spoofed STATUSTEXT
            app._on_snapshot(with_drone(fake.snapshot(), "d1", last_telemetry="ADSB \x1b]0;owned\x07"))
            log = screen.event_log
            await wait_until(pilot, lambda: any("Obstacle" in line for line in log.lines_text()), what="the event")
            await wait_until(pilot, lambda: "ADSB" in screen.detail.body.render().plain,  # type: ignore[union-attr]
                             what="the detail panel")
            shown = "\n".join(log.lines_text()) + screen.detail.body.render().plain  # type: ignore[union-attr]
            assert "Obstacle at \\x1b[2J\\x07 holding" in shown and "ADSB \\x1b]0;owned\\x07" in shown
            assert not any(c in shown for c in "\x1b\x07")
    run(scenario())
