"""The step loop's lag: the report counts every step of a pass from its beginning; the guard's margin keeps its
own measure (how far into the step in progress the pass came)."""

from __future__ import annotations

from pathlib import Path

import pytest

from groundctl.controller import FleetController
from groundctl.missionclock import TelemetryClock
from planner.missionfile.loader import load_mission
from tests.groundctl.fakes import FakeClock

ROOT = Path(__file__).resolve().parents[2]


def test_a_pass_that_processes_a_burst_counts_each_steps_lag(tmp_path: Path) -> None:
    wall = FakeClock()
    mission = load_mission(ROOT / "missions" / "fleet5.yaml")
    clock = TelemetryClock(step_s=mission.options.step_s, rate=10.0, clock=wall)
    ctl = FleetController(mission, out_dir=tmp_path, rate=10.0, clock=wall, mission_clock=clock)
    clock.set_t0(0)
    clock.observe(int(5.4 * mission.options.step_s * 1000))  # 0.4 into step 5: 40 ms of a 100 ms step
    ctl._record_lag(3, 5)  # steps 3 to 5 processed in this pass (the loop fell behind)
    assert ctl.step_lag_ms == pytest.approx([240.0, 140.0, 40.0])
    assert ctl.core.state.lag_ms == pytest.approx([40.0])
    assert ctl.loop_figures()["lag_p50_ms"] == pytest.approx(140.0)
