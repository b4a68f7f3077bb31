"""No datagram can kill the emulator: 100k random and mutated MAVLink 2 frames (NaN, inf, extremes) to every
vehicle of fleet5; it keeps heartbeating, streaming and refereeing, and heartbeats cannot be switched off."""

from __future__ import annotations

import json
import math
import time
from pathlib import Path

import pytest

from planner.missionfile.loader import load_mission
from sitl_sim.engine import SimOptions, Simulation
from sitl_sim.mav import mavlink
from tests.sitl_sim.fuzz_frames import FrameFuzzer

ROOT = Path(__file__).resolve().parents[2]
FRAMES = 100_000
SIM_SECONDS_PER_FRAME = 0.002
"""Simulated wall time between frames (500 frames a second of emulator time)."""


def is_heartbeat(frame: bytes) -> bool:
    """A MAVLink 2 frame of message id 0 (the sink holds one frame per datagram)."""
    return len(frame) > 10 and frame[0] == 0xFD and frame[7:10] == b"\x00\x00\x00"


def heartbeats(data: list[bytes]) -> int:
    parser = mavlink.MAVLink(None)
    parser.robust_parsing = True
    count = 0
    for datagram in data:
        for msg in parser.parse_buffer(datagram) or []:
            count += msg.get_type() == "HEARTBEAT"
    return count


@pytest.mark.slow
def test_100k_hostile_frames_to_every_vehicle_leave_it_flying_and_refereeing(tmp_path: Path) -> None:
    mission = load_mission(ROOT / "missions" / "fleet5.yaml")
    sim = Simulation(mission, SimOptions(rate=10.0, boot_s=0.0, summary_path=tmp_path / "summary.json"), 0.0)
    fuzzer = FrameFuzzer(seed=1, sysids=len(sim.links))
    now = 0.0
    next_tick = 0.1
    beats = [0] * len(sim.links)
    last_beat = [0.0] * len(sim.links)
    worst_gap_s = [0.0] * len(sim.links)
    began = time.perf_counter()
    for index, frame in enumerate(fuzzer.frames(FRAMES)):
        now += SIM_SECONDS_PER_FRAME
        target = index % len(sim.links)
        sim.links[target].receive(frame, now)
        while now >= next_tick:
            sim.tick(now)
            next_tick += 0.1
        if target == len(sim.links) - 1:  # once per round: every vehicle's output, as the socket loop does
            for i, link in enumerate(sim.links):
                link.poll(now)
                got = sum(is_heartbeat(d) for d in link.take_output())
                if got:
                    beats[i] += got
                    worst_gap_s[i] = max(worst_gap_s[i], now - last_beat[i])
                    last_beat[i] = now
    took_s = time.perf_counter() - began
    sim.write_summary(final=True)
    summary = json.loads((tmp_path / "summary.json").read_text(), parse_constant=lambda c: pytest.fail(c))
    for v in sim.vehicles:
        assert all(0 <= c < n for c, n in zip(v.cell, mission.world.size, strict=True)), v.cell
        assert math.isfinite(v.fuel) and 0 <= v.fuel <= v.capacity
    print(f"{FRAMES} frames ({fuzzer.kinds}) in {took_s:.1f} s, {sim.sim_step} steps, "
          f"heartbeats {beats} (worst gap {max(worst_gap_s):.2f} s), dropped {summary['dropped_by_vehicle']}")
    assert sim.sim_step >= int(FRAMES * SIM_SECONDS_PER_FRAME / 0.1) - 1
    assert all(gap <= 1.1 for gap in worst_gap_s), worst_gap_s
    assert min(beats) >= int(now) - 1
    assert summary["final"] is True and summary["sim_step"] == sim.sim_step


@pytest.mark.parametrize("interval_us", [-1.0, 0.0, 1e12, math.inf, math.nan, 1.0, -math.inf])
def test_heartbeats_cannot_be_switched_off_or_flooded(interval_us: float, tmp_path: Path) -> None:
    mission = load_mission(ROOT / "missions" / "fleet1.yaml")
    sim = Simulation(mission, SimOptions(rate=10.0, boot_s=0.0, summary_path=tmp_path / "s.json"), 0.0)
    link = sim.links[0]
    gcs = mavlink.MAVLink(None, srcSystem=255, srcComponent=190)
    msg = mavlink.MAVLink_command_long_message(1, 1, mavlink.MAV_CMD_SET_MESSAGE_INTERVAL, 0,
                                               mavlink.MAVLINK_MSG_ID_HEARTBEAT, interval_us, 0, 0, 0, 0, 0)
    link.receive(bytes(msg.pack(gcs)), 0.0)
    link.take_output()
    beats = 0
    for k in range(1, 1001):  # 10 s in 10 ms polls
        link.poll(k * 0.01)
        beats += heartbeats(link.take_output())
    assert 9 <= beats <= 11, beats
