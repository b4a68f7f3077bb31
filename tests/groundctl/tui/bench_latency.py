"""Key-press-to-redraw latency of the terminal UI while a fleet flies.

    python -m tests.groundctl.tui.bench_latency [--mission missions/fleet100.yaml] [--rate 10] [--presses 40]

Two runs in one process, so the figures compare like with like on this machine at this moment:
- peer: the UI alone, driven by the fake controller with as many drones at the same step rate (the cost
  of the widgets themselves);
- real: the UI driving the real FleetController on the bundled emulator (the controller shares the
  app's asyncio loop, so its per-step work delays key handling: that is what this measures).

The latency of one press is the time from handing the key to the app (as the terminal driver does)
until the map's strips for the new altitude are drawn inside the compositor's frame (the first entry of
AirspaceMap.render_log after the press). The terminal write is skipped in headless mode; the tmux check
covers a real terminal.
"""

from __future__ import annotations

import argparse
import asyncio
import statistics
import tempfile
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

from groundctl.fleet_state import FleetSnapshot
from groundctl.tui.app import FleetEngine, GroundctlApp
from tests.groundctl.tui.fake_controller import FakeController

TERMINAL = (160, 50)


async def press_latencies(app: GroundctlApp, pilot: Any, presses: int, gap_s: float) -> list[float]:
    """Press + and - alternately ``presses`` times; return each press's latency in milliseconds."""
    amap = app.main.airspace_map
    latencies: list[float] = []
    for i in range(presses):
        up = (i % 2 == 0) if amap.altitude < amap.max_altitude else False
        target = min(amap.max_altitude, max(0, amap.altitude + (1 if up else -1)))
        start = time.perf_counter()
        await pilot.press("plus" if up else "minus")
        deadline = start + 5.0
        while True:
            drawn = [t for settings, t in amap.render_log if t >= start and settings[0] == target]
            if drawn:
                break
            if time.perf_counter() > deadline:
                raise RuntimeError(f"press {i}: the map never redrew at z={target}")
            await asyncio.sleep(0.0005)
        latencies.append((drawn[0] - start) * 1000.0)
        # Spread the presses over the refresh timer's phase, as a person's would be.
        await asyncio.sleep(gap_s + (i % 7) * 0.013)
    return latencies


async def measure(engine: FleetEngine, presses: int, warmup_step: int, timeout_s: float,
                  during_planning: bool = False, label: str = "real") -> dict[str, dict[str, float]]:
    """Latency figures by phase: "flying" (from ``warmup_step`` on) and, if asked, "planning" (the drones
    are up but mission step 0 has not come: the controller is planning in its worker thread)."""
    app = GroundctlApp(engine)
    results: dict[str, dict[str, float]] = {}
    states: dict[str, int] = {}
    async with app.run_test(size=TERMINAL) as pilot:
        deadline = time.monotonic() + timeout_s

        async def wait_for(condition: Callable[[], bool], what: str) -> None:
            while not condition():
                if time.monotonic() > deadline or app.flight_done:
                    raise RuntimeError(f"{what} did not happen within {timeout_s} s")
                await pilot.pause(0.05)

        def snap_ok(check: Callable[[FleetSnapshot], bool]) -> Callable[[], bool]:
            return lambda: app.main.snapshot is not None and bool(app.main.snapshot.drones) and check(
                app.main.snapshot)

        if during_planning:
            await wait_for(snap_ok(lambda s: s.step < 0), "bring-up")
            results["planning"] = await phase(app, pilot, presses, lambda: app.main.snapshot.step < 0)
            show(f"{label} planning", results["planning"])
        await wait_for(snap_ok(lambda s: s.step >= warmup_step), f"step {warmup_step}")
        results["flying"] = await phase(app, pilot, presses, lambda: True)
        show(f"{label} flying", results["flying"])
        for drone in app.main.snapshot.drones:
            states[drone.state] = states.get(drone.state, 0) + 1
        print(f"{label} drone states at the end of the presses: {states}", flush=True)
        engine.shutdown(False)
        end = time.monotonic() + 60
        while not app.flight_done and time.monotonic() < end:
            await pilot.pause(0.1)
    return results


async def phase(app: GroundctlApp, pilot: Any, presses: int, still: Callable[[], bool]) -> dict[str, float]:
    """Press ``presses`` times (fewer if the phase ends) and summarise."""
    snap = app.main.snapshot
    step0, frames0, t0 = snap.step, app.frames, time.monotonic()
    latencies = []
    for _ in range(presses):
        if not still():
            break
        latencies.extend(await press_latencies(app, pilot, 1, 0.12))
    elapsed = time.monotonic() - t0
    snap = app.main.snapshot
    ordered = sorted(latencies)
    return {
        "presses": float(len(latencies)),
        "drones": float(len(snap.drones)),
        "flying": float(sum(d.state == "flying" for d in snap.drones)),
        "step": float(snap.step),
        "p50_ms": statistics.median(latencies),
        "p95_ms": ordered[max(0, round(0.95 * len(ordered)) - 1)],
        "max_ms": ordered[-1],
        "steps_per_s": (snap.step - step0) / elapsed,
        "frames_per_s": (app.frames - frames0) / elapsed,
    }


def show(name: str, figures: dict[str, float]) -> None:
    # Printed as soon as measured (flushed): a long run still reports what it has if it is cut short.
    print(f"{name:14} {figures['presses']:.0f} presses  step {figures['step']:.0f}  "
          f"drones {figures['drones']:.0f} (flying {figures['flying']:.0f})  "
          f"latency p50 {figures['p50_ms']:.1f} ms  p95 {figures['p95_ms']:.1f} ms  "
          f"max {figures['max_ms']:.1f} ms  "
          f"steps/s {figures['steps_per_s']:.1f}  frames/s {figures['frames_per_s']:.1f}", flush=True)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--mission", default="missions/fleet100.yaml")
    parser.add_argument("--rate", type=float, default=10.0)
    parser.add_argument("--presses", type=int, default=40)
    parser.add_argument("--no-real", action="store_true", help="only the peer run")
    parser.add_argument("--out", default=None, help="keep the flight's records here (default: a temp dir)")
    parser.add_argument("--timeout-s", type=float, default=900.0, help="limit for bring-up and planning")
    args = parser.parse_args()

    fake = FakeController(100, step_interval_s=1.0 / args.rate, endless=True)
    peer = asyncio.run(measure(fake, args.presses, 2, 30, label="peer"))["flying"]
    if args.no_real:
        return
    from groundctl.controller import FleetController
    from planner.mission import load_mission

    mission = load_mission(Path(args.mission))
    with tempfile.TemporaryDirectory(prefix="groundctl-tui-bench-") as scratch:
        out = Path(args.out) if args.out else Path(scratch)
        controller = FleetController(mission, out_dir=out, rate=args.rate)
        phases = asyncio.run(measure(controller, args.presses, 3, args.timeout_s, during_planning=True))
    real = phases["flying"]
    print(f"ratio real/peer: p50 {real['p50_ms'] / peer['p50_ms']:.2f}  "
          f"p95 {real['p95_ms'] / peer['p95_ms']:.2f}")


if __name__ == "__main__":
    main()
