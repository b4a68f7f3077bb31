"""The emulator as a child process, and the whole MAVLink layer against it on loopback (marked sitl)."""

from __future__ import annotations

import asyncio
import os
import signal
import socket
import subprocess
import sys
import time
from collections.abc import Coroutine
from pathlib import Path
from typing import Any

import pytest

from groundctl import bringup, commands, mission_client
from groundctl.emulator import EmulatorProcess, free_udp_base_port
from groundctl.errors import EmulatorError
from groundctl.link import VehicleLink
from groundctl.telemetry import VehicleTelemetry
from groundctl.tlog import TlogWriter
from planner.fleet.coordination import DroneTask, plan_fleet
from planner.missionfile.loader import load_mission

FIVE = """\
name: link5
grid:
  size: [12, 12, 4]
  frame: {origin_lat_deg: 47.0, origin_lon_deg: 8.0, origin_alt_m: 400.0, cell_m: 10.0, cell_up_m: 5.0}
stations: [[6, 6, 0]]
fuel: {capacity: 30, refuel: 10}
fleet:
  drones:
    - {id: a, start: [0, 0, 1], goal: [8, 0, 1]}
    - {id: b, start: [0, 2, 1], goal: [8, 2, 1]}
    - {id: c, start: [0, 4, 1], goal: [8, 4, 1]}
    - {id: d, start: [0, 6, 1], goal: [8, 6, 1]}
    - {id: e, start: [0, 8, 1], goal: [8, 8, 1], start_step: 2}
run: {horizon: 40, step_s: 1.0, rate: 20}
"""


def run(coro: Coroutine[Any, Any, Any], timeout_s: float = 40.0) -> Any:
    async def guarded() -> Any:
        async with asyncio.timeout(timeout_s):
            return await coro
    return asyncio.run(guarded())


@pytest.fixture
def five(tmp_path: Path) -> Path:
    path = tmp_path / "link5.yaml"
    path.write_text(FIVE)
    return path


def test_free_udp_base_port_gives_a_free_run() -> None:
    base = free_udp_base_port(8)
    socks = []
    try:
        for port in range(base, base + 8):
            s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
            socks.append(s)
            s.bind(("127.0.0.1", port))  # would raise if taken
    finally:
        for s in socks:
            s.close()


def test_not_started_emulator_is_harmless(tmp_path: Path) -> None:
    emu = EmulatorProcess(tmp_path / "none.yaml", 1, workdir=tmp_path)
    assert emu.stop() is None and not emu.running
    with pytest.raises(EmulatorError, match="cannot read"):
        emu.read_summary()


@pytest.mark.sitl
def test_bad_mission_is_a_one_line_error(tmp_path: Path) -> None:
    bad = tmp_path / "bad.yaml"
    bad.write_text("name: x\ngrid: {size: [4, 4]}\n")

    async def body() -> None:
        async with EmulatorProcess(bad, 1, workdir=tmp_path / "w"):
            pass

    with pytest.raises(EmulatorError) as info:
        run(body())
    text = str(info.value)
    assert "exited with code 2" in text and "bad.yaml" in text and "\n" not in text


@pytest.mark.sitl
def test_error_and_ctrl_c_inside_the_context_stop_the_child(five: Path, tmp_path: Path) -> None:
    emu = EmulatorProcess(five, 5, rate=20, boot_s=0.1, workdir=tmp_path / "w")
    with pytest.raises(KeyboardInterrupt), emu:
        pid = emu.process.pid  # type: ignore[union-attr]
        raise KeyboardInterrupt
    assert not emu.running and emu.returncode == 0  # SIGINT: it wrote its summary and exited cleanly
    with pytest.raises(ProcessLookupError):
        os.kill(pid, 0)
    assert emu.read_summary()["counts"]["collisions"] == 0


@pytest.mark.sitl
def test_stop_escalates_when_sigint_is_ignored(tmp_path: Path) -> None:
    stubborn = tmp_path / "stubborn.py"
    stubborn.write_text("import signal, time\nsignal.signal(signal.SIGINT, signal.SIG_IGN)\ntime.sleep(60)\n")
    emu = EmulatorProcess(tmp_path / "m.yaml", 1, workdir=tmp_path)
    emu.command = lambda: [sys.executable, str(stubborn)]  # type: ignore[method-assign]
    emu.start()
    time.sleep(0.3)
    t0 = time.monotonic()
    code = emu.stop(sigint_timeout_s=0.3, sigterm_timeout_s=1.0)
    assert code == -signal.SIGTERM and time.monotonic() - t0 < 3.0


