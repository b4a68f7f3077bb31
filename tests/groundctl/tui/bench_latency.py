"""Key-press-to-redraw latency of the terminal UI while a fleet flies.

    python -m tests.groundctl.tui.bench_latency [--mission missions/fleet100.yaml] [--rate 10] [--out DIR]

Two runs in one process, so the figures compare like with like on this machine at this moment:
- peer: the UI alone, driven by the fake controller with 100 drones flying at the same step rate (the cost
  of the widgets themselves);
- real: the UI driving the real FleetController on the bundled emulator. The controller shares the
  app's asyncio loop, so its work delays key handling: that is what this measures. Keys are pressed
  from bring-up to the end of the flight and each press is filed under the phase it fell in: planning
  (drones up, the fleet being planned in the controller's worker thread), launch (uploads, arming,
  take-off, before mission step 0), flying (mission steps with drones in the air).

A thread presses + and - on a wall-clock schedule (as a terminal's input thread delivers keys, whether
or not the loop is busy). The latency of one press is the time from handing the key to the app's loop
until the compositor first draws the map for the new altitude (the first entry of
AirspaceMap.render_log after the press). The terminal write is skipped in headless mode; the tmux check
covers a real terminal.
"""

from __future__ import annotations

import asyncio
import statistics
import tempfile
import threading
import time
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import click
from textual import events

from benchmarks.command_line import read_options
from groundctl.fleet_state import FleetSnapshot
from groundctl.tui.app import FleetEngine, GroundctlApp
from tests.groundctl.tui.fake_controller import FakeController

TERMINAL = (160, 50)
INTERVAL_S = 0.1
"""A key press is due this often (plus a varying part, so presses meet every phase of the refresh timer)."""


class KeyPresser(threading.Thread):
    """Presses + and - on a wall-clock schedule from its own thread, the way a terminal's input thread
    delivers keys: a press is due every ``interval_s`` whether or not the app's loop is busy, so a stall of
    the loop shows up as latency instead of delaying the next press."""

    def __init__(self, app: GroundctlApp, interval_s: float) -> None:
        super().__init__(daemon=True, name="key-presser")
        self.app = app
        self.interval_s = interval_s
        self.samples: dict[str, list[float]] = {}
        self.stop = threading.Event()
        self.error: str | None = None

    def run(self) -> None:
        amap = self.app.main.airspace_map
        base = min(amap.altitude, amap.max_altitude - 1)
        due = time.perf_counter()
        index = 0
        while not self.stop.is_set():
            due += self.interval_s + (index % 7) * 0.011  # every phase of the 10 Hz refresh timer
            while time.perf_counter() < due and not self.stop.is_set():
                time.sleep(0.002)
            phase = phase_of(self.app.main.snapshot)
            if phase in (None, "done") or self.stop.is_set():
                continue
            target = base + 1 if index % 2 == 0 else base
            key = events.Key("plus", "+") if index % 2 == 0 else events.Key("minus", "-")
            start = time.perf_counter()
            self.app.call_from_thread(self.app.post_message, key)
            while True:
                drawn = [t for settings, t in list(amap.render_log) if t >= start and settings[0] == target]
                if drawn:
                    break
                if time.perf_counter() > start + 10.0:
                    self.error = f"press {index}: the map never redrew at z={target}"
                    return
                time.sleep(0.0005)
            self.samples.setdefault(phase, []).append((drawn[0] - start) * 1000.0)
            index += 1
            due = max(due, time.perf_counter())


def phase_of(snapshot: FleetSnapshot | None) -> str | None:
    if snapshot is None or not snapshot.drones:
        return None
    if snapshot.step < 0:
        busy = any(d.state not in ("connecting", "ready") for d in snapshot.drones)
        return "launch" if busy else "planning"
    if all(d.state in ("landed", "parked", "lost", "failed") for d in snapshot.drones):
        return "done"
    return "flying"


