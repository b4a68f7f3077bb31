"""The emulator stopped (SIGSTOP) for 5 s in the dynamic scenario, then continued: every drone still ends at
its goal or parked, with a clean referee (marked sitl).

While the emulator is stopped the station hears nothing; on SIGCONT the emulator runs the missed steps at once,
so the drones come back where the true wind (an unannounced crosswind from step 8) has taken them.
"""

from __future__ import annotations

import asyncio
import os
import signal
import time
from pathlib import Path

import pytest

from groundctl.controller import FleetController
from groundctl.supervisor import supervise
from planner.missionfile.loader import load_mission
from tests.groundctl.test_controller_e2e import assert_clean_referee

ROOT = Path(__file__).resolve().parents[2]
STALL_AT_STEP = 8
STALL_S = 5.0

pytestmark = [pytest.mark.sitl, pytest.mark.slow, pytest.mark.alone, pytest.mark.timeout(240)]


def test_a_5_s_stall_of_the_emulator_in_the_dynamic_scenario(tmp_path: Path) -> None:
    mission = load_mission(ROOT / "missions" / "dynamic.yaml")
    ctl = FleetController(mission, out_dir=tmp_path, timeout_s=200, boot_s=0.3)
    stalled: list[tuple[int, int]] = []

    async def stall() -> None:
        while ctl.step < STALL_AT_STEP:
            await asyncio.sleep(0.05)
        pid = ctl._emulator.process.pid  # type: ignore[union-attr]
        began, at_step = time.monotonic(), ctl.step
        os.kill(pid, signal.SIGSTOP)
        try:
            await asyncio.sleep(STALL_S - (time.monotonic() - began))
        finally:
            os.kill(pid, signal.SIGCONT)
        stalled.append((at_step, ctl.step))

    async def fly():  # type: ignore[no-untyped-def]
        staller = asyncio.create_task(stall())
        try:
            return await supervise(ctl, handle_signals=False)
        finally:
            staller.cancel()

    report = asyncio.run(fly())
    summary = "\n".join(f"{r.step} {r.kind} {r.drone} {r.message}" for r in ctl.events.records)
    print(f"stalled {STALL_S} s from step {stalled[0][0] if stalled else '-'}; verdict {report.verdict()}; "
          f"statuses {[d.status for d in report.drones]}; replans {dict(report.replans_by_reason)}")
    assert stalled, "the flight ended before the stall"
    assert report.exit_code() == 0, summary
    assert {d.status for d in report.drones} <= {"arrived", "parked"}, summary
    assert report.referee is not None
    assert_clean_referee(report.referee)
