"""Scripted fake vehicles for the ground-station tests (MAVLink peers over the in-memory transport or UDP) and a
wall clock they set by hand."""

from __future__ import annotations

import asyncio
import random
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

from pymavlink.dialects.v20 import ardupilotmega as mavlink2

from groundctl.link import VehicleLink
from groundctl.transport import MemoryPeer, MemoryTransport

M = mavlink2


class FakeClock:
    """A wall clock standing at ``now`` (seconds) until a test moves it."""

    def __init__(self) -> None:
        self.now = 100.0

    def __call__(self) -> float:
        return self.now


@dataclass
class FakeVehicle:
    """An event-driven ArduCopter-ish vehicle: it answers what it receives, it has no timers of its own.

    Fault knobs: ``reorder`` requests items out of order and twice, ``old_requests`` uses MISSION_REQUEST,
    ``reject_upload`` answers the last item with that MISSION_ACK code, ``command_results`` maps a MAV_CMD to
    the result to answer (default ACCEPTED), ``in_progress`` cmds first answer IN_PROGRESS, ``silent_cmds``
    are never answered, ``ardupilot_rewrites`` reports frame 6 as 3 and item 0 as home on download.
    """

    sysid: int = 1
    compid: int = 1
    reorder: bool = False
    old_requests: bool = False
    reject_upload: int | None = None
    ardupilot_rewrites: bool = True
    command_results: dict[int, int] = field(default_factory=dict)
    in_progress: set[int] = field(default_factory=set)
    silent_cmds: set[int] = field(default_factory=set)
    support_mission_cmd_current: bool = True
    params: dict[str, float] = field(default_factory=lambda: {"SIM_T0": -1.0, "WPNAV_SPEED": 1000.0})
    read_only: set[str] = field(default_factory=set)
    corrupt_download: bool = False
    old_items: bool = False
    """Answer download requests with the float MISSION_ITEM, as old autopilots do."""
    send_home: bool = True
    """False: HOME_POSITION only on request (MAV_CMD_REQUEST_MESSAGE), as some autopilots do."""
    home: tuple[int, int, float] = (473977000, 85456000, 0.0)
    out: Callable[[bytes], None] = lambda data: None
    """Where the vehicle's bytes go (set by the harness)."""

    def __post_init__(self) -> None:
        self.mav = M.MAVLink(None, srcSystem=self.sysid, srcComponent=self.compid)
        self.mav.robust_parsing = True
        self.mission: list[Any] = []
        self.received: list[Any] = []
        self.custom_mode = 0
        self.armed = False
        self.current_seq = 0
        self.confirmations: list[tuple[int, int]] = []
        self.alive = True
        self._incoming: list[Any] | None = None
        self._incoming_count = 0
        self._order: list[int] = []
        self._type = 0

    # --- wire -------------------------------------------------------------------------------------------

    def send(self, msg: Any) -> None:
        if self.alive:
            buf = msg.pack(self.mav)
            self.mav.seq = (self.mav.seq + 1) % 256
            self.out(bytes(buf))

    def feed(self, data: bytes) -> None:
        for msg in self.mav.parse_buffer(data) or ():
            if self.alive and msg.get_type() != "BAD_DATA":
                self.received.append(msg)
                self.handle(msg)

    def heartbeat(self) -> None:
        base = M.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED | (M.MAV_MODE_FLAG_SAFETY_ARMED if self.armed else 0)
        self.send(self.mav.heartbeat_encode(M.MAV_TYPE_QUADROTOR, M.MAV_AUTOPILOT_ARDUPILOTMEGA, base,
                                            self.custom_mode, M.MAV_STATE_STANDBY))

    def send_ready_state(self, ready: bool) -> None:
        """The four messages ArduPilot's readiness is judged from (home only once ready)."""
        health = M.MAV_SYS_STATUS_PREARM_CHECK if ready else 0
        ekf = 0x3FF if ready else M.EKF_ATTITUDE
        self.send(self.mav.sys_status_encode(0, 0, health, 0, 12600, -1, 80, 0, 0, 0, 0, 0, 0))
        self.send(self.mav.ekf_status_report_encode(ekf, 0, 0, 0, 0, 0))
        fix = 3 if ready else 1
        self.send(self.mav.gps_raw_int_encode(0, fix, self.home[0], self.home[1], 0, 0, 0, 0, 0, 9))
        if ready and self.send_home:
            self._home()

    def _home(self) -> None:
        lat, lon, _ = self.home
        self.send(self.mav.home_position_encode(lat, lon, 0, 0, 0, 0, [1, 0, 0, 0], 0, 0, 0))

    def of_type(self, name: str) -> list[Any]:
        return [m for m in self.received if m.get_type() == name]

    # --- behaviour --------------------------------------------------------------------------------------

    def _request(self, seq: int, mission_type: int = 0) -> None:
        if self.old_requests:
            self.send(self.mav.mission_request_encode(255, 190, seq, mission_type))
        else:
            self.send(self.mav.mission_request_int_encode(255, 190, seq, mission_type))

    def _ack(self, result: int, mission_type: int = 0) -> None:
        self.send(self.mav.mission_ack_encode(255, 190, result, mission_type))

    def handle(self, msg: Any) -> None:
        kind = msg.get_type()
        if kind == "HEARTBEAT":
            self.heartbeat()
        elif kind == "MISSION_COUNT":
            self._type = msg.mission_type
            self._incoming = [None] * msg.count
            self._incoming_count = msg.count
            if msg.count == 0:
                self.mission = []
                self._incoming = None
                self._ack(M.MAV_MISSION_ACCEPTED)
                return
            self._order = list(range(msg.count))
            if self.reorder and msg.count > 2:
                # ask for the last item first and the first item twice: the client must follow the seq
                self._order = [msg.count - 1, 0, 0] + list(range(1, msg.count - 1))
            self._request(self._order[0], self._type)
        elif kind in ("MISSION_ITEM_INT", "MISSION_ITEM") and self._incoming is not None:
            self._incoming[msg.seq] = msg
            while self._order and self._incoming[self._order[0]] is not None:
                self._order.pop(0)
                if self.reorder and self._order and self._order[0] == msg.seq:
                    self._request(self._order[0], self._type)  # repeated request for an item already received
                    return
            if self._order:
                self._request(self._order[0], self._type)
                return
            if self.reject_upload is not None:
                self._incoming = None
                self._ack(self.reject_upload)
                return
            self.mission, self._incoming = list(self._incoming), None
            self._ack(M.MAV_MISSION_ACCEPTED, self._type)
        elif kind == "MISSION_REQUEST_LIST":
            count = len(self.mission) if msg.mission_type == self._type else 0
            self.send(self.mav.mission_count_encode(255, 190, count, msg.mission_type))
        elif kind in ("MISSION_REQUEST_INT", "MISSION_REQUEST"):
            if msg.seq >= len(self.mission):
                self._ack(M.MAV_MISSION_INVALID_SEQUENCE)
                return
            it = self.mission[msg.seq]
            frame, x, y, z = it.frame, it.x, it.y, it.z
            if self.ardupilot_rewrites:
                if frame == M.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT:
                    frame = M.MAV_FRAME_GLOBAL_RELATIVE_ALT
                if msg.seq == 0 and msg.mission_type == M.MAV_MISSION_TYPE_MISSION:
                    x, y, z = self.home
            if self.corrupt_download and msg.seq > 0:
                z += 10.0
            if self.old_items:
                self.send(self.mav.mission_item_encode(255, 190, it.seq, frame, it.command, it.current,
                                                       it.autocontinue, it.param1, it.param2, it.param3,
                                                       it.param4, x / 1e7, y / 1e7, z, it.mission_type))
                return
            self.send(self.mav.mission_item_int_encode(255, 190, it.seq, frame, it.command, it.current,
                                                       it.autocontinue, it.param1, it.param2, it.param3,
                                                       it.param4, x, y, z, it.mission_type))
        elif kind == "MISSION_CLEAR_ALL":
            self.mission = []
            self._ack(M.MAV_MISSION_ACCEPTED)
        elif kind == "MISSION_SET_CURRENT":
            self.current_seq = msg.seq
            self.send(self.mav.mission_current_encode(msg.seq))
        elif kind == "MISSION_ACK":
            pass
        elif kind == "COMMAND_LONG":
            self._command(msg)
        elif kind == "PARAM_SET":
            if msg.param_id in self.params and msg.param_id not in self.read_only:
                self.params[msg.param_id] = msg.param_value
            if msg.param_id in self.params:
                self._param_value(msg.param_id)
        elif kind == "PARAM_REQUEST_READ":
            if msg.param_id in self.params:
                self._param_value(msg.param_id)

    def _param_value(self, name: str) -> None:
        names = sorted(self.params)
        self.send(self.mav.param_value_encode(name.encode(), self.params[name], M.MAV_PARAM_TYPE_REAL32,
                                              len(names), names.index(name)))

    def _command(self, msg: Any) -> None:
        cmd = msg.command
        self.confirmations.append((cmd, msg.confirmation))
        if cmd in self.silent_cmds:
            return
        if cmd == M.MAV_CMD_DO_SET_MISSION_CURRENT and not self.support_mission_cmd_current:
            result = M.MAV_RESULT_UNSUPPORTED
        else:
            result = self.command_results.get(cmd, M.MAV_RESULT_ACCEPTED)
        if cmd in self.in_progress:
            self.send(self.mav.command_ack_encode(cmd, M.MAV_RESULT_IN_PROGRESS, 50, 0, 255, 190))
        if result != M.MAV_RESULT_ACCEPTED:
            self.send(self.mav.statustext_encode(M.MAV_SEVERITY_CRITICAL, b"PreArm: Need 3D Fix"))
        elif cmd == M.MAV_CMD_DO_SET_MODE:
            self.custom_mode = int(msg.param2)
        elif cmd == M.MAV_CMD_COMPONENT_ARM_DISARM:
            self.armed = msg.param1 == 1
        elif cmd == M.MAV_CMD_DO_SET_MISSION_CURRENT:
            self.current_seq = int(msg.param1)
        self.send(self.mav.command_ack_encode(cmd, result, 0, 0, 255, 190))
        if result == M.MAV_RESULT_ACCEPTED and cmd == M.MAV_CMD_DO_SET_MISSION_CURRENT:
            self.send(self.mav.mission_current_encode(self.current_seq))
        if result == M.MAV_RESULT_ACCEPTED and cmd == M.MAV_CMD_REQUEST_MESSAGE and int(msg.param1) == 242:
            self._home()


