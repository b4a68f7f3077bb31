"""Controller helpers without a network: route merging, item numbering, divergence, headless output, CLI input."""

from __future__ import annotations

import io
from pathlib import Path

import pytest
from click.testing import CliRunner

from groundctl.cli import groundctl
from groundctl.fleet_state import AirspaceView, DroneView, EventRecord, FleetSnapshot
from groundctl.headless import HeadlessPrinter, format_event, format_progress
from groundctl.mission_client import route_to_items
from groundctl.vehicle_runtime import divergence_step, merge_route, seq_for_step
from planner.world.grid import Frame
from planner.world.route import Route, RouteStep
from planner.world.types import WAIT, Cell

ROOT = Path(__file__).resolve().parents[2]


def route(start_step: int, cells: list[tuple[int, int, int]], fuel0: float = 20.0) -> Route:
    return Route(tuple(RouteStep(start_step + i, Cell(*c), fuel0 - i, None if i == 0 else (1, 0, 0))
                       for i, c in enumerate(cells)))


def test_merge_keeps_item_numbering_from_the_original_start() -> None:
    old = route(2, [(0, 0, 1), (1, 0, 1), (2, 0, 1), (3, 0, 1), (4, 0, 1)])
    new = route(4, [(2, 0, 1), (2, 1, 1), (3, 1, 1)], fuel0=18.0)
    merged = merge_route(old, None, new)
    assert [s.step for s in merged.steps] == [2, 3, 4, 5, 6]
    assert [tuple(s.cell) for s in merged.steps] == [(0, 0, 1), (1, 0, 1), (2, 0, 1), (2, 1, 1), (3, 1, 1)]
    items = route_to_items(merged, Frame())
    # item seq = route step index + 1: the vehicle flying towards step 5 flies towards item 4
    assert seq_for_step(merged, 5, len(items)) == 4
    assert items[4].command == 16 and items[-1].command == 21  # waypoint, then NAV_LAND
    assert seq_for_step(merged, 0, len(items)) == 1  # before its start: the takeoff item
    assert seq_for_step(merged, 50, len(items)) == len(items) - 1  # past its end: LAND


def test_merge_with_a_predicted_prefix_after_a_deviation() -> None:
    old = route(0, [(0, 0, 1), (1, 0, 1), (2, 0, 1), (3, 0, 1)])
    observed = RouteStep(1, Cell(1, 1, 1), 19.0)
    hold = RouteStep(2, Cell(1, 1, 1), 18.0, WAIT, (0, 0, 0), 1.0)
    new = Route((RouteStep(2, Cell(1, 1, 1), 18.0), RouteStep(3, Cell(2, 0, 1), 17.0, (1, -1, 0))))
    merged = merge_route(old, [observed, hold], new)
    assert [(s.step, tuple(s.cell)) for s in merged.steps] == [(0, (0, 0, 1)), (1, (1, 1, 1)), (2, (1, 1, 1)),
                                                               (3, (2, 0, 1))]
    assert merged.steps[2].action == WAIT  # uploaded as a hold item: the vehicle holds, it does not skip
    items = route_to_items(merged, Frame(), step_s=1.0)
    assert items[3].param1 == 1.0


def test_merge_falls_back_to_the_new_route_when_it_starts_earlier() -> None:
    old = route(5, [(0, 0, 1), (1, 0, 1)])
    new = route(3, [(0, 0, 1), (1, 0, 1), (2, 0, 1)])
    assert merge_route(old, None, new) is new
    assert merge_route(None, None, new) is new


def test_divergence_step() -> None:
    old = route(0, [(0, 0, 1), (1, 0, 1), (2, 0, 1), (3, 0, 1)])
    assert divergence_step(old, old) is None
    new = route(0, [(0, 0, 1), (1, 0, 1), (2, 1, 1), (3, 1, 1)])
    assert divergence_step(old, new) == 2
    shorter = route(0, [(0, 0, 1), (1, 0, 1), (2, 0, 1)])
    assert divergence_step(old, shorter) == 3


