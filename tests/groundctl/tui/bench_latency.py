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

The latency of one press is the time from handing the key to the app (as the terminal driver does)
until the compositor first draws the map for the new altitude (the first entry of
AirspaceMap.render_log after the press). The terminal write is skipped in headless mode; the tmux check
covers a real terminal.
"""

from __future__ import annotations

import argparse
import asyncio
import statistics
import tempfile
import time
from pathlib import Path
from typing import Any

from groundctl.fleet_state import FleetSnapshot
from groundctl.tui.app import FleetEngine, GroundctlApp
from tests.groundctl.tui.fake_controller import FakeController

TERMINAL = (160, 50)
GAP_S = 0.05
"""Pause between presses (plus a varying part, so presses fall at every phase of the refresh timer)."""


async def press_once(app: GroundctlApp, pilot: Any, index: int) -> float:
    """Press + or - once; return the latency in milliseconds."""
    amap = app.main.airspace_map
    up = index % 2 == 0 and amap.altitude < amap.max_altitude or amap.altitude == 0
    target = amap.altitude + (1 if up else -1)
    start = time.perf_counter()
    await pilot.press("plus" if up else "minus")
    while True:
        drawn = [t for settings, t in amap.render_log if t >= start and settings[0] == target]
        if drawn:
            return (drawn[0] - start) * 1000.0
        if time.perf_counter() > start + 10.0:
            raise RuntimeError(f"press {index}: the map never redrew at z={target}")
        await asyncio.sleep(0.0005)


def phase_of(snapshot: FleetSnapshot | None) -> str | None:
    if snapshot is None or not snapshot.drones:
        return None
    if snapshot.step < 0:
        busy = any(d.state in ("uploading", "takeoff", "flying") for d in snapshot.drones)
        return "launch" if busy else "planning"
    if any(d.state == "flying" for d in snapshot.drones):
        return "flying"
    return "done"


async def measure(engine: FleetEngine, timeout_s: float, stop_after_s: float | None = None
                  ) -> dict[str, list[float]]:
    """Press keys until the flight is over (or ``stop_after_s`` of flying); latencies by phase."""
    app = GroundctlApp(engine)
    samples: dict[str, list[float]] = {}
    async with app.run_test(size=TERMINAL) as pilot:
        deadline = time.monotonic() + timeout_s
        flying_since: float | None = None
        index = 0
        while time.monotonic() < deadline and not app.flight_done:
            phase = phase_of(app.main.snapshot)
            if phase is None:
                await pilot.pause(0.05)
                continue
            if phase == "done":
                break
            if phase == "flying":
                flying_since = flying_since or time.monotonic()
                if stop_after_s is not None and time.monotonic() - flying_since > stop_after_s:
                    break
            samples.setdefault(phase, []).append(await press_once(app, pilot, index))
            index += 1
            await asyncio.sleep(GAP_S + (index % 7) * 0.011)
        engine.shutdown(False)
        end = time.monotonic() + 60
        while not app.flight_done and time.monotonic() < end:
            await pilot.pause(0.1)
    return samples


def summary(latencies: list[float]) -> dict[str, float]:
    ordered = sorted(latencies)
    return {"presses": float(len(ordered)), "p50_ms": statistics.median(ordered),
            "p95_ms": ordered[max(0, round(0.95 * len(ordered)) - 1)], "max_ms": ordered[-1]}


def show(name: str, latencies: list[float]) -> dict[str, float]:
    figures = summary(latencies)
    print(f"{name:15} {figures['presses']:4.0f} presses  p50 {figures['p50_ms']:7.1f} ms  "
          f"p95 {figures['p95_ms']:7.1f} ms  max {figures['max_ms']:7.1f} ms", flush=True)
    return figures


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--mission", default="missions/fleet100.yaml")
    parser.add_argument("--rate", type=float, default=10.0)
    parser.add_argument("--no-real", action="store_true", help="only the peer run")
    parser.add_argument("--out", default=None, help="keep the flight's records here (default: a temp dir)")
    parser.add_argument("--timeout-s", type=float, default=900.0, help="limit for the whole real run")
    args = parser.parse_args()

    fake = FakeController(100, step_interval_s=1.0 / args.rate, endless=True)
    peer = show("peer flying", asyncio.run(measure(fake, 60, stop_after_s=6.0))["flying"])
    if args.no_real:
        return
    from groundctl.controller import FleetController
    from planner.mission import load_mission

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
