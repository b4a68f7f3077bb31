"""A vehicle's messages count only from its address; the link binds loopback for a loopback vehicle."""

from __future__ import annotations

import asyncio
import socket

from pymavlink.dialects.v20 import ardupilotmega as M

from groundctl.link import VehicleLink
from groundctl.transport import UdpTransport
from tests.groundctl.fakes import FakeVehicle, start_udp_vehicle


def heartbeat_from(sysid: int) -> bytes:
    mav = M.MAVLink(None, srcSystem=sysid, srcComponent=1)
    return bytes(M.MAVLink_heartbeat_message(M.MAV_TYPE_QUADROTOR, M.MAV_AUTOPILOT_ARDUPILOTMEGA, 0, 0,
                                             M.MAV_STATE_STANDBY, 3).pack(mav))


def test_udpout_hears_only_its_vehicle_and_binds_loopback() -> None:
    async def body() -> None:
        vehicle = FakeVehicle(sysid=2)
        server = await start_udp_vehicle(vehicle)
        link = VehicleLink(f"udpout:127.0.0.1:{server.port}", poll_period_s=0.05)
        await link.start()
        transport = link.transport
        assert isinstance(transport, UdpTransport)
        assert transport._sock is not None
        local = transport._sock.getsockname()
        assert local[0] == "127.0.0.1", local
        with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as spoofer:
            for _ in range(20):  # the vehicle's sysid, from another port: must not bring the link up
                spoofer.sendto(heartbeat_from(2), local)
                await asyncio.sleep(0.005)
        assert transport.foreign_datagrams == 20
        await link.wait_state("up", timeout_s=2.0)  # the real vehicle answers our heartbeats
        assert link.target_system == 2
        await link.close()
        server.close()
    asyncio.run(asyncio.wait_for(body(), 10))


def test_udpin_locks_to_the_first_sender() -> None:
    async def body() -> None:
        with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as probe:
            probe.bind(("127.0.0.1", 0))
            port = probe.getsockname()[1]
        link = VehicleLink(f"udpin:127.0.0.1:{port}")
        await link.start()
        transport = link.transport
        assert isinstance(transport, UdpTransport)
        with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as first, \
                socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as second:
            first.sendto(heartbeat_from(3), ("127.0.0.1", port))
            await link.wait_state("up", timeout_s=2.0)
            for _ in range(5):
                second.sendto(heartbeat_from(9), ("127.0.0.1", port))
            await asyncio.sleep(0.2)
            assert transport.foreign_datagrams == 5
            assert link.target_system == 3
            first.settimeout(2.0)
            link.send_heartbeat()
            data, _ = first.recvfrom(1000)  # answers go to the first sender only
            assert data[0] == 0xFD
        await link.close()
    asyncio.run(asyncio.wait_for(body(), 10))
