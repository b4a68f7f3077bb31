"""``python -m benchmarks.flight_dynamic``: fly the dynamic scenario many times and count how each flight ended.

The end-to-end test flies missions/dynamic.yaml once (20% loss, vehicle e silent from step 6); a flight-loop
weakness that shows in one run of ten does not show there reliably. This flies it ``--runs`` times, each with
another seed of the emulator's loss generator (so other datagrams are lost), one flight per child process,
and prints one line per flight and the totals: flights with exit code 0, the referee's incidents, drones that
did not arrive, the safety rule's holds and landings, and the replans by reason. ``--cpu-hogs N`` keeps N
processes spinning meanwhile: the CPU contention (another test worker) under which the scenario once lost a
drone to the traffic.
"""

from __future__ import annotations

import asyncio
import json
import multiprocessing
import subprocess
import sys
import tempfile
import time
from collections import Counter
from collections.abc import Sequence
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import click

from benchmarks.command_line import read_options
from groundctl.controller import FleetController
from planner.missionfile.loader import load_mission

ROOT = Path(__file__).resolve().parent.parent
INCIDENTS = ("collisions", "traffic_collisions", "obstacle_crashes", "fuel_outs")


def fly_once(mission_path: Path, seed: int, loss: float, keep: Path | None = None) -> dict[str, Any]:
    """One flight of the scenario as the end-to-end test flies it, with the loss generator's ``seed``.

    ``keep``: the flight's files (events.jsonl, report.json, the emulator's) go to ``keep/seed-N``.
    """
    mission = load_mission(mission_path)
    with tempfile.TemporaryDirectory() as scratch:
        out = Path(scratch) if keep is None else keep / f"seed-{seed}"
        controller = FleetController(mission, out_dir=out, loss=loss, timeout_s=200, boot_s=0.3,
                                     emulator_args=("--kill", "e@6", "--seed", str(seed)))
        report = asyncio.run(controller.run())
    records = controller.events.records
    drones = {d.id for d in report.drones}
    referee = report.referee or {}
    return {
        "seed": seed,
        "exit": report.exit_code(),
        "not_arrived": {d.id: d.status for d in report.drones if d.status != "arrived"},
        "incidents": {k: referee.get(k, 0) for k in INCIDENTS},
        "holds": sum(r.kind == "safety" and "holding" in r.message for r in records),
        # Of those, the holds clear of an aircraft (the meeting rule's, whose partner is no drone of the fleet).
        "traffic_holds": sum(r.kind == "safety" and "holding" in r.message
                             and r.data.get("other") not in (None, *drones) for r in records),
        "traffic_conflicts": referee.get("traffic_conflicts", 0),
        "safety_landings": sum(r.kind == "safety" and "landing" in r.message for r in records),
        "replans": report.replans_by_reason,
        "failures": [f"{r.step} {r.drone} {r.message}" for r in records if r.kind in ("failed", "error")][:5],
    }


def _child(mission_path: Path, seed: int, loss: float, keep: Path | None) -> dict[str, Any]:
    """Run one flight in a child process (each flight starts its own emulator and planner process)."""
    kept = ["--keep", str(keep.resolve())] if keep is not None else []
    done = subprocess.run([sys.executable, "-m", "benchmarks.flight_dynamic", "--one", str(seed), "--loss", str(loss),
                           "--mission", str(mission_path), *kept], capture_output=True, text=True, timeout=400,
                          cwd=ROOT)
    lines = [line for line in done.stdout.splitlines() if line.startswith("{")]
    if done.returncode != 0 or not lines:
        return {"seed": seed, "exit": None, "error": (done.stderr.strip().splitlines() or ["no output"])[-1]}
    result: dict[str, Any] = json.loads(lines[-1])
    return result


def _spin() -> None:
    """Burn one core until terminated (a CPU hog standing for another test worker)."""
    while True:
        time.perf_counter()


