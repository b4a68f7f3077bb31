"""A ground station killed mid-flight; `groundctl resume` on the same vehicles picks the fleet up from their
telemetry and their own missions and sees everyone to the ground (marked sitl).

The vehicles are the emulator started on its own (as real vehicles would be: they outlive the station),
reached through `endpoint:` strings; the station is tests.groundctl.mini_station in a child process (it plans,
uploads and starts every drone in AUTO), killed with SIGKILL.
"""

from __future__ import annotations

import asyncio
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
from click.testing import CliRunner

from groundctl import commands
from groundctl.cli import groundctl
from groundctl.emulator import EmulatorProcess, free_udp_base_port
from groundctl.link import VehicleLink
from planner.missionfile.loader import load_mission

ROOT = Path(__file__).resolve().parents[2]
pytestmark = [pytest.mark.sitl, pytest.mark.slow, pytest.mark.timeout(300)]


def endpoint_mission(tmp_path: Path, base_port: int) -> Path:
    """fleet5's world and drones, each drone with an endpoint on the emulator, a step of 0.25 s at 4 steps/s."""
    fleet5 = load_mission(ROOT / "missions" / "fleet5.yaml")
    text = (ROOT / "missions" / "fleet5.yaml").read_text()
    head = text[: text.index("fleet:")]
    drones = "".join(f"    - {{id: {d.id}, start: {list(d.start)}, goal: {list(d.goal)}, "
                     f"endpoint: \"udpout:127.0.0.1:{base_port + i}\"}}\n" for i, d in enumerate(fleet5.drones))
    path = tmp_path / "fleet5-endpoints.yaml"
    path.write_text(head + "fleet:\n  drones:\n" + drones
                    + "run: {step_s: 0.25, rate: 4.0, horizon: 120, objective: fuel, lead_steps: 2, seed: 5}\n")
    return path


async def hold(endpoint: str) -> None:
    link = VehicleLink(endpoint)
    await link.start()
    await link.wait_state("up", 5.0)
    await commands.set_mode(link, "LOITER")
    await link.close()


def test_resume_after_the_station_is_killed_mid_flight(tmp_path: Path) -> None:
    base = free_udp_base_port(5)
    path = endpoint_mission(tmp_path, base)
    emulator = EmulatorProcess(path, 5, boot_s=0.3, workdir=tmp_path / "emu", base_port=base)
    emulator.start()
    emulator.wait_started()
    ready = tmp_path / "ready"
    station = subprocess.Popen([sys.executable, "-m", "tests.groundctl.mini_station", str(path), str(ready)],
                               cwd=ROOT, env={**os.environ, "PYTHONPATH": str(ROOT)},
                               stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    try:
        deadline = time.monotonic() + 120
        while not ready.is_file():
            assert station.poll() is None and time.monotonic() < deadline
            time.sleep(0.1)
        # Killed once every drone is in the air: on a loaded machine a fixed wait can find one still on its pad
        # or already landed, and the test would prove less than it says.
        airborne: list[str] = []
        while len(airborne) < 5:
            assert station.poll() is None and time.monotonic() < deadline, airborne
            time.sleep(0.1)
            airborne = [d for d, v in emulator.read_summary()["vehicles"].items() if v["state"] == "flying"]
        station.send_signal(signal.SIGKILL)
        station.wait(10)
        killed_at = emulator.read_summary()["mission_step"]
        asyncio.run(hold(f"udpout:127.0.0.1:{base + 2}"))  # d3 left holding off its mission: resume lands it
        result = CliRunner().invoke(groundctl, ["resume", str(path), "--timeout-s", "120"])
        assert emulator.running, emulator.error_tail()
    finally:
        if station.poll() is None:
            station.kill()
            station.wait()
        emulator.stop()
    summary = emulator.read_summary()
    emulator.close()
    counts = summary["counts"]
    print(f"killed at mission step {killed_at} with {len(airborne)} airborne; resume exit {result.exit_code}:\n"
          f"{result.output}referee: {counts}")
    assert result.exit_code == 0, result.output
    for key in ("collisions", "obstacle_crashes", "fuel_outs", "traffic_collisions"):
        assert counts[key] == 0, counts
    assert len(airborne) == 5
    assert counts["arrivals"] + counts["landed_elsewhere"] == 5, counts
    assert "d3: airborne without a mission to its goal: LAND where it is" in result.output
    assert summary["vehicles"]["d3"]["state"] == "landed"
    states = {d: v["state"] for d, v in summary["vehicles"].items()}
    assert all(s in ("arrived", "landed") for s in states.values()), states
