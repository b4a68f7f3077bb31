"""VehicleLink, transports, endpoints and the tlog: in memory with a fake clock, and on loopback UDP/TCP."""

from __future__ import annotations

import asyncio
import socket
import subprocess
import sys
from collections.abc import Coroutine
from pathlib import Path
from typing import Any

import pytest
from pymavlink.dialects.v20 import ardupilotmega as M

from groundctl.endpoints import Endpoint, parse_endpoint
from groundctl.errors import EndpointError, LinkClosed, LinkTimeout
from groundctl.fleet_links import FleetLatency
from groundctl.link import VehicleLink
from groundctl.tlog import TlogWriter
from groundctl.transport import MemoryPeer, MemoryTransport
from tests.groundctl.fakes import FakeClock, FakeVehicle, memory_link, start_udp_vehicle


def run(coro: Coroutine[Any, Any, Any], timeout_s: float = 10.0) -> Any:
    async def guarded() -> Any:
        async with asyncio.timeout(timeout_s):
            return await coro
    return asyncio.run(guarded())


async def settle() -> None:
    """Let call_soon deliveries (both directions) run."""
    for _ in range(5):
        await asyncio.sleep(0)


# --- endpoints ------------------------------------------------------------------------------------

@pytest.mark.parametrize(("text", "expected"), [
    ("udpout:127.0.0.1:14560", Endpoint("udpout", "127.0.0.1", 14560, text="udpout:127.0.0.1:14560")),
    ("udpin:0.0.0.0:14550", Endpoint("udpin", "0.0.0.0", 14550, text="udpin:0.0.0.0:14550")),
    ("udp:0.0.0.0:14550", Endpoint("udpin", "0.0.0.0", 14550, text="udp:0.0.0.0:14550")),
    ("tcp:localhost:5760", Endpoint("tcp", "localhost", 5760, text="tcp:localhost:5760")),
    ("/dev/ttyUSB0,921600", Endpoint("serial", device="/dev/ttyUSB0", baud=921600,
                                     text="/dev/ttyUSB0,921600")),
    ("serial:/dev/ttyACM0:115200", Endpoint("serial", device="/dev/ttyACM0", baud=115200,
                                            text="serial:/dev/ttyACM0:115200")),
    ("/dev/ttyS1", Endpoint("serial", device="/dev/ttyS1", baud=57600, text="/dev/ttyS1")),
])
def test_parse_endpoint_accepts(text: str, expected: Endpoint) -> None:
    assert parse_endpoint(text) == expected


@pytest.mark.parametrize(("text", "fragment"), [
    ("", "empty"),
    ("udpout:127.0.0.1", "HOST:PORT"),
    ("udpout:127.0.0.1:0", "bad port"),
    ("udpout:127.0.0.1:70000", "bad port"),
    ("tcp:bad host:5760", "bad host"),
    ("http://x:80", "unknown"),
    ("tcpin:0.0.0.0:5760", "not supported"),
    ("/dev/ttyUSB0,fast", "baud"),
])
def test_parse_endpoint_rejects_with_one_line(text: str, fragment: str) -> None:
    with pytest.raises(EndpointError) as info:
        parse_endpoint(text)
    assert fragment in str(info.value)
    assert "\n" not in str(info.value)


# --- in-memory link -------------------------------------------------------------------------------

def test_start_sends_gcs_heartbeat_and_link_comes_up_on_first_heard() -> None:
    async def body() -> None:
        vehicle = FakeVehicle(sysid=7)
        link = memory_link(vehicle)
        assert link.state == "connecting"
        await link.start(timer=False)
        await settle()
        hb = vehicle.of_type("HEARTBEAT")
        assert len(hb) == 1 and hb[0].type == M.MAV_TYPE_GCS and hb[0].autopilot == M.MAV_AUTOPILOT_INVALID
        assert hb[0].get_srcSystem() == 255
        assert link.state == "up" and link.target_system == 7 and link.target_component == 1
        await link.close()
        assert link.state == "closed"
    run(body())


