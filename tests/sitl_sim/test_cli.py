"""``python -m sitl_sim``: bad input exits 2 with one line; SIGTERM writes the final summary and exits 0;
MAVProxy (a real ground station) connects, lists parameters and downloads the mission."""

from __future__ import annotations

import os
import queue
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

import pytest

from planner.missionfile.loader import load_mission
from planner.world.types import Cell
from sitl_sim.mav import mavlink
from sitl_sim.referee import read_summary
from tests.sitl_sim.helpers import Client, free_port_block, read_mavproxy_lines, route_items, upload_mission, wait_for

DATA = Path(__file__).parent / "data"
TWO = DATA / "two.yaml"
ROOT = Path(__file__).resolve().parents[2]


def emulator(args: list[str], cwd: Path) -> subprocess.Popen[str]:
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    return subprocess.Popen(
        [sys.executable, "-m", "sitl_sim", *args],
        cwd=cwd,
        env=env,
        text=True,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
    )


def finish(proc: subprocess.Popen[str], timeout: float = 20.0) -> tuple[int, str, str]:
    """Wait for the process to exit by itself."""
    out, err = proc.communicate(timeout=timeout)
    return proc.returncode, out, err


def stop(proc: subprocess.Popen[str]) -> tuple[int, str, str]:
    if proc.poll() is None:
        proc.send_signal(signal.SIGTERM)
    try:
        out, err = proc.communicate(timeout=10)
    except subprocess.TimeoutExpired:
        proc.kill()
        out, err = proc.communicate()
    return proc.returncode, out, err


@pytest.mark.parametrize(
    "args, expected",
    [
        (["no-such-file.yaml"], "no-such-file.yaml"),
        ([str(TWO), "--kill", "zz@3"], "no drone 'zz'"),
        ([str(TWO), "--signing-key", "abcd"], "32 bytes"),
        ([str(TWO), "--kill", "a"], "ID@STEP"),
    ],
)
def test_bad_input_exits_2_with_one_line(tmp_path, args, expected):
    code, _out, err = finish(emulator(args, tmp_path))
    assert code == 2
    assert expected in err
    assert "Traceback" not in err


def test_bad_mission_names_file_line_and_field(tmp_path):
    bad = tmp_path / "bad.yaml"
    bad.write_text(TWO.read_text().replace("capacity: 20", "capacity: lots"))
    code, _out, err = finish(emulator([str(bad)], tmp_path))
    assert code == 2
    lines = err.strip().splitlines()
    assert len(lines) == 1 and "bad.yaml:" in lines[0] and "fuel.capacity" in lines[0]


@pytest.mark.sitl
def test_sigterm_writes_the_final_summary_and_exits_0(tmp_path):
    base = free_port_block(2)
    log = tmp_path / "run.jsonl"
    proc = emulator([str(TWO), "--base-port", str(base), "--boot-s", "0.1", "--log", str(log)], tmp_path)
    try:
        assert proc.stdout is not None
        banner = proc.stdout.readline()
        assert f"127.0.0.1:{base}-{base + 1}" in banner
        with Client(base) as client:
            client.heartbeat()
            assert client.recv("HEARTBEAT", 3.0) is not None
    finally:
        code, _out, err = stop(proc)
    assert code == 0, err
    summary = read_summary(tmp_path / "sitl_sim_summary.json")  # beside --log
    assert summary["final"] is True and set(summary["vehicles"]) == {"a", "b"}


