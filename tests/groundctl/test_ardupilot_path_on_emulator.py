"""The ground station's ArduPilot path (limits, GUIDED take-off and climb, steering on the vehicles' clocks,
conformance, LAND) against the emulator in its ArduCopter-like continuous mode (``--kinematics ardupilot``):
the code that flies real SITL, exercised in seconds (tests/ardupilot flies the real binary).

The emulator's tracking errors are held to a band around ArduCopter 4.5.6 SITL's, measured flying the same
missions (docs/emulator.md): median 0.06-0.47 m, 90th percentile 1.18-1.54 m, worst 1.92-2.33 m, in calm air
and in a 5 m/s wind."""

from __future__ import annotations

import asyncio
import dataclasses
import math
from pathlib import Path
from typing import Any

import pytest
from pymavlink import mavutil

from groundctl import conformance
from groundctl.controller import FleetController
from groundctl.emulator import EmulatorProcess
from planner.missionfile.loader import load_mission
from sitl_sim.referee import read_summary
from tests.groundctl.kinematics_tracking import fly_route, routes_of

ROOT = Path(__file__).resolve().parents[2]
pytestmark = pytest.mark.sitl

MEDIAN_BAND_M = (0.0, 0.6)
P90_BAND_M = (0.5, 2.5)
WORST_BAND_M = (1.0, 3.5)
"""The band the emulator's horizontal errors must land in (SITL's, widened for the emulator's run-to-run spread
on a loaded machine: a real copter's lag, never the 0.4-0.7 m of a copter without drag or delay)."""


IN_PROCESS_FLOORS_M = (0.3, 0.7)
"""The floors of the 90th percentile and the worst error in process: the station's own latency (sockets, its
clock estimate, its 20 Hz wall-clock loop at speedup 5) is absent there, so the errors are lower (worst
1.3-1.8 m); without drag or delay the worst was 0.39-0.49 m."""


def in_band(median_m: float, p90_m: float, worst_m: float,
            floors_m: tuple[float, float] = (P90_BAND_M[0], WORST_BAND_M[0])) -> bool:
    return (MEDIAN_BAND_M[0] <= median_m <= MEDIAN_BAND_M[1] and floors_m[0] <= p90_m <= P90_BAND_M[1]
            and floors_m[1] <= worst_m <= WORST_BAND_M[1])


@pytest.mark.parametrize("name", ["sitl2", "sitl2_wind", "sitl5"])
def test_the_kinematics_track_the_stations_trajectories_as_sitl_does(name: str) -> None:
    """In-process (no sockets): every route of the mission steered as the station steers, in its true wind."""
    mission = load_mission(ROOT / "missions" / f"{name}.yaml")
    for drone, route in routes_of(mission).items():
        got = fly_route(mission, route, drone)
        assert in_band(got.median_m, got.p90_m, got.worst_m, IN_PROCESS_FLOORS_M), \
            (drone, got.median_m, got.p90_m, got.worst_m)


def fly_on_emulator(name: str, tmp_path: Path) -> tuple[Any, FleetController]:
    """The mission's drones on the continuous emulator (5x: 2 s steps at 2.5 steps a second), flown by groundctl
    the ArduPilot way (every drone names an endpoint)."""
    mission = load_mission(ROOT / "missions" / name)

    async def fly() -> tuple[Any, FleetController]:
        async with EmulatorProcess(mission.path, len(mission.drones), rate=2.5, boot_s=0.5,
                                   extra_args=["--kinematics", "ardupilot"], workdir=tmp_path / "emu") as emu:
            drones = tuple(dataclasses.replace(d, endpoint=e) for d, e in zip(mission.drones, emu.endpoints,
                                                                               strict=True))
            # The emulator's battery is 100 mAh a fuel unit (the mission's map is the SITL's).
            mine = dataclasses.replace(mission, ardupilot=None, battery=None, drones=drones)
            ctl = FleetController(mine, out_dir=tmp_path / "out", timeout_s=150)
            return await ctl.run(), ctl

    return asyncio.run(fly())


def test_two_copters_fly_the_ardupilot_path_on_the_continuous_emulator_in_wind(tmp_path: Path) -> None:
    """missions/sitl2_wind.yaml (5 m/s blowing north): the copters drift and lag as SITL's do, stay within the
    tolerance, and their WIND (no estimate, as ArduCopter's) is not learnt as calm air."""
    report, ctl = fly_on_emulator("sitl2_wind.yaml", tmp_path)
    mission = load_mission(ROOT / "missions" / "sitl2_wind.yaml")
    assert report.exit_code() == 0, ctl.events.records[-5:]
    assert {d.id: d.status for d in report.drones} == {"d1": "arrived", "d2": "arrived"}
    assert ctl.events.count("deviation") == 0
    assert ctl.events.count("replan") == 0  # the copter's "no wind estimate" is not calm air
    texts = [r.message for r in ctl.events.records]
    # The launch waited for the climb (ArduCopter SITL's: about 8 vehicle seconds to 7.5 m).
    climbs = [float(t.split("after a ")[1].split(" s")[0]) for t in texts if "at its start cell" in t]
    assert len(climbs) == 2 and all(6.0 <= c <= 9.0 for c in climbs)
    real = report.real
    for figures in real["vehicles"].values():
        assert figures["worst_horizontal_m"] < conformance.HORIZONTAL_TOLERANCE_M
        assert in_band(figures["median_horizontal_m"], figures["p90_horizontal_m"], figures["worst_horizontal_m"]), \
            figures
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


def test_a_replan_in_flight_and_a_goal_change_on_the_continuous_emulator(tmp_path: Path) -> None:
    """tests/ardupilot's sitl2_events flight, on the emulator: an obstacle announced on d1's route in flight and a
    goal change for d2; each is replanned once, the copters keep flying (no deviation) and land at their goals."""
    report, ctl = fly_on_emulator("sitl2_events.yaml", tmp_path)
    summary = [(r.step, r.kind, r.drone, r.message) for r in ctl.events.records if r.kind not in ("telemetry",)]
    assert report.exit_code() == 0, summary[-8:]
    assert {d.id: (d.status, list(d.goal)) for d in report.drones} == {"d1": ("arrived", [15, 12, 1]),
                                                                        "d2": ("arrived", [0, 14, 1])}
    assert report.replans_by_reason == {"closure": 1, "goal": 1}, summary
    assert ctl.events.count("deviation") == 0, summary
    for figures in report.real["vehicles"].values():
        assert figures["worst_horizontal_m"] < conformance.HORIZONTAL_TOLERANCE_M
    # The emulator's referee (the truth, not the station's estimate): both landed at their goals, nothing hit.
    truth = read_summary(tmp_path / "emu" / "sitl_sim_summary.json")
    assert truth["counts"]["arrivals"] == 2 and truth["counts"]["collisions"] == 0
    assert truth["counts"]["obstacle_crashes"] == 0
    assert {k: v["state"] for k, v in truth["vehicles"].items()} == {"d1": "arrived", "d2": "arrived"}
