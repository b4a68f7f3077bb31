"""The ground station's ArduPilot path (limits, GUIDED take-off and climb, steering on the vehicles' clocks,
conformance, LAND) against the emulator in its ArduCopter-like continuous mode (``--kinematics ardupilot``):
the code that flies real SITL, exercised in seconds (tests/ardupilot flies the real binary)."""

from __future__ import annotations

import asyncio
import dataclasses
import math
from pathlib import Path

import pytest
from pymavlink import mavutil

from groundctl import conformance
from groundctl.controller import FleetController
from groundctl.emulator import EmulatorProcess
from planner.missionfile.loader import load_mission

ROOT = Path(__file__).resolve().parents[2]
pytestmark = pytest.mark.sitl


def test_two_copters_fly_the_ardupilot_path_on_the_continuous_emulator(tmp_path: Path) -> None:
    mission = load_mission(ROOT / "missions" / "sitl2.yaml")

    async def fly() -> tuple[object, FleetController]:
        async with EmulatorProcess(mission.path, len(mission.drones), rate=2.5, boot_s=0.5,
                                   extra_args=["--kinematics", "ardupilot"], workdir=tmp_path / "emu") as emu:
            drones = tuple(dataclasses.replace(d, endpoint=e) for d, e in zip(mission.drones, emu.endpoints,
                                                                               strict=True))
            # The emulator's battery is 100 mAh a fuel unit (the mission's map is the SITL's).
            mine = dataclasses.replace(mission, ardupilot=None, battery=None, drones=drones)
            ctl = FleetController(mine, out_dir=tmp_path / "out", timeout_s=150)
            return await ctl.run(), ctl

    report, ctl = asyncio.run(fly())
    assert report.exit_code() == 0, ctl.events.records[-5:]  # type: ignore[attr-defined]
    assert {d.id: d.status for d in report.drones} == {"d1": "arrived", "d2": "arrived"}  # type: ignore[attr-defined]
    assert ctl.events.count("deviation") == 0
    texts = [r.message for r in ctl.events.records]
    # The launch waited for the climb (ArduCopter SITL's: about 8 vehicle seconds to 7.5 m).
    climbs = [float(t.split("after a ")[1].split(" s")[0]) for t in texts if "at its start cell" in t]
    assert len(climbs) == 2 and all(6.0 <= c <= 9.0 for c in climbs)
    real = report.real  # type: ignore[attr-defined]
    for figures in real["vehicles"].values():
        assert figures["worst_horizontal_m"] < conformance.HORIZONTAL_TOLERANCE_M
        assert abs(figures["arrival_s"] - figures["planned_arrival_s"]) < 1.0  # on the vehicle clock
    # Positions between cells: the emulator reports where the copter is, not the cell centre.
    frame = mission.world.frame
    log = mavutil.mavlink_connection(str(tmp_path / "out" / "flight.tlog"))
    off_centre = 0
    while (msg := log.recv_match(type="GLOBAL_POSITION_INT")) is not None:
        if msg.relative_alt < 2000:
            continue
        pos = frame.geo_to_local_m(msg.lat / 1e7, msg.lon / 1e7, msg.alt / 1000.0)
        cell = frame.local_m_to_cell(*pos)
        if frame.offset_from_centre_m(cell, *pos) > 2.0:
            off_centre += 1
    assert off_centre > 20
    assert math.isfinite(real["separation"]["telemetry"]["min_pair_m"])