def memory_link(vehicle: FakeVehicle, *, loss: float = 0.0, seed: int = 1, **link_kwargs: Any) -> VehicleLink:
    """A VehicleLink wired to ``vehicle`` through the in-memory transport, losing ``loss`` of the chunks."""
    peer = MemoryPeer()
    transport = MemoryTransport(peer)
    rng = random.Random(seed)
    peer.drop = lambda data, direction: rng.random() < loss
    peer.handler = vehicle.feed
    vehicle.out = peer.send
    return VehicleLink(transport, **link_kwargs)


class UdpFakeVehicle(asyncio.DatagramProtocol):
    """A FakeVehicle on a real loopback UDP port; replies to whoever spoke last (as the emulator does)."""

    def __init__(self, vehicle: FakeVehicle) -> None:
        self.vehicle = vehicle
        self.transport: asyncio.DatagramTransport | None = None
        self.peer: tuple[str, int] | None = None
        vehicle.out = self._out

    def _out(self, data: bytes) -> None:
        if self.transport is not None and self.peer is not None:
            self.transport.sendto(data, self.peer)

    def connection_made(self, transport: asyncio.BaseTransport) -> None:
        self.transport = transport  # type: ignore[assignment]

    def datagram_received(self, data: bytes, addr: tuple[str, int]) -> None:
        self.peer = addr
        self.vehicle.feed(data)

    @property
    def port(self) -> int:
        assert self.transport is not None
        return int(self.transport.get_extra_info("sockname")[1])

    def close(self) -> None:
        if self.transport is not None:
            self.transport.close()


async def start_udp_vehicle(vehicle: FakeVehicle, port: int = 0) -> UdpFakeVehicle:
    loop = asyncio.get_running_loop()
    _, proto = await loop.create_datagram_endpoint(lambda: UdpFakeVehicle(vehicle),
                                                   local_addr=("127.0.0.1", port))
    return proto
