"""``python -m benchmarks.emulator``: N flying vehicles in one process with default telemetry, steps/s and CPU.

The emulator runs in this process; a child process plays one ground-station client per vehicle (it asks
for the default streams like MAVProxy, 4 Hz for every group, and drains the telemetry). Printed: steps per
second achieved against the rate asked, the emulator's CPU share, datagrams per second, and the same fleet
ticked without sockets or telemetry (the peer: how much of the CPU is the flight physics).
"""

from __future__ import annotations

import socket
import subprocess
import sys
import tempfile
import textwrap
import time
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import click
import numpy as np

from benchmarks.command_line import read_options
from planner.missionfile.model import DroneSpec, Mission, RunOptions
from planner.world.grid import FuelParams, World
from planner.world.types import Cell
from planner.world.wind import seeded_schedule
from sitl_sim.engine import SimOptions, Simulation
from sitl_sim.items import StoredItem
from sitl_sim.mav import AUTO, GUIDED, mavlink
from sitl_sim.udp import UdpServer

SIZE = (30, 30, 30)
CLIENT = textwrap.dedent("""
    import socket, sys, time, selectors
    base, n, seconds, hz = int(sys.argv[1]), int(sys.argv[2]), float(sys.argv[3]), float(sys.argv[4])
    from sitl_sim.mav import mavlink
    sel = selectors.DefaultSelector()
    socks = []
    for i in range(n):
        s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        s.connect(("127.0.0.1", base + i))
        s.setblocking(False)
        mav = mavlink.MAVLink(None, srcSystem=255, srcComponent=190)
        hello = mavlink.MAVLink_heartbeat_message(6, 8, 0, 0, 0, 3).pack(mav)
        streams = mavlink.MAVLink_request_data_stream_message(i + 1, 1, 0, int(hz), 1).pack(mav)
        s.send(hello); s.send(streams)
        sel.register(s, selectors.EVENT_READ)
        socks.append((s, hello))
    got = 0
    end = time.monotonic() + seconds
    next_hb = time.monotonic() + 1.0
    while time.monotonic() < end:
        for key, _ in sel.select(0.05):
            try:
                while True:
                    key.fileobj.recv(65535); got += 1
            except OSError:  # BlockingIOError, or refused once the emulator has stopped
                pass
        if time.monotonic() >= next_hb:
            next_hb += 1.0
            for s, hello in socks:
                try:
                    s.send(hello)
                except OSError:
                    pass
    print(got)
""")


