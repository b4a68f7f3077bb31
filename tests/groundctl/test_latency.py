"""300 ms one-way latency at 10 steps/s: the launch and the protocol timeouts follow the measured round trip
(TIMESYNC), and fleet5 flies with no fuel-out (marked sitl)."""

from __future__ import annotations

import asyncio
from pathlib import Path

import pytest

from groundctl.controller import FleetController
from groundctl.supervisor import supervise
from planner.missionfile.loader import load_mission

ROOT = Path(__file__).resolve().parents[2]
pytestmark = [pytest.mark.sitl, pytest.mark.slow, pytest.mark.alone, pytest.mark.timeout(300)]


def test_fleet5_at_300_ms_latency_each_way(tmp_path: Path) -> None:
    mission = load_mission(ROOT / "missions" / "fleet5.yaml")
    ctl = FleetController(mission, out_dir=tmp_path, rate=10.0, timeout_s=240, boot_s=0.3,
                          emulator_args=("--latency-ms", "300"))
    report = asyncio.run(supervise(ctl, handle_signals=False))
    rtts = [d.link.rtt_s for d in ctl.drones.values()]
    assert report.referee is not None
    print(f"300 ms latency: measured round trips {[round(r or 0, 3) for r in rtts]} s; verdict {report.verdict()}; "
          f"fuel-outs {report.referee['fuel_outs']}, arrivals {report.referee['arrivals']}; "
          f"deviations {report.events['deviation']}, replans {report.events['replan']}, "
          f"{report.wall_time_s:.1f} s of flight, last step {report.final_step}")
    assert all(r is not None and 0.6 <= r < 0.8 for r in rtts), rtts
    assert report.referee["fuel_outs"] == 0
    assert report.exit_code() == 0, report.verdict()