async def measure(engine: FleetEngine, timeout_s: float, stop_after_s: float | None = None
                  ) -> dict[str, list[float]]:
    """Press keys from bring-up until the flight is over (or ``stop_after_s`` of flying); latencies by
    phase."""
    app = GroundctlApp(engine)
    async with app.run_test(size=TERMINAL) as pilot:
        deadline = time.monotonic() + timeout_s
        while phase_of(app.main.snapshot) is None:
            if time.monotonic() > deadline or app.flight_done:
                raise RuntimeError("no drones came up")
            await pilot.pause(0.05)
        presser = KeyPresser(app, INTERVAL_S)
        presser.start()
        flying_since: float | None = None
        while time.monotonic() < deadline and not app.flight_done and presser.is_alive():
            phase = phase_of(app.main.snapshot)
            if phase == "done":
                break
            if phase == "flying":
                flying_since = flying_since or time.monotonic()
                if stop_after_s is not None and time.monotonic() - flying_since > stop_after_s:
                    break
            await pilot.pause(0.05)
        presser.stop.set()
        # The presser may be waiting for a frame: keep the loop running while it finishes.
        while presser.is_alive():
            await pilot.pause(0.05)
        if presser.error:
            raise RuntimeError(presser.error)
        engine.shutdown(False)
        end = time.monotonic() + 60
        while not app.flight_done and time.monotonic() < end:
            await pilot.pause(0.1)
    return presser.samples


def summary(latencies: list[float]) -> dict[str, float]:
    ordered = sorted(latencies)
    return {"presses": float(len(ordered)), "p50_ms": statistics.median(ordered),
            "p95_ms": ordered[max(0, round(0.95 * len(ordered)) - 1)], "max_ms": ordered[-1]}


def show(name: str, latencies: list[float]) -> dict[str, float]:
    figures = summary(latencies)
    print(f"{name:15} {figures['presses']:4.0f} presses  p50 {figures['p50_ms']:7.1f} ms  "
          f"p95 {figures['p95_ms']:7.1f} ms  max {figures['max_ms']:7.1f} ms", flush=True)
    return figures


@dataclass(frozen=True)
class LatencyOptions:
    """The command line, as click read it."""

    mission: str
    rate: float
    no_real: bool
    out: str | None
    timeout_s: float


def parse_command_line(argv: Sequence[str] | None = None) -> LatencyOptions:
    """Read ``argv`` (None: the process's arguments); a usage error exits 2 with one line, --help exits 0."""
    context: dict[str, object] = {"help_option_names": ["-h", "--help"]}

    @click.command(help=__doc__.splitlines()[0], context_settings=context)
    @click.option("--mission", default="missions/fleet100.yaml", show_default=True)
    @click.option("--rate", type=float, default=10.0, show_default=True)
    @click.option("--no-real", is_flag=True, help="only the peer run")
    @click.option("--out", default=None, help="keep the flight's records here (default: a temp dir)")
    @click.option("--timeout-s", type=float, default=900.0, show_default=True, help="limit for the whole real run")
    def read(mission: str, rate: float, no_real: bool, out: str | None, timeout_s: float) -> LatencyOptions:
        return LatencyOptions(mission, rate, no_real, out, timeout_s)

    return read_options(read, argv, "python -m tests.groundctl.tui.bench_latency", LatencyOptions)

def main() -> None:
    args = parse_command_line()

    fake = FakeController(100, step_interval_s=1.0 / args.rate, endless=True)
    peer = show("peer flying", asyncio.run(measure(fake, 60, stop_after_s=6.0))["flying"])
    if args.no_real:
        return
    from groundctl.controller import FleetController
    from planner.missionfile.loader import load_mission

    mission = load_mission(Path(args.mission))
    with tempfile.TemporaryDirectory(prefix="groundctl-tui-bench-") as scratch:
        out = Path(args.out) if args.out else Path(scratch)
        controller = FleetController(mission, out_dir=out, rate=args.rate)
        phases = asyncio.run(measure(controller, args.timeout_s))
    figures = {name: show(f"real {name}", phases[name]) for name in ("planning", "launch", "flying")
               if phases.get(name)}
    if "flying" in figures:
        real = figures["flying"]
        print(f"ratio real/peer while flying: p50 {real['p50_ms'] / peer['p50_ms']:.2f}  "
              f"p95 {real['p95_ms'] / peer['p95_ms']:.2f}")


if __name__ == "__main__":
    main()