@pytest.mark.sitl
@pytest.mark.slow
def test_mavproxy_lists_parameters_and_downloads_the_mission(tmp_path):
    base = free_port_block(2)
    proc = emulator([str(TWO), "--base-port", str(base), "--boot-s", "0.2"], tmp_path)
    mavproxy = None
    try:
        assert proc.stdout is not None and "vehicles on" in proc.stdout.readline()
        mission = load_mission(str(TWO))
        route = [Cell(2, 1, 1), Cell(3, 1, 1), Cell(3, 1, 1), Cell(4, 1, 1)]
        items = route_items(1, mission.world.frame, Cell(1, 1, 1), route, Cell(4, 1, 1), waits={3})
        with Client(base) as client:
            client.heartbeat()
            assert upload_mission(client, 1, items) == mavlink.MAV_MISSION_ACCEPTED
        workdir = tmp_path / "mavproxy"
        workdir.mkdir()
        import MAVProxy

        script = Path(MAVProxy.__file__).parent / "mavproxy.py"
        mavproxy = subprocess.Popen(
            [
                sys.executable,
                "-u",
                str(script),
                f"--master=udpout:127.0.0.1:{base}",
                "--default-modules=param,wp,mode,cmdlong",
            ],
            cwd=workdir,
            env={**os.environ, "MAVLINK20": "1"},  # mavutil speaks MAVLink 2 only when told (FIELD-NOTES)
            stdin=subprocess.PIPE,
            stdout=subprocess.PIPE,
            stderr=subprocess.STDOUT,
            text=True,
        )
        lines: queue.Queue[str] = queue.Queue()
        threading.Thread(target=read_mavproxy_lines, args=(mavproxy.stdout, lines), daemon=True).start()
        seen: list[str] = []

        def until(pred, timeout: float) -> bool:
            deadline = time.monotonic() + timeout
            while time.monotonic() < deadline:
                try:
                    seen.append(lines.get(timeout=0.1))
                except queue.Empty:
                    continue
                if pred(seen[-1]):
                    return True
            return False

        assert until(lambda line: "Received" in line and "parameters" in line, 20.0), "".join(seen)
        assert mavproxy.stdin is not None
        mavproxy.stdin.write("param show SYSID*\n")
        mavproxy.stdin.flush()
        assert until(lambda line: "SYSID_THISMAV" in line, 10.0), "".join(seen)
        assert any(line.split()[:2] == ["SYSID_THISMAV", "1.0"] for line in seen if "SYSID_THISMAV" in line)
        mavproxy.stdin.write("wp list\n")
        mavproxy.stdin.flush()
        assert until(lambda line: line.startswith("Saved") and "waypoints" in line, 15.0), "".join(seen)
        wp_lines = [line.split() for line in seen if line[:3] in ("16 ", "22 ", "21 ")]
        assert [int(w[0]) for w in wp_lines] == [16, 22, 16, 16, 16, 16, 21]
        assert wp_lines[4][5] == "p1=1.0"  # the wait's hold time
        lat = float(wp_lines[2][2])
        assert abs(lat - mission.world.frame.cell_to_geo(Cell(2, 1, 1))[0]) < 1e-6
        # no fence breach reported (GEOFENCE bits consistent) and no FTP stall
        assert not any("fence breach" in line.lower() for line in seen)
    finally:
        if mavproxy is not None:
            mavproxy.kill()
            mavproxy.communicate(timeout=10)
        stop(proc)
    assert wait_for(lambda: (tmp_path / "sitl_sim_summary.json").exists(), 2.0)


@pytest.mark.sitl
@pytest.mark.slow
def test_fly_one_example_flies_vehicle_1_of_fleet5(tmp_path):
    base = free_port_block(5)
    summary = tmp_path / "summary.json"
    proc = emulator(
        [
            str(ROOT / "missions" / "fleet5.yaml"),
            "--base-port",
            str(base),
            "--rate",
            "50",
            "--boot-s",
            "0.2",
            "--summary",
            str(summary),
        ],
        tmp_path,
    )
    try:
        assert proc.stdout is not None and "5 vehicles on" in proc.stdout.readline()
        env = {**os.environ, "PYTHONPATH": str(ROOT)}
        example = subprocess.run(
            [
                sys.executable,
                "-m",
                "sitl_sim.examples.fly_one",
                str(ROOT / "missions" / "fleet5.yaml"),
                "--port",
                str(base),
                "--summary",
                str(summary),
            ],
            cwd=tmp_path,
            env=env,
            text=True,
            capture_output=True,
            timeout=120,
        )
    finally:
        stop(proc)
    assert example.returncode == 0, example.stdout + example.stderr
    assert "flying in AUTO" in example.stdout and "landed" in example.stdout
    final = read_summary(summary)
    assert final["final"] is True
    assert final["vehicles"]["d1"]["state"] == "arrived" and final["counts"]["arrivals"] == 1
    assert final["counts"]["collisions"] == 0


def test_sitl_sim_never_imports_groundctl():
    code = (
        "import sys; sys.modules['groundctl'] = None\n"
        "import sitl_sim.__main__, benchmarks.emulator, sitl_sim.udp, sitl_sim.examples.fly_one\n"
        "loaded = [n for n, m in sys.modules.items() if m is not None and n.startswith('groundctl')]\n"
        "assert not loaded, loaded\n"
    )
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    result = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True, timeout=60)
    assert result.returncode == 0, result.stderr
