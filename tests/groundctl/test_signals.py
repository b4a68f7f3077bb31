"""Ends from outside the flight: SIGINT/SIGTERM land every airborne drone and write the report, a killed
station leaves no emulator or planner behind, a dying emulator is reported at once (marked sitl)."""

from __future__ import annotations

import asyncio
import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from groundctl.controller import FleetController
from groundctl.event_recorder import read_events
from groundctl.supervisor import supervise
from planner.missionfile.loader import load_mission

ROOT = Path(__file__).resolve().parents[2]
pytestmark = [pytest.mark.sitl, pytest.mark.slow, pytest.mark.timeout(240)]


def children(pid: int) -> list[int]:
    """Every live descendant of ``pid`` (from /proc)."""
    parents: dict[int, int] = {}
    for entry in Path("/proc").iterdir():
        if entry.name.isdigit():
            try:
                fields = (entry / "stat").read_text().rsplit(")", 1)[1].split()
            except OSError:
                continue
            if fields[0] != "Z":
                parents[int(entry.name)] = int(fields[1])
    found, frontier = [], [pid]
    while frontier:
        parent = frontier.pop()
        kids = [p for p, pp in parents.items() if pp == parent]
        found += kids
        frontier += kids
    return found


def alive(pid: int) -> bool:
    try:
        state = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0]
    except OSError:
        return False
    return state != "Z"


def wait_gone(pids: list[int], timeout_s: float) -> list[int]:
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline and any(alive(p) for p in pids):
        time.sleep(0.05)
    return [p for p in pids if alive(p)]


def start_flight(out: Path) -> subprocess.Popen[bytes]:
    """fleet5 headless at 4 steps/s in a child process; its stderr goes to ``out``/../stderr.txt."""
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    out.parent.mkdir(parents=True, exist_ok=True)
    with open(out.parent / "stderr.txt", "wb") as err:
        return subprocess.Popen([sys.executable, "-m", "groundctl.cli", "fly",
                                 str(ROOT / "missions" / "fleet5.yaml"), "--headless", "--rate", "4", "--out",
                                 str(out)], cwd=ROOT, env=env, stdout=subprocess.DEVNULL, stderr=err,
                                start_new_session=True)


def wait_airborne(out: Path, proc: subprocess.Popen[bytes], timeout_s: float = 120.0) -> None:
    """Until every drone of fleet5 is in AUTO (its launch done) and the flight has run a few steps."""
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        assert proc.poll() is None, (out.parent / "stderr.txt").read_text()
        path = out / "events.jsonl"
        if path.is_file():
            events = read_events(path)
            steps = [int(e["step"]) for e in events]  # type: ignore[call-overload]
            uploads = {e["drone"] for e in events if e["kind"] == "upload"}
            if len(uploads) == 5 and steps and max(steps) >= 3:
                return
        time.sleep(0.2)
    raise AssertionError("the fleet did not get airborne")


@pytest.mark.parametrize("signum", [signal.SIGINT, signal.SIGTERM])
def test_a_signal_lands_every_airborne_drone_and_writes_the_report(tmp_path: Path, signum: int) -> None:
    out = tmp_path / "out"
    proc = start_flight(out)
    try:
        wait_airborne(out, proc)
        family = children(proc.pid)
        assert family, "no emulator or planner child"
        sent = time.monotonic()
        proc.send_signal(signum)
        code = proc.wait(60)
        took_s = time.monotonic() - sent
        stderr = (out.parent / "stderr.txt").read_text()
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
    name = signal.Signals(signum).name
    assert code == 1, stderr
    assert stderr.strip().splitlines()[-1] == f"groundctl fly: FAILED: stopped by {name}", stderr
    report = json.loads((out / "report.json").read_text())
    assert report["exit_code"] == 1 and report["verdict"] == f"stopped by {name}"
    events = read_events(out / "events.jsonl")
    acked = [e["message"] for e in events if e["kind"] == "operator" and "acknowledged LAND" in str(e["message"])]
    assert acked == [f"{name}: 5 drone(s) acknowledged LAND"], acked
    assert events[-1]["kind"] == "finish"
    referee = json.loads((out / "referee.json").read_text())
    assert referee["final"] is True
    assert wait_gone(family, 5.0) == []
    print(f"{name}: exit {code} {took_s:.2f} s after the signal; 5/5 LAND acknowledged; "
          f"{len(family)} children, none left")
    assert took_s < 30.0


def test_a_killed_station_leaves_no_emulator_or_planner_behind(tmp_path: Path) -> None:
    out = tmp_path / "out"
    proc = start_flight(out)
    try:
        wait_airborne(out, proc)
        family = children(proc.pid)
        assert family
        os.kill(proc.pid, signal.SIGKILL)
        proc.wait(10)
        began = time.monotonic()
        left = wait_gone(family, 10.0)
        took_s = time.monotonic() - began
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
        for pid in children(proc.pid):
            os.kill(pid, signal.SIGKILL)
    assert left == [], left
    print(f"kill -9: {len(family)} children gone {took_s:.2f} s after the station")


def test_a_dying_emulator_is_reported_at_once_with_its_last_error_line(tmp_path: Path) -> None:
    mission = load_mission(ROOT / "missions" / "fleet1.yaml")
    # A summary path in a folder that does not exist: the emulator dies at its first summary write.
    ctl = FleetController(mission, out_dir=tmp_path, rate=10.0, timeout_s=120, boot_s=0.3,
                          emulator_args=("--summary", str(tmp_path / "no-such-folder" / "summary.json")))
    began = time.monotonic()
    report = asyncio.run(supervise(ctl, handle_signals=False))
    took_s = time.monotonic() - began
    code, why = report.verdict()
    assert code == 1
    assert "emulator" in why and "No such file or directory" in why, why
    print(f"dead emulator reported in {took_s:.1f} s: {why}")
    assert took_s < 15.0