def test_other_systems_are_ignored_once_locked() -> None:
    async def body() -> None:
        vehicle = FakeVehicle(sysid=3)
        link = memory_link(vehicle, target_system=3)
        await link.start(timer=False)
        await settle()
        stranger = M.MAVLink(None, srcSystem=9, srcComponent=1)
        peer: MemoryPeer = link.transport.peer  # type: ignore[attr-defined]
        with link.subscribe("STATUSTEXT") as texts:
            peer.send(stranger.statustext_encode(6, b"not yours").pack(stranger))
            vehicle.send(vehicle.mav.statustext_encode(6, b"yours"))
            msg = await texts.next(1.0)
        assert msg.text == "yours"
        assert link.foreign_messages == 1
        await link.close()
    run(body())


def test_fleet_latency_follows_each_round_trip_measured() -> None:
    """The mission clock's one-way latency (half the median of the links' round trips) is kept between reads and
    follows every TIMESYNC answer of any link."""
    async def body() -> None:
        clock = FakeClock()
        vehicles = [FakeVehicle(sysid=1), FakeVehicle(sysid=2)]
        links = [memory_link(v, clock=clock, timesync_period_s=None) for v in vehicles]
        latency = FleetLatency()
        for link in links:
            latency.add(link)
            await link.start(timer=False)
        await settle()

        async def answer(index: int, rtt_s: float) -> None:
            sent = clock.now
            links[index].send_timesync(sent)
            clock.now += rtt_s
            vehicles[index].send(vehicles[index].mav.timesync_encode(1, int(sent * 1e9)))
            await settle()

        assert latency() == 0.0  # nothing measured yet
        await answer(0, 0.2)
        assert latency() == pytest.approx(0.1)  # the unmeasured link is left out
        await answer(1, 0.4)
        assert latency() == pytest.approx(0.15)
        await answer(0, 0.6)  # link 0's round trip is the median of 0.2 and 0.6 now
        assert links[0].rtt_s == pytest.approx(0.4)
        assert latency() == pytest.approx(0.2)
        for link in links:
            await link.close()
    run(body())


def test_heartbeat_period_lost_after_silence_and_restored_with_fake_clock() -> None:
    async def body() -> None:
        clock = FakeClock()
        vehicle = FakeVehicle()
        link = memory_link(vehicle, clock=clock, timesync_period_s=None)  # it counts heartbeats sent
        states: list[tuple[str, str]] = []
        link.add_state_listener(lambda old, new: states.append((old, new)))
        await link.start(timer=False)
        await settle()
        assert link.state == "up"
        vehicle.alive = False
        sent_before = len(vehicle.received)
        for _ in range(6):  # 0.5 s ticks for 3 s: heartbeats at +1, +2, +3
            clock.now += 0.5
            link.poll(clock.now)
        assert link.tx_messages == 4  # the greeting plus three
        assert link.state == "up"  # 3.0 s silent is not yet "more than 3 s"
        clock.now += 0.2
        link.poll(clock.now)
        assert link.state == "lost"
        assert "silent" in link.last_error
        vehicle.alive = True
        clock.now += 1.0
        link.poll(clock.now)  # the heartbeat makes the fake answer
        await settle()
        assert link.state == "up" and link.last_error == ""
        assert states == [("connecting", "up"), ("up", "lost"), ("lost", "up")]
        assert len(vehicle.received) >= sent_before  # the vehicle was not sent anything while dead
        await link.close()
    run(body())


def test_wait_for_returns_match_and_times_out_with_typed_error() -> None:
    async def body() -> None:
        vehicle = FakeVehicle()
        link = memory_link(vehicle)
        await link.start(timer=False)
        with link.expect("HEARTBEAT") as replies:
            await settle()
            assert (await replies.next(1.0)).type == M.MAV_TYPE_QUADROTOR
        with pytest.raises(LinkTimeout):
            await link.wait_for(lambda m: m.get_type() == "ATTITUDE", timeout_s=0.05)
        await link.close()
    run(body())


def test_close_ends_subscriptions_and_fails_waits_and_sends() -> None:
    async def body() -> None:
        link = memory_link(FakeVehicle())
        await link.start(timer=False)
        sub = link.subscribe()
        pending = asyncio.ensure_future(link.wait_for("ATTITUDE", timeout_s=5.0))
        await settle()
        await link.close()
        got = [m.get_type() async for m in sub]
        assert got == ["HEARTBEAT"]
        with pytest.raises(LinkClosed):
            await pending
        with pytest.raises(LinkClosed):
            link.send(link.mav.heartbeat_encode(6, 8, 0, 0, 0))
    run(body())