def bench_mission(n: int, seed: int = 1) -> Mission:
    """An empty 30^3 grid with seeded wind; n drones on distinct starts, huge tanks so they never land."""
    world = World(
        size=SIZE,
        blocked=np.zeros(SIZE, dtype=bool),
        fuel=FuelParams(capacity=1e9, refuel=0.0),
        wind=seeded_schedule(SIZE, seed=seed, period=5, epochs=20, bands=3),
    )
    drones = []
    for i in range(n):
        start = Cell(2 + (i % 10) * 3, 2 + (i // 10 % 10) * 3, 3 + (i // 100 % 3) * 8)
        drones.append(DroneSpec(f"v{i + 1}", start, Cell(start[0], start[1], start[2] + 1)))
    return Mission("<bench>", "bench", world, tuple(drones), (), RunOptions(step_s=1.0, rate=20.0))


def launch_all(sim: Simulation, now: float) -> None:
    """Give every vehicle a long zig-zag mission and start it in AUTO (protocol calls, no sockets)."""
    frame = sim.truth.world.frame
    for link in sim.links:
        v = link.v
        items = [
            StoredItem(0, 0, mavlink.MAV_CMD_NAV_WAYPOINT),
            StoredItem(1, 3, mavlink.MAV_CMD_NAV_TAKEOFF, z=(v.cell[2] + 0.5) * frame.cell_up_m),
        ]
        for k in range(200):
            # up and down its own column: columns are 3 cells apart, so only the wind brings two together
            cell = Cell(v.cell[0], v.cell[1], v.cell[2] + (4 if k % 2 == 0 else 0))
            lat, lon, alt = frame.cell_to_geo(cell)
            items.append(
                StoredItem(
                    len(items),
                    3,
                    mavlink.MAV_CMD_NAV_WAYPOINT,
                    x=round(lat * 1e7),
                    y=round(lon * 1e7),
                    z=alt - frame.origin_alt_m,
                )
            )
        link.missions._commit(0, items)
        link.set_mode(GUIDED)
        link.run_command(mavlink.MAV_CMD_COMPONENT_ARM_DISARM, [1, 0, 0, 0, 0, 0, 0], now)
        link.set_mode(AUTO)


def free_base(n: int) -> int:
    for _ in range(50):
        probe = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        probe.bind(("127.0.0.1", 0))
        base: int = probe.getsockname()[1]
        probe.close()
        if base + n < 65535:
            return base
    raise RuntimeError("no free ports")


def peer_ticks(n: int, steps: int) -> float:
    """CPU seconds per step of the same fleet ticked without sockets or telemetry."""
    sim = Simulation(bench_mission(n), SimOptions(boot_s=0.0, summary_path=_null_summary()), 0.0)
    launch_all(sim, 1.0)
    start = time.process_time()
    for _ in range(steps):
        sim.tick(1.0)
    return (time.process_time() - start) / steps


def _null_summary() -> Path:
    return Path(tempfile.mkdtemp(prefix="sitl_bench_")) / "summary.json"


@dataclass(frozen=True)
class EmulatorOptions:
    """The command line, as click read it."""

    vehicles: int
    rate: float
    seconds: float
    hz: float


def parse_command_line(argv: Sequence[str] | None = None) -> EmulatorOptions:
    """Read ``argv`` (None: the process's arguments); a usage error exits 2 with one line, --help exits 0."""
    context: dict[str, object] = {"help_option_names": ["-h", "--help"]}

    @click.command(help=__doc__, context_settings=context)
    @click.option("--vehicles", type=int, default=100, show_default=True)
    @click.option("--rate", type=float, default=20.0, show_default=True, help="steps per second asked")
    @click.option("--seconds", type=float, default=10.0, show_default=True)
    @click.option("--hz", type=float, default=4.0, show_default=True, help="stream rate the clients ask for")
    def read(vehicles: int, rate: float, seconds: float, hz: float) -> EmulatorOptions:
        return EmulatorOptions(vehicles, rate, seconds, hz)

    return read_options(read, argv, "python -m benchmarks.emulator", EmulatorOptions)


def main(argv: list[str] | None = None) -> int:
    args = parse_command_line(argv)
    n = args.vehicles
    mission = bench_mission(n)
    sim = Simulation(
        mission, SimOptions(rate=args.rate, boot_s=0.0, summary_path=_null_summary()), time.monotonic()
    )
    launch_all(sim, time.monotonic())
    server = None
    for _ in range(20):  # another program may hold a port of the block: try another block
        base = free_base(n)
        try:
            server = UdpServer(sim, base)
            break
        except OSError:
            continue
    if server is None:
        raise RuntimeError(f"no block of {n} free UDP ports on 127.0.0.1")
    client = subprocess.Popen(
        [sys.executable, "-c", CLIENT, str(base), str(n), str(args.seconds + 2), str(args.hz)],
        stdout=subprocess.PIPE,
        text=True,
    )
    try:
        time.sleep(0.5)
        sent_before = sum(link.mav.total_packets_sent for link in sim.links)
        steps_before = sim.sim_step
        wall0, cpu0 = time.monotonic(), time.process_time()
        target = steps_before + round(args.rate * args.seconds)
        server.run(should_stop=lambda: sim.sim_step >= target, duration_s=args.seconds * 3)
        wall, cpu = time.monotonic() - wall0, time.process_time() - cpu0
        steps = sim.sim_step - steps_before
        sent = sum(link.mav.total_packets_sent for link in sim.links) - sent_before
    finally:
        server.close()
        out, _ = client.communicate(timeout=30)
    airborne = sum(1 for v in sim.vehicles if v.airborne)
    peer = peer_ticks(n, 100)
    print(
        f"sitl_sim bench: {n} vehicles ({airborne} flying), asked {args.rate:g} steps/s, "
        f"streams {args.hz:g} Hz per group"
    )
    print(
        f"  steps/s achieved   {steps / wall:8.2f}  ({steps} steps in {wall:.2f} s, "
        f"{100 * steps / wall / args.rate:.1f}% of the rate asked, late ticks {server.ticks_late}, "
        f"max lag {server.max_lag_s * 1000:.1f} ms)"
    )
    print(f"  emulator CPU       {100 * cpu / wall:8.1f}% of one core ({cpu:.2f} s CPU)")
    print(f"  datagrams sent/s   {sent / wall:8.0f}  (client received {out.strip() or '?'} in total)")
    print(
        f"  peer: tick only    {peer * 1000:8.2f} ms CPU/step without sockets and telemetry; "
        f"full loop {cpu / max(steps, 1) * 1000:.2f} ms CPU/step (ratio {cpu / max(steps, 1) / peer:.2f}x)"
    )
    return 0


if __name__ == "__main__":
    sys.exit(main())
