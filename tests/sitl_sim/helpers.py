"""Test helpers: missions built in code, the emulator in a thread, and a small pymavlink UDP client."""

from __future__ import annotations

import queue
import re
import socket
import threading
import time
from collections.abc import Callable, Iterable, Iterator
from contextlib import contextmanager
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from planner.missionfile.model import DroneSpec, Event, Mission, RunOptions
from planner.world.grid import World, empty_world
from planner.world.types import Cell
from sitl_sim.engine import SimOptions, Simulation
from sitl_sim.faults import FaultModel
from sitl_sim.mav import mavlink
from sitl_sim.udp import UdpServer

GCS_SYSID = 255
OPEN_CLIENTS: list[Client] = []
"""Every Client not yet closed (conftest closes them after each test, pass or fail)."""


def free_port_block(n: int) -> int:
    """A base port with n consecutive free UDP ports on 127.0.0.1 (bind port 0, then probe upwards)."""
    for _ in range(50):
        probe = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        probe.bind(("127.0.0.1", 0))
        base = probe.getsockname()[1]
        probe.close()
        if base + n >= 65535:
            continue
        socks = []
        try:
            for i in range(n):
                s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
                socks.append(s)
                s.bind(("127.0.0.1", base + i))
            return base
        except OSError:
            continue
        finally:
            for s in socks:
                s.close()
    raise RuntimeError("no free block of UDP ports")


def small_world(size: tuple[int, int, int] = (8, 8, 4), **kwargs: Any) -> World:
    return empty_world(size, **kwargs)


def make_mission(
    drones: list[DroneSpec],
    world: World | None = None,
    events: tuple[Event, ...] = (),
    step_s: float = 1.0,
    rate: float = 20.0,
    name: str = "test",
) -> Mission:
    return Mission(
        "<test>", name, world or small_world(), tuple(drones), events, RunOptions(step_s=step_s, rate=rate)
    )


@dataclass
class Running:
    sim: Simulation
    server: UdpServer
    base_port: int
    summary_path: Path
    thread: threading.Thread
    stop: threading.Event = field(default_factory=threading.Event)


@contextmanager
def running_emulator(
    mission: Mission,
    tmp_path: Path,
    *,
    rate: float = 20.0,
    boot_s: float = 0.3,
    loss: float = 0.0,
    latency_ms: float = 0.0,
    signing_key: bytes | None = None,
    kills: dict[str, int] | None = None,
    stream_defaults: bool = False,
    seed: int = 1,
) -> Iterator[Running]:
    """The emulator serving ``mission`` in a thread, always stopped and closed at the end."""
    base = free_port_block(len(mission.drones))
    summary = tmp_path / "summary.json"
    options = SimOptions(
        rate=rate,
        boot_s=boot_s,
        stream_defaults=stream_defaults,
        signing_key=signing_key,
        kills=kills or {},
        summary_path=summary,
    )
    sim = Simulation(mission, options, time.monotonic())
    server = UdpServer(sim, base, FaultModel(loss, latency_ms / 1000.0, seed))
    stop = threading.Event()
    thread = threading.Thread(target=server.run, kwargs={"should_stop": stop.is_set}, daemon=True)
    run = Running(sim, server, base, summary, thread, stop)
    thread.start()
    try:
        yield run
    finally:
        stop.set()
        thread.join(timeout=10)
        server.close()