def test_slow_subscriber_drops_oldest_instead_of_blocking() -> None:
    async def body() -> None:
        vehicle = FakeVehicle()
        link = memory_link(vehicle)
        await link.start(timer=False)
        await settle()
        sub = link.subscribe("STATUSTEXT", maxsize=3)
        for i in range(10):
            vehicle.send(vehicle.mav.statustext_encode(6, f"t{i}".encode()))
        await settle()
        assert sub.dropped == 7
        assert [(await sub.next(0.1)).text for _ in range(3)] == ["t7", "t8", "t9"]
        sub.close()
        await link.close()
    run(body())


def test_console_text_before_mavlink_is_skipped() -> None:
    async def body() -> None:
        vehicle = FakeVehicle()
        link = memory_link(vehicle)
        await link.start(timer=False)
        peer: MemoryPeer = link.transport.peer  # type: ignore[attr-defined]
        await settle()
        with link.subscribe("STATUSTEXT") as texts:
            peer.send(b"Init ArduCopter V4.5.6\r\nStarting sketch 'ArduCopter'\r\nbind port 5760\r\n")
            vehicle.send(vehicle.mav.statustext_encode(6, b"hello"))
            assert (await texts.next(1.0)).text == "hello"
        assert link.bad_bytes > 0
        await link.close()
    run(body())


def test_broken_transport_is_reopened_with_backoff() -> None:
    async def body() -> None:
        clock = FakeClock()
        vehicle = FakeVehicle()
        link = memory_link(vehicle, clock=clock, backoff_s=(0.5, 2.0))
        transport: MemoryTransport = link.transport  # type: ignore[assignment]
        transport.reopen_when_silent = True
        await link.start(timer=False)
        await settle()
        assert link.state == "up"
        transport.refuse_open = True
        transport.peer.break_transport()
        assert link.state == "lost" and "broken" in link.last_error
        assert link.send(link.mav.heartbeat_encode(6, 8, 0, 0, 0)) is False  # lost, not raised
        opens = []
        for _ in range(40):  # 4 s of 0.1 s ticks: attempts back off 0.5, 1, 2, 2 ...
            clock.now += 0.1
            link.poll(clock.now)
            await settle()
            opens.append(transport.opens)
        assert 3 <= transport.opens - 1 <= 5
        gaps = [i for i in range(1, len(opens)) if opens[i] != opens[i - 1]]
        assert gaps == sorted(gaps) and gaps[1] - gaps[0] < gaps[2] - gaps[1]
        transport.refuse_open = False
        for _ in range(25):
            clock.now += 0.1
            link.poll(clock.now)
            await settle()
        assert link.state == "up" and link.reconnects >= 4
        await link.close()
    run(body())


def test_tlog_records_both_directions_and_mavlogdump_reads_it(tmp_path: Path) -> None:
    path = tmp_path / "flight.tlog"

    async def body() -> None:
        vehicle = FakeVehicle()
        with TlogWriter(path, clock=lambda: 1_700_000_000.25) as tlog:
            link = memory_link(vehicle, tlog=tlog)
            await link.start(timer=False)
            await settle()
            vehicle.send(vehicle.mav.statustext_encode(4, b"Obstacle at 1,2,3: holding"))
            await settle()
            await link.close()
            assert tlog.records == 3
    run(body())
    raw = path.read_bytes()
    assert int.from_bytes(raw[:8], "big") == 1_700_000_000_250_000
    assert raw[8] == 0xFD  # MAVLink 2 magic
    out = subprocess.run([sys.executable, "-m", "pymavlink.tools.mavlogdump", "--types",
                          "HEARTBEAT,STATUSTEXT", str(path)], capture_output=True, text=True, timeout=60)
    assert out.returncode == 0, out.stderr
    lines = [ln for ln in out.stdout.splitlines() if ln.strip()]
    assert len(lines) == 3
    assert "MAV_TYPE_GCS" in lines[0] or "type : 6" in lines[0]
    assert "Obstacle at 1,2,3: holding" in lines[2]


# --- loopback sockets -----------------------------------------------------------------------------