@pytest.mark.sitl
def test_five_vehicles_bring_up_upload_verify_and_fly(five: Path, tmp_path: Path) -> None:
    m = load_mission(five)
    plan = plan_fleet(m.world, [DroneTask(d.id, d.start, d.goal, d.start_step) for d in m.drones], horizon=40)
    items = {d.id: mission_client.route_to_items(plan.routes[d.id], m.world.frame, step_s=m.options.step_s)
             for d in m.drones}
    tlog_path = tmp_path / "flight.tlog"

    async def body() -> None:
        async with EmulatorProcess(five, len(m.drones), rate=20, boot_s=0.3, workdir=tmp_path / "w") as emu:
            with TlogWriter(tlog_path) as tlog:
                links = [VehicleLink(ep, name=d.id, target_system=i + 1, tlog=tlog)
                         for i, (ep, d) in enumerate(zip(emu.endpoints, m.drones, strict=True))]
                tels = [VehicleTelemetry() for _ in links]
                for link, tel in zip(links, tels, strict=True):
                    tel.attach(link)
                await asyncio.gather(*(link.start() for link in links))
                await asyncio.gather(*(link.wait_state("up", 3.0) for link in links))
                streams = await asyncio.gather(*(bringup.request_streams(link, 10.0) for link in links))
                assert all(all(s.values()) for s in streams)
                pairs = list(zip(links, tels, strict=True))
                await asyncio.gather(*(bringup.wait_ready(link, tel, 10.0) for link, tel in pairs))
                # upload to all five at once, then download and compare
                flights = list(zip(links, m.drones, strict=True))
                await asyncio.gather(*(mission_client.upload(link, items[d.id]) for link, d in flights))
                got = await asyncio.gather(*(mission_client.download(link) for link in links))
                for d, down in zip(m.drones, got, strict=True):
                    assert mission_client.items_equivalent(items[d.id], down), mission_client.mission_differences(
                        items[d.id], down)
                assert all(await asyncio.gather(*(mission_client.set_current(link, 1) for link in links)))
                assert await commands.param_get(links[0], "SIM_T0") == -1.0
                await asyncio.gather(*(bringup.launch(link, tel, items[d.id][1].z)
                                       for link, tel, d in zip(links, tels, m.drones, strict=True)))
                speed_m_s = m.world.frame.cell_m / m.options.step_s  # one cell per step
                await asyncio.gather(*(bringup.start_auto(link, speed_m_s=speed_m_s) for link in links))
                deadline = time.monotonic() + 15.0
                while time.monotonic() < deadline:
                    await asyncio.sleep(0.1)
                    if all(t.reached and t.reached[-1] == len(items[d.id]) - 1 and not t.armed
                           for t, d in zip(tels, m.drones, strict=True)):
                        break
                for tel, d in zip(tels, m.drones, strict=True):
                    assert tel.reached[-1] == len(items[d.id]) - 1, (d.id, tel.reached)
                    fuel = tel.fuel(m.world.fuel.capacity)
                    assert fuel is not None and fuel < m.world.fuel.capacity
                    assert tel.time_boot_ms is not None and tel.time_boot_ms > 0
                for link in links:
                    await link.close()
        summary = emu.read_summary()
        assert summary["counts"]["arrivals"] == 5
        assert summary["counts"]["collisions"] == 0 and summary["counts"]["fuel_outs"] == 0

    run(body())
    out = subprocess.run([sys.executable, "-m", "pymavlink.tools.mavlogdump", "--types",
                          "MISSION_ITEM_INT,MISSION_ACK", str(tlog_path)],
                         capture_output=True, text=True, timeout=60)
    assert out.returncode == 0, out.stderr
    assert out.stdout.count("MISSION_ITEM_INT") >= 2 * sum(len(v) for v in items.values())  # up and down
    assert out.stdout.count("MISSION_ACK") >= 10


@pytest.mark.sitl
def test_killed_vehicle_is_lost_and_restored_on_restart(five: Path, tmp_path: Path) -> None:
    async def body() -> None:
        emu = EmulatorProcess(five, 5, rate=20, boot_s=0.1, workdir=tmp_path / "w1",
                              extra_args=["--kill", "a@0"])
        async with emu:
            link = VehicleLink(emu.endpoints[0], name="a", target_system=1, lost_after_s=1.0,
                               backoff_s=(0.2, 1.0))
            states: list[str] = []
            link.add_state_listener(lambda old, new: states.append(new))
            await link.start()
            await link.wait_state("up", 3.0)
            other = VehicleLink(emu.endpoints[1], name="b", target_system=2)
            await other.start()
            await other.wait_state("up", 3.0)
            # SIM_T0 is world-wide: set through b, it puts the mission past a's kill step at once.
            await commands.param_set(other, "SIM_T0", 0.0)
            await other.close()
            await link.wait_state("lost", 5.0)
            assert link.state == "lost"
            base = emu.base_port
        restarted = EmulatorProcess(five, 5, rate=20, boot_s=0.1, workdir=tmp_path / "w2", base_port=base)
        with restarted:
            await link.wait_state("up", 5.0)
        await link.close()
        assert states[:3] == ["up", "lost", "up"]

    run(body())


@pytest.mark.sitl
def test_signed_link_talks_to_a_signing_emulator_and_unsigned_is_ignored(five: Path, tmp_path: Path) -> None:
    key = bytes(range(32))

    async def body() -> None:
        async with EmulatorProcess(five, 5, rate=20, boot_s=0.1, workdir=tmp_path / "w",
                                   extra_args=["--signing-key", key.hex()]) as emu:
            signed = VehicleLink(emu.endpoints[0], signing_key=key)
            unsigned = VehicleLink(emu.endpoints[1])
            wrong = VehicleLink(emu.endpoints[2], signing_key=bytes(32))
            for link in (signed, unsigned, wrong):
                await link.start()
            await signed.wait_state("up", 3.0)
            assert await commands.param_get(signed, "SIM_T0") == -1.0
            # An unsigned or wrongly signed sender is not a client: the vehicle never learns its address.
            await asyncio.sleep(1.5)
            for link in (unsigned, wrong):
                assert link.state == "connecting" and link.rx_messages == 0
            for link in (signed, unsigned, wrong):
                await link.close()
        assert emu.read_summary()["counts"]["rejected_messages"] > 0

    run(body())