class Client:
    """A minimal ground-station link to one vehicle (udpout: it sends first), MAVLink 2 via pymavlink."""

    def __init__(self, port: int, *, signing_key: bytes | None = None, sysid: int = GCS_SYSID) -> None:
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        OPEN_CLIENTS.append(self)
        self.sock.connect(("127.0.0.1", port))
        self.sock.settimeout(0.05)
        self.mav = mavlink.MAVLink(self, srcSystem=sysid, srcComponent=190)
        self.mav.robust_parsing = True
        if signing_key is not None:
            self.mav.signing.secret_key = signing_key
            self.mav.signing.sign_outgoing = True
            self.mav.signing.link_id = 1
            self.mav.signing.timestamp = int((time.time() - 1420070400) * 1e5)
        self.target = port
        self.pending: list[Any] = []
        self.raw: list[bytes] = []

    def write(self, data: bytes) -> None:
        try:
            self.sock.send(data)
        except OSError:
            pass

    def send(self, msg: Any) -> None:
        self.mav.send(msg)

    def heartbeat(self) -> None:
        self.send(
            mavlink.MAVLink_heartbeat_message(mavlink.MAV_TYPE_GCS, mavlink.MAV_AUTOPILOT_INVALID, 0, 0, 0, 3)
        )

    def _pump(self) -> None:
        try:
            data = self.sock.recv(65535)
        except (TimeoutError, BlockingIOError, ConnectionRefusedError):
            return
        self.raw = [*self.raw[-50:], data]
        for msg in self.mav.parse_buffer(data) or []:
            if msg.get_type() != "BAD_DATA":
                self.pending.append(msg)

    def recv(
        self, kinds: str | tuple[str, ...], timeout: float = 2.0, cond: Callable[[Any], bool] | None = None
    ) -> Any | None:
        """The next message of one of ``kinds`` (matching ``cond``), or None after ``timeout``."""
        if isinstance(kinds, str):
            kinds = (kinds,)
        deadline = time.monotonic() + timeout
        while True:
            for i, msg in enumerate(self.pending):
                if msg.get_type() in kinds and (cond is None or cond(msg)):
                    del self.pending[i]
                    return msg
            self.pending = self.pending[-2000:]
            if time.monotonic() >= deadline:
                return None
            self._pump()

    def command(
        self, sysid: int, cmd: int, *params: float, timeout: float = 1.0, retries: int = 5
    ) -> Any | None:
        """COMMAND_LONG with retries until its COMMAND_ACK; the ACK or None."""
        p = list(params) + [0.0] * (7 - len(params))
        for attempt in range(retries):
            self.send(mavlink.MAVLink_command_long_message(sysid, 1, cmd, attempt, *p))
            ack = self.recv("COMMAND_ACK", timeout, cond=lambda m: m.command == cmd)
            if ack is not None:
                return ack
        return None

    def set_mode(self, sysid: int, mode: int) -> Any | None:
        return self.command(
            sysid, mavlink.MAV_CMD_DO_SET_MODE, mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, mode
        )

    def drain(self) -> None:
        """Forget everything received so far, including datagrams still in the socket buffer."""
        self.sock.setblocking(False)
        try:
            while True:
                self.sock.recv(65535)
        except (BlockingIOError, ConnectionRefusedError):
            pass
        finally:
            self.sock.settimeout(0.05)
        self.pending.clear()

    def close(self) -> None:
        self.sock.close()
        if self in OPEN_CLIENTS:
            OPEN_CLIENTS.remove(self)

    def __enter__(self) -> Client:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


def upload_mission(
    client: Client, sysid: int, items: list[Any], timeout: float = 20.0, mission_type: int = 0,
    retry_until_ready: bool = True,
) -> int | None:
    """Upload MISSION_ITEM_INT messages as a ground station would (retrying on its side); the ACK type.

    On silence it repeats what it sent last (the count, or the last item, so a lost ACK is sent again). A
    NO_SPACE answer (the vehicle is still booting) is retried until ready unless ``retry_until_ready`` is off.
    """
    deadline = time.monotonic() + timeout
    last: Any = mavlink.MAVLink_mission_count_message(sysid, 1, len(items), mission_type)
    client.send(last)
    last_sent = time.monotonic()
    while time.monotonic() < deadline:
        msg = client.recv(("MISSION_REQUEST_INT", "MISSION_REQUEST", "MISSION_ACK"), 0.1)
        if msg is None:
            if time.monotonic() - last_sent > 0.5:
                client.send(last)
                last_sent = time.monotonic()
            continue
        if msg.get_type() == "MISSION_ACK":
            if msg.type == mavlink.MAV_MISSION_NO_SPACE and retry_until_ready:
                # Not ready yet (ArduCopter answers an upload during boot so): try again, as a GCS waits for it.
                time.sleep(0.1)
                last = mavlink.MAVLink_mission_count_message(sysid, 1, len(items), mission_type)
                client.send(last)
                last_sent = time.monotonic()
                continue
            return int(msg.type)
        last = items[msg.seq]
        client.send(last)
        last_sent = time.monotonic()
    return None