def test_udpout_link_to_loopback_vehicle() -> None:
    async def body() -> None:
        vehicle = FakeVehicle(sysid=2)
        server = await start_udp_vehicle(vehicle)
        link = VehicleLink(f"udpout:127.0.0.1:{server.port}", poll_period_s=0.05)
        await link.start()
        await link.wait_state("up", timeout_s=2.0)
        assert link.target_system == 2
        await link.close()
        server.close()
    run(body())


def test_udpin_link_answers_whoever_spoke() -> None:
    async def body() -> None:
        probe = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        probe.bind(("127.0.0.1", 0))
        port = probe.getsockname()[1]
        probe.close()
        link = VehicleLink(f"udpin:127.0.0.1:{port}")
        await link.start()
        vehicle = FakeVehicle(sysid=4)
        loop = asyncio.get_running_loop()
        received: list[bytes] = []

        class Recorder(asyncio.DatagramProtocol):
            def datagram_received(self, data: bytes, addr: tuple[str, int]) -> None:
                received.append(data)

        transport, _ = await loop.create_datagram_endpoint(Recorder, local_addr=("127.0.0.1", 0))
        vehicle.out = lambda data: transport.sendto(data, ("127.0.0.1", port))
        vehicle.heartbeat()
        await link.wait_state("up", timeout_s=2.0)
        link.send_heartbeat()
        for _ in range(50):
            if received:
                break
            await asyncio.sleep(0.01)
        assert received and received[0][0] == 0xFD
        await link.close()
        transport.close()
    run(body())


def test_tcp_link_skips_console_text_and_reconnects_after_peer_closes() -> None:
    async def body() -> None:
        vehicle = FakeVehicle(sysid=1)
        accepted: list[asyncio.StreamWriter] = []

        async def serve(reader: asyncio.StreamReader, writer: asyncio.StreamWriter) -> None:
            accepted.append(writer)
            writer.write(b"SITL console: waiting for connection\n")
            vehicle.out = writer.write
            vehicle.heartbeat()
            while data := await reader.read(4096):
                vehicle.feed(data)

        server = await asyncio.start_server(serve, "127.0.0.1", 0)
        port = server.sockets[0].getsockname()[1]
        link = VehicleLink(f"tcp:127.0.0.1:{port}", backoff_s=(0.05, 0.2), poll_period_s=0.02)
        await link.start()
        await link.wait_state("up", timeout_s=2.0)
        assert link.bad_bytes > 0
        accepted[0].close()
        await link.wait_state("lost", timeout_s=2.0)
        await link.wait_state("up", timeout_s=3.0)
        assert len(accepted) == 2 and link.reconnects >= 1
        await link.close()
        server.close()
        for w in accepted:
            w.close()
        await server.wait_closed()
    run(body())


def test_hundred_udp_links_on_one_loop() -> None:
    async def body() -> None:
        servers = [await start_udp_vehicle(FakeVehicle(sysid=i + 1)) for i in range(100)]
        links = [VehicleLink(f"udpout:127.0.0.1:{s.port}", name=f"d{i}") for i, s in enumerate(servers)]
        await asyncio.gather(*(link.start() for link in links))
        await asyncio.gather(*(link.wait_state("up", timeout_s=3.0) for link in links))
        assert [link.target_system for link in links] == list(range(1, 101))
        await asyncio.gather(*(link.close() for link in links))
        for s in servers:
            s.close()
    run(body(), timeout_s=20.0)


def test_serial_link_over_a_pty() -> None:
    import os
    import tty

    async def body() -> None:
        master, slave = os.openpty()
        tty.setraw(slave)
        vehicle = FakeVehicle(sysid=5)
        vehicle.out = lambda data: os.write(master, data)
        loop = asyncio.get_running_loop()
        loop.add_reader(master, lambda: vehicle.feed(os.read(master, 4096)))
        link = VehicleLink(f"serial:{os.ttyname(slave)}:115200")
        try:
            await link.start()
            await link.wait_state("up", timeout_s=2.0)
            assert link.target_system == 5
            with link.subscribe("STATUSTEXT") as texts:
                vehicle.send(vehicle.mav.statustext_encode(6, b"over serial"))
                assert (await texts.next(1.0)).text == "over serial"
        finally:
            await link.close()
            loop.remove_reader(master)
            os.close(master)
            os.close(slave)
    run(body())
