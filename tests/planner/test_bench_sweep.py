"""benchmarks.fleet's sweep prints each point's plan time and its growth over the previous point."""

from __future__ import annotations

import re

import pytest

from benchmarks.fleet import scale_case
from benchmarks.fleet_sweep import _growth, sweep


def test_growth_is_the_log_log_slope() -> None:
    assert _growth(None, 10, 1.0) == "first point"
    assert _growth((10, 1.0), 20, 4.0) == "x4.00 for x2.00: slope 2.00"


def test_sweep_prints_every_point_with_its_growth(capsys: pytest.CaptureFixture[str]) -> None:
    sweep(scale_case, [4, 8], (16, 16, 16), [14, 16], 4, seed=3, calm=True)
    out = capsys.readouterr().out
    assert re.search(r"^    4 drones: .* \(4 reached, 0 parked, 0 infeasible, valid\); first point$", out, re.M)
    assert re.search(r"^    8 drones: .*; x[\d.]+ for x2\.00: slope -?[\d.]+$", out, re.M)
    assert re.search(r"^ 16\^3 =    4096 cells: .*; x[\d.]+ for x1\.49: slope -?[\d.]+$", out, re.M)