def snapshot(paused: bool = False) -> FleetSnapshot:
    airspace = AirspaceView((4, 4, 4), frozenset(), frozenset(), frozenset(), frozenset(), frozenset(), (), {})
    drones = (DroneView("d1", "flying", Cell(1, 1, 1), Cell(3, 3, 1), 12.0, 20.0, Cell(2, 2, 1), 2, 1, True),
              DroneView("d2", "landed", None, Cell(0, 3, 1), 9.0, 20.0, None, None, 0, False))
    return FleetSnapshot("m", 7, 7.0, 1, 1, 2, paused, False, drones, airspace)


def test_headless_lines() -> None:
    assert format_event(EventRecord(12, "replan", "d3", "wind: 14 steps")) == \
        "[step   12] replan        d3     wind: 14 steps"
    line = format_progress(snapshot(paused=True))
    assert "step    7" in line and "flying 1 landed 1" in line and "links 1/2" in line
    assert "replans 1" in line and line.endswith("PAUSED")


def test_headless_printer_tty_redraws_and_pipe_throttles() -> None:
    tty = io.StringIO()
    printer = HeadlessPrinter(tty, tty=True)
    printer.on_snapshot(snapshot())
    printer.on_event(EventRecord(7, "arrival", "d2", "landed at its goal"))
    printer.close()
    text = tty.getvalue()
    assert text.count("\r\x1b[2K") == 2 and "[step    7] arrival" in text and text.endswith("\n")
    now = [0.0]
    pipe = io.StringIO()
    printer = HeadlessPrinter(pipe, tty=False, period_s=2.0, clock=lambda: now[0])
    printer.on_snapshot(snapshot())
    now[0] = 1.0
    printer.on_snapshot(snapshot())  # too soon: not printed
    now[0] = 2.5
    printer.on_snapshot(snapshot())
    assert pipe.getvalue().count("progress: ") == 2 and "\r" not in pipe.getvalue()


@pytest.mark.parametrize("args,needle", [
    (["missing.yaml"], "no such mission file"),
    ([str(ROOT / "missions" / "fleet5.yaml"), "--rate", "0"], "--rate must be within 0.01..1000"),
    ([str(ROOT / "missions" / "fleet5.yaml"), "--loss", "1.5"], "--loss must be in [0, 1)"),
    ([str(ROOT / "missions" / "fleet5.yaml"), "--lead", "-1"], "--lead must be >= 0"),
    ([str(ROOT / "missions" / "fleet5.yaml"), "--kill", "zz@3"], "--kill 'zz@3'"),
    ([str(ROOT / "tests" / "data" / "missions" / "bad_enum.yaml")], "bad_enum.yaml:"),
])
def test_fly_bad_input_is_one_line_and_exit_2(args: list[str], needle: str) -> None:
    result = CliRunner().invoke(groundctl, ["fly", *args, "--headless"])
    assert result.exit_code == 2
    lines = [ln for ln in result.output.splitlines() if ln.strip()]
    assert len(lines) == 1 and needle in lines[0], result.output


@pytest.mark.parametrize(("fuel", "deviating", "state", "lands"), [
    (1.5, True, "flying", True),     # off its plan, nearly dry, no new route: land where it is
    (1.5, False, "flying", False),   # on its plan (a planned low tank near a station is fine)
    (5.0, True, "flying", False),    # enough fuel to wait for the replan
    (1.5, True, "landing", False),   # already landing
])
def test_a_drone_off_its_plan_with_a_dry_tank_lands_instead_of_falling(fuel: float, deviating: bool, state: str,
                                                                        lands: bool) -> None:
    from groundctl.drone_life import Phase
    from tests.groundctl.flight_harness import flight, straight

    f = flight({"d1": straight(0, [(x, 0, 1) for x in range(8)])})
    drone = f.drone("d1")
    drone.track.record(3, Cell(1, 1, 1), fuel)
    if deviating:
        drone.replan_from(RouteStep(3, Cell(1, 1, 1), fuel))
    if state == "landing":
        drone.life.to(Phase.LANDING)
    f.core.watch._land_before_fuel_out(drone)
    f.run(f.state.take())
    assert f.effects == (["land d1"] if lands else [])
