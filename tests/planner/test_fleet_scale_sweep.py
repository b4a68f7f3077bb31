"""benchmarks.fleet's scale sweep: each point's figures, and a point past its timeout reported as no result."""

from __future__ import annotations

import re

import pytest

from benchmarks.fleet import parse_command_line, parse_points
from benchmarks.fleet_scale import Point, format_figures, growth, measure, run_point


def test_a_point_reports_its_figures() -> None:
    point = Point(6, (14, 14, 8))
    figures = measure(point, seed=3, calm=False, cost_to_go=False)
    assert figures.reached + figures.parked + figures.infeasible == 6
    assert figures.valid and figures.expansions > 0 and figures.ratio >= 1.0
    assert figures.rss_mb >= figures.rss_before_mb > 0
    line = format_figures(point, figures)
    assert re.fullmatch(r"\s+6 drones on\s+14x14x8: +[\d.]+ s, +[\d.]+ ms a drone, +\d+ expansions, peak RSS +\d+ MB "
                        r"\(before the plan \d+\), \d+ reached / \d+ parked / \d+ infeasible, ratio [\d.]+, valid, "
                        r"\d+ restarts, slowest drone [\d.]+ s", line)


def test_a_point_past_its_timeout_is_no_result() -> None:
    assert run_point(Point(6, (14, 14, 8)), 3, False, False, 0.05) == (
        "    6 drones on    14x14x8: no result in 0.05 s", None)


def test_sweep_points_are_read_and_a_bad_one_is_a_usage_error(capsys: pytest.CaptureFixture[str]) -> None:
    assert parse_points("10@64x64x32, 100@100x100x30") == [Point(10, (64, 64, 32)), Point(100, (100, 100, 30))]
    with pytest.raises(SystemExit) as stopped:
        parse_command_line(["--cases", "scale-sweep", "--sweep-points", "10@64x64"])
    assert stopped.value.code == 2
    assert "'10@64x64' is not DRONES@XxYxZ" in capsys.readouterr().err


def test_growth_is_the_log_log_slope_within_a_half() -> None:
    on_64 = Point(10, (64, 64, 32))
    assert growth(None, on_64, 1.0) == "first point"
    assert growth((on_64, 1.0), Point(20, (64, 64, 32)), 4.0) == "x4.00 for x2.00: slope 2.00"
    assert growth((Point(100, (30, 30, 30)), 2.0), Point(100, (60, 30, 30)), 2.0) == "x1.00 for x2.00: slope 0.00"
    assert growth((Point(1000, (64, 64, 32)), 9.0), Point(100, (30, 30, 30)), 1.0) == "first point"