def download_mission(client: Client, sysid: int, timeout: float = 20.0) -> list[Any] | None:
    """Download the mission with MISSION_REQUEST_LIST / MISSION_REQUEST_INT, retrying each request."""
    deadline = time.monotonic() + timeout
    count = None
    while count is None and time.monotonic() < deadline:
        client.send(mavlink.MAVLink_mission_request_list_message(sysid, 1, 0))
        msg = client.recv("MISSION_COUNT", 0.3)
        count = None if msg is None else int(msg.count)
    if count is None:
        return None
    items: list[Any] = []
    while len(items) < count and time.monotonic() < deadline:
        seq = len(items)
        client.send(mavlink.MAVLink_mission_request_int_message(sysid, 1, seq, 0))
        msg = client.recv("MISSION_ITEM_INT", 0.3, cond=lambda m, s=seq: m.seq == s)
        if msg is not None:
            items.append(msg)
    client.send(mavlink.MAVLink_mission_ack_message(sysid, 1, mavlink.MAV_MISSION_ACCEPTED, 0))
    return items if len(items) == count else None


def route_items(
    sysid: int,
    frame: Any,
    start: Cell,
    cells: list[Cell],
    goal: Cell,
    waits: set[int] | None = None,
    step_s: float = 1.0,
) -> list[Any]:
    """The documented upload: home, NAV_TAKEOFF to the start cell, one waypoint per route step, NAV_LAND."""
    waits = waits or set()
    items: list[Any] = []

    def add(command: int, cell: Cell, hold: float = 0.0, rel_alt: float | None = None) -> None:
        lat, lon, alt = frame.cell_to_geo(cell)
        z = (alt - frame.origin_alt_m) if rel_alt is None else rel_alt
        items.append(
            mavlink.MAVLink_mission_item_int_message(
                sysid,
                1,
                len(items),
                mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT,
                command,
                0,
                1,
                hold,
                0,
                0,
                0,
                round(lat * 1e7),
                round(lon * 1e7),
                z,
                0,
            )
        )

    add(mavlink.MAV_CMD_NAV_WAYPOINT, start, rel_alt=0.0)
    add(mavlink.MAV_CMD_NAV_TAKEOFF, start)
    for k, cell in enumerate(cells, start=1):
        add(mavlink.MAV_CMD_NAV_WAYPOINT, cell, hold=step_s if k in waits else 0.0)
    add(mavlink.MAV_CMD_NAV_LAND, goal, rel_alt=0.0)
    return items


def wait_ready(client: Client, sysid: int, timeout: float = 5.0) -> bool:
    """Poll SYS_STATUS (requested) until the prearm-check health bit is set."""
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        client.command(
            sysid, mavlink.MAV_CMD_REQUEST_MESSAGE, mavlink.MAVLINK_MSG_ID_SYS_STATUS, timeout=0.3, retries=1
        )
        msg = client.recv("SYS_STATUS", 0.3)
        if msg is not None and msg.onboard_control_sensors_health & mavlink.MAV_SYS_STATUS_PREARM_CHECK:
            return True
    return False


def blocked_world(size: tuple[int, int, int], cells: list[Cell], **kwargs: Any) -> World:
    blocked = np.zeros(size, dtype=bool)
    for c in cells:
        blocked[c] = True
    return World(size=size, blocked=blocked, **kwargs)


def fly(client: Client, sysid: int, items: list[Any]) -> None:
    """Upload, wait until ready, GUIDED, arm, AUTO (the documented sequence), asserting each step."""
    from sitl_sim.mav import AUTO, GUIDED

    assert upload_mission(client, sysid, items) == mavlink.MAV_MISSION_ACCEPTED
    assert wait_ready(client, sysid)
    for cmd in (
        lambda: client.set_mode(sysid, GUIDED),
        lambda: client.command(sysid, mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 1),
        lambda: client.set_mode(sysid, AUTO),
    ):
        ack = cmd()
        assert ack is not None and ack.result == mavlink.MAV_RESULT_ACCEPTED


def wait_for(predicate: Callable[[], bool], timeout: float) -> bool:
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if predicate():
            return True
        time.sleep(0.05)
    return predicate()


MAVPROXY_PROMPT = re.compile(r"^(?:[A-Z0-9_]+> )+")
"""MAVProxy's prompt ("MAV> ", a mode's "STABILIZE> "), written without a newline: the next output line starts
with it whenever the prompt came first."""


def read_mavproxy_lines(stream: Iterable[str], lines: queue.Queue[str]) -> None:
    """A reader thread's body: MAVProxy's output lines into ``lines``, its prompts stripped."""
    # The test closes the pipe when it ends, possibly while this thread is between reads.
    try:
        for line in stream:
            lines.put(MAVPROXY_PROMPT.sub("", line))
    except ValueError:
        pass
