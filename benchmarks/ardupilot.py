"""Benchmark: a fleet of ArduCopter SITL copters flown by groundctl (default: missions/sitl5.yaml, speedup 5).

    ../shared/ardupilot/loopback python -m benchmarks.ardupilot [--mission M] [--speedup N] [--out DIR]

Prints, per drone, its arrival at its goal cell (vehicle mission time) against the plan, the deviation
replans, the minimum separation in metres between every pair (SITL's own SIM_STATE, and the telemetry
estimate) and to obstacles, and the CPU of the ground station against the SITL processes (the peer: the
autopilots it flies). Exit 0 only if the flight exits 0.
"""

from __future__ import annotations

import asyncio
import os
import sys
import time
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import click

from benchmarks.command_line import read_options
from groundctl.controller import FleetController
from planner.missionfile.loader import load_mission

ROOT = Path(__file__).resolve().parent.parent


@dataclass(frozen=True)
class ArdupilotBenchOptions:
    """The command line, as click read it."""

    mission: str
    speedup: float | None
    out: str


def parse_command_line(argv: Sequence[str] | None = None) -> ArdupilotBenchOptions:
    """Read ``argv`` (None: the process's arguments); a usage error exits 2 with one line, --help exits 0."""
    context: dict[str, object] = {"help_option_names": ["-h", "--help"]}

    @click.command(help=__doc__.splitlines()[0], context_settings=context)
    @click.option("--mission", default=str(ROOT / "missions" / "sitl5.yaml"), show_default=True)
    @click.option("--speedup", type=float, default=None, help="SITL speedup (default: the mission's)")
    @click.option("--out", default="flight-out/bench_ardupilot", show_default=True)
    def read(mission: str, speedup: float | None, out: str) -> ArdupilotBenchOptions:
        return ArdupilotBenchOptions(mission, speedup, out)

    return read_options(read, argv, "python -m benchmarks.ardupilot", ArdupilotBenchOptions)


def main(argv: list[str] | None = None) -> int:
    args = parse_command_line(argv)
    mission = load_mission(args.mission)
    ctl = FleetController(mission, out_dir=Path(args.out), sitl_speedup=args.speedup,
                          sitl_binary=None if mission.ardupilot is not None else os.environ.get("ARDUPILOT_BIN"))
    wall0, cpu0 = time.monotonic(), os.times()
    report = asyncio.run(ctl.run())
    wall_s = time.monotonic() - wall0
    cpu1 = os.times()
    real = report.real or {}
    sitl = real.get("sitl") or {}
    sitl_cpu = sum(sitl.get("cpu_s", [])) if isinstance(sitl, dict) else 0.0
    # The station: this process plus its own children (the planner processes); SITL is a child too, taken out.
    station_cpu = (cpu1.user - cpu0.user + cpu1.system - cpu0.system
                   + cpu1.children_user - cpu0.children_user + cpu1.children_system - cpu0.children_system
                   - sitl_cpu)
    speedup = real.get("speedup")
    print(f"{mission.name}: {len(report.drones)} ArduCopter SITL vehicles, speedup {speedup}, "
          f"{wall_s:.1f} s wall, exit code {report.exit_code()}")
    vehicles = real.get("vehicles", {})
    assert isinstance(vehicles, dict)
    print("drone  status    arrival_s  planned_s  late_s  median_m  p90_m  worst_m  worst_late_s  fuel_burned")
    for drone in report.drones:
        fig = vehicles.get(drone.id, {})
        arrival, planned = fig.get("arrival_s"), fig.get("planned_arrival_s")
        late = f"{arrival - planned:+7.2f}" if arrival is not None and planned is not None else "      -"
        print(f"{drone.id:6} {drone.status:9} {arrival if arrival is not None else '-':>9}  "
              f"{planned if planned is not None else '-':>9}  {late}  {fig.get('median_horizontal_m', '-'):>8}  "
              f"{fig.get('p90_horizontal_m', '-'):>5}  {fig.get('worst_horizontal_m', '-'):>7}  "
              f"{fig.get('worst_lateness_s', '-'):>12}  {drone.fuel_burned:11.2f}")
    deviations = report.events.get("deviation", 0)
    print(f"deviation replans: {report.replans_by_reason.get('deviation', 0)} ({deviations} deviations), "
          f"replans by reason: {report.replans_by_reason or 'none'}")
    separation = real.get("separation", {})
    assert isinstance(separation, dict)
    for source in ("simstate", "telemetry"):
        figures = separation.get(source)
        if not figures:
            continue
        pairs = figures["pairs_min_m"]
        closest = min(pairs, key=pairs.get) if pairs else None
        print(f"min separation ({source}): {figures['min_pair_m']} m ({closest}); to obstacles: "
              + ", ".join(f"{d} {v}" for d, v in figures["obstacle_min_m"].items()))
        print("  pairs: " + ", ".join(f"{k} {v}" for k, v in sorted(pairs.items())))
    n = max(1, len(sitl.get("cpu_s", [])) if isinstance(sitl, dict) else 1)
    print(f"CPU: ground station {station_cpu:.1f} s ({100 * station_cpu / wall_s:.0f}% of a core), "
          f"{n} SITL processes {sitl_cpu:.1f} s ({100 * sitl_cpu / wall_s / n:.0f}% of a core each); "
          f"station / SITL = {station_cpu / sitl_cpu if sitl_cpu else float('nan'):.2f}")
    return report.exit_code()


if __name__ == "__main__":
    sys.exit(main())