@dataclass(frozen=True)
class DynamicFlightOptions:
    """The command line, as click read it."""

    mission: Path
    runs: int
    loss: float
    parallel: int
    cpu_hogs: int
    keep: Path | None
    one: int | None


def parse_command_line(argv: Sequence[str] | None = None) -> DynamicFlightOptions:
    """Read ``argv`` (None: the process's arguments); a usage error exits 2 with one line, --help exits 0."""
    context: dict[str, object] = {"help_option_names": ["-h", "--help"]}

    @click.command(help=__doc__.splitlines()[0], context_settings=context)
    @click.option("--mission", type=click.Path(path_type=Path), default=ROOT / "missions" / "dynamic.yaml",
                  show_default=True)
    @click.option("--runs", type=int, default=10, show_default=True, help="flights (loss seeds 1..runs)")
    @click.option("--loss", type=float, default=0.2, show_default=True, help="datagram loss each way (the test's: 0.2)")
    @click.option("--parallel", type=int, default=1, show_default=True,
                  help="flights at a time (2 loads a 2-core machine)")
    @click.option("--cpu-hogs", type=click.IntRange(0, 8), default=0, show_default=True,
                  help="processes spinning on the CPU during the flights")
    @click.option("--keep", type=click.Path(path_type=Path), default=None,
                  help="keep each flight's files in KEEP/seed-N (default: none kept)")
    @click.option("--one", type=int, default=None, hidden=True)
    def read(mission: Path, runs: int, loss: float, parallel: int, cpu_hogs: int, keep: Path | None,
             one: int | None) -> DynamicFlightOptions:
        return DynamicFlightOptions(mission, runs, loss, parallel, cpu_hogs, keep, one)

    return read_options(read, argv, "python -m benchmarks.flight_dynamic", DynamicFlightOptions)


def main(argv: list[str] | None = None) -> int:
    args = parse_command_line(argv)
    if args.one is not None:
        print(json.dumps(fly_once(args.mission, args.one, args.loss, args.keep)))
        return 0
    hogs = [multiprocessing.Process(target=_spin, daemon=True) for _ in range(args.cpu_hogs)]
    for hog in hogs:
        hog.start()
    try:
        with ThreadPoolExecutor(max_workers=max(1, args.parallel)) as pool:
            results = list(pool.map(lambda seed: _child(args.mission, seed, args.loss, args.keep),
                                    range(1, args.runs + 1)))
    finally:
        for hog in hogs:
            hog.terminate()
            hog.join()
    totals: Counter[str] = Counter()
    reasons: Counter[str] = Counter()
    for result in results:
        print(json.dumps(result))
        totals["clean"] += result.get("exit") == 0
        for key in INCIDENTS:
            totals[key] += result.get("incidents", {}).get(key, 0)
        totals["not_arrived"] += len(result.get("not_arrived", {}))
        totals["holds"] += result.get("holds", 0)
        totals["traffic_holds"] += result.get("traffic_holds", 0)
        totals["traffic_conflicts"] += result.get("traffic_conflicts", 0)
        totals["safety_landings"] += result.get("safety_landings", 0)
        reasons.update(result.get("replans", {}))
    hogs_said = f", {args.cpu_hogs} CPU hog(s)" if args.cpu_hogs else ""
    print(f"{args.mission.name}, loss {args.loss:.0%}, {args.runs} flights, {args.parallel} at a time{hogs_said}: "
          f"{totals['clean']} with exit 0; referee incidents: "
          + ", ".join(f"{k} {totals[k]}" for k in INCIDENTS)
          + f"; drones not arrived {totals['not_arrived']}; safety holds {totals['holds']} "
          f"({totals['traffic_holds']} clear of an aircraft), safety landings {totals['safety_landings']}; "
          f"traffic conflicts (referee: a drone one cell from an aircraft) {totals['traffic_conflicts']}; replans "
          + ", ".join(f"{k} {v}" for k, v in sorted(reasons.items())))
    return 0 if totals["clean"] == args.runs else 1


if __name__ == "__main__":
    raise SystemExit(main())
