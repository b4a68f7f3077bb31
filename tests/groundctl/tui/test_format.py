"""Formatting helpers, without an app."""

from __future__ import annotations

import pytest

from groundctl.fleet_state import EventRecord
from groundctl.tui import format as fmt
from planner.world.types import Cell


@pytest.mark.parametrize(("text", "cell"), [
    ("1,2,3", Cell(1, 2, 3)),
    (" 4 5 6 ", Cell(4, 5, 6)),
    ("(7, 8, 9)", Cell(7, 8, 9)),
    ("0,0,29", Cell(0, 0, 29)),
])
def test_parse_cell_accepts_what_an_operator_types(text: str, cell: Cell) -> None:
    assert fmt.parse_cell(text, (30, 30, 30)) == cell


@pytest.mark.parametrize(("text", "fragment"), [
    ("1,2", "not a cell"),
    ("a,b,c", "not a cell"),
    ("", "not a cell"),
    ("30,0,0", "x=30 is outside the grid (0..29)"),
    ("0,-1,0", "y=-1 is outside"),
    ("0,0,10", "z=10 is outside the grid (0..9)"),
])
def test_parse_cell_rejects_with_a_one_line_reason(text: str, fragment: str) -> None:
    with pytest.raises(ValueError) as info:
        fmt.parse_cell(text, (30, 30, 10))
    assert fragment in str(info.value)
    assert "\n" not in str(info.value)


def test_fmt_cell_and_unknowns() -> None:
    assert fmt.fmt_cell(Cell(1, 22, 3)) == "1,22,3"
    assert fmt.fmt_cell(None) == fmt.NONE_TEXT
    assert fmt.fmt_eta(None) == fmt.NONE_TEXT
    assert fmt.fmt_eta(7) == "7"
    assert fmt.fmt_fuel(None) == fmt.NONE_TEXT
    assert fmt.fmt_fuel(12.345) == "12.3"


@pytest.mark.parametrize(("seconds", "text"), [
    (0.0, "00:00.0"), (61.25, "01:01.2"), (3723.5, "1:02:03.5"), (-3.0, "00:00.0"),
])
def test_mission_time(seconds: float, text: str) -> None:
    assert fmt.fmt_mission_time(seconds) == text


@pytest.mark.parametrize(("fuel", "bar"), [
    (20.0, "████"), (10.0, "██░░"), (0.0, "░░░░"), (None, "░░░░"), (25.0, "████"), (12.5, "██▌░"),
])
def test_fuel_bar_is_exactly_as_wide_as_asked(fuel: float | None, bar: str) -> None:
    assert fmt.fuel_bar(fuel, 20.0, 4) == bar
    assert len(fmt.fuel_bar(fuel, 20.0, 11)) == 11


def test_fuel_style_thresholds() -> None:
    assert fmt.fuel_style(20, 20) == "green"
    assert fmt.fuel_style(9, 20) == "yellow"
    assert fmt.fuel_style(4, 20) == "bold red"
    assert fmt.fuel_style(None, 20) == "dim"
    assert fmt.fuel_fraction(5, 0) is None


def test_sparkline_scales_to_the_tank_and_keeps_the_tail() -> None:
    assert fmt.sparkline([0, 10, 20], 10, top=20) == "▁▅█"
    assert fmt.sparkline([20] * 5 + [0], 3, top=20) == "██▁"
    assert fmt.sparkline([], 5) == ""


@pytest.mark.parametrize(("wind", "glyph"), [
    ((1, 0, 0), "→"), ((-1, 1, 1), "↖"), ((0, -1, 0), "↓"),
    ((0, 0, 1), "⊙"), ((0, 0, -1), "⊗"), ((0, 0, 0), " "),
])
def test_wind_arrow(wind: tuple[int, int, int], glyph: str) -> None:
    assert fmt.wind_arrow(wind) == glyph


def test_drone_glyph_is_two_characters() -> None:
    assert fmt.drone_glyph("d7") == "d7"
    assert fmt.drone_glyph("d42") == "42"
    assert fmt.drone_glyph("x") == " x"


def test_event_line_and_route() -> None:
    line = fmt.fmt_event(EventRecord(step=12, kind="replan", drone="d3", message="storm ahead"))
    assert line.startswith("[  12] replan")
    assert "d3" in line and line.endswith("storm ahead")
    assert "fleet" in fmt.fmt_event(EventRecord(step=0, kind="plan", drone=None, message="x"))
    assert fmt.event_style("conflict") == "bold red"
    assert fmt.fmt_route([Cell(0, 0, 0), Cell(1, 0, 0), Cell(2, 0, 0)], 2) == "0,0,0 → 1,0,0 … (+1)"
    assert fmt.fmt_route([], 3) == fmt.NONE_TEXT
    waits = [Cell(1, 1, 1)] * 3 + [Cell(2, 1, 1), Cell(3, 1, 1), Cell(3, 1, 1)]
    assert fmt.fmt_route(waits, 2) == "1,1,1 ×3 → 2,1,1 … (+2)"
