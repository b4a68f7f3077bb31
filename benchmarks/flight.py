"""``python -m benchmarks.flight``: fly fleet100 headless at 10 steps/s and measure the ground station's loop.

Prints the ground station's CPU use during the flight next to the emulator's (the peer, measured in the same
run), its lag behind the emulator per step (p50, p95), the replans and their latency, the upload latency, and
the steps in which a drone flew a stale plan because the ground station fell behind (must be 0).
"""

from __future__ import annotations

import asyncio
import os
import resource
import sys
import tempfile
import time
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import click

from benchmarks.command_line import read_options
from groundctl.controller import FleetController
from groundctl.fleet_state import EventRecord, FleetSnapshot
from groundctl.report import format_table1, percentile
from planner.missionfile.loader import load_mission

ROOT = Path(__file__).resolve().parent.parent


def _own_cpu_s() -> float:
    usage = resource.getrusage(resource.RUSAGE_SELF)
    return usage.ru_utime + usage.ru_stime


def _child_cpu_s(pid: int) -> float | None:
    """CPU seconds (user + system) of a live process, from /proc (None when gone or not Linux)."""
    try:
        fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    except OSError:
        return None
    return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")


class _Meter:
    """Samples both processes' CPU from the launch to the last arrival (the flight proper)."""

    def __init__(self, controller: FleetController) -> None:
        self.controller = controller
        self.start: tuple[float, float, float | None] | None = None
        self.last: tuple[float, float, float | None] | None = None

    def _sample(self) -> tuple[float, float, float | None]:
        emulator = getattr(self.controller, "_emulator", None)
        process = getattr(emulator, "process", None)
        peer = _child_cpu_s(process.pid) if process is not None else None
        return time.monotonic(), _own_cpu_s(), peer

    def on_event(self, record: EventRecord) -> None:
        if record.kind == "launch" and record.drone is None and self.start is None:
            self.start = self._sample()
        elif record.kind in ("arrival", "parked", "failed", "link-lost"):
            self.last = self._sample()

    def on_snapshot(self, snapshot: FleetSnapshot) -> None:
        return None


STORM = ("  - {type: storm, step: %d, notice_steps: %d, to_step: %d,\n"
         "     boxes: [{min: [%d, %d, 0], max: [%d, %d, %d]}]}\n")


def _disturbed(path: Path, out: Path) -> Path:
    """A copy of the mission with an announced storm column through the grid centre, so that the fleet
    replans in flight (the shipped fleet100 has no events and, its wind being known, no deviations)."""
    from planner.missionfile.loader import load_mission as load

    mission = load(path)
    nx, ny, nz = mission.world.size
    cx, cy = nx // 2, ny // 2
    text = path.read_text()
    if "\nevents:" in text:
        raise SystemExit(f"{path} has events already: use --calm")
    copy = out / f"{mission.name}-storm.yaml"
    copy.write_text(text.rstrip("\n") + "\nevents:\n" + STORM % (12, 10, 30, cx - 1, cy - 1, cx + 1, cy + 1, nz - 1))
    return copy


@dataclass(frozen=True)
class FlightOptions:
    """The command line, as click read it."""

    mission: Path
    rate: float
    out: Path | None
    timeout_s: float
    calm: bool


def parse_command_line(argv: Sequence[str] | None = None) -> FlightOptions:
    """Read ``argv`` (None: the process's arguments); a usage error exits 2 with one line, --help exits 0."""
    context: dict[str, object] = {"help_option_names": ["-h", "--help"]}

    @click.command(help=__doc__, context_settings=context)
    @click.option("--mission", type=click.Path(path_type=Path), default=ROOT / "missions" / "fleet100.yaml",
                  show_default=True)
    @click.option("--rate", type=float, default=10.0, show_default=True, help="emulator steps per second")
    @click.option("--out", type=click.Path(path_type=Path), default=None,
                  help="output directory (default: a temporary one)")
    @click.option("--timeout-s", type=float, default=900.0, show_default=True)
    @click.option("--calm", is_flag=True,
                  help="no disturbance (by default an announced storm column makes the fleet replan)")
    def read(mission: Path, rate: float, out: Path | None, timeout_s: float, calm: bool) -> FlightOptions:
        return FlightOptions(mission, rate, out, timeout_s, calm)

    return read_options(read, argv, "python -m benchmarks.flight", FlightOptions)


def main(argv: list[str] | None = None) -> int:
    args = parse_command_line(argv)
    out = args.out or Path(tempfile.mkdtemp(prefix="groundctl-bench-"))
    out.mkdir(parents=True, exist_ok=True)
    mission_path = args.mission if args.calm else _disturbed(args.mission, out)
    mission = load_mission(mission_path)
    controller = FleetController(mission, out_dir=out, rate=args.rate, timeout_s=args.timeout_s, boot_s=0.5)
    meter = _Meter(controller)
    controller.add_listener(meter.on_event, meter.on_snapshot)
    began = time.monotonic()
    report = asyncio.run(controller.run())
    total_s = time.monotonic() - began
    print(format_table1(report))
    print(f"\nBenchmark: {mission.name}, {len(mission.drones)} drones at {args.rate:g} steps/s "
          f"({total_s:.1f} s wall in all, output in {out})")
    if meter.start is not None and meter.last is not None:
        wall = max(meter.last[0] - meter.start[0], 1e-9)
        gcs = (meter.last[1] - meter.start[1]) / wall
        print(f"  flight (launch to last landing): {wall:.1f} s wall")
        print(f"  ground station CPU: {100 * gcs:.0f}% of one core")
        if meter.start[2] is not None and meter.last[2] is not None:
            emu = (meter.last[2] - meter.start[2]) / wall
            ratio = f", ground station / emulator = {gcs / emu:.2f}" if emu > 0 else ""
            print(f"  emulator CPU (peer, same run): {100 * emu:.0f}% of one core{ratio}")
    timing = report.timing
    step_ms = 1000.0 * mission.options.step_s / args.rate
    print(f"  lag behind the emulator per step: p50 {timing['lag_p50_ms']:.1f} ms, p95 {timing['lag_p95_ms']:.1f} ms "
          f"(a step lasts {step_ms:.0f} ms)")
    latency = report.replan_latency_ms
    print(f"  replans: {len(latency)} jobs, {sum(report.replans_by_reason.values())} drones "
          f"({', '.join(f'{k} {v}' for k, v in sorted(report.replans_by_reason.items())) or 'none'}); latency "
          f"p50 {percentile(latency, 50):.1f} ms, p95 {percentile(latency, 95):.1f} ms")
    uploads = controller.upload_latency_ms
    print(f"  uploads: {len(uploads)}, latency p50 {percentile(uploads, 50):.0f} ms, "
          f"p95 {percentile(uploads, 95):.0f} ms")
    print(f"  stale-plan steps (upload landed after the route changed): {int(timing['stale_plan_steps'])}")
    safety = [r for r in controller.events.records if r.kind == "safety"]
    holds = sum(1 for r in safety if "holding (LOITER)" in r.message)
    resumed = sum(1 for r in safety if "AUTO again" in r.message)
    landed = sum(1 for r in safety if "landing where it is" in r.message)
    pads = sum(1 for r in controller.events.records if r.kind == "parked" and "low on fuel" in r.message)
    print(f"  safety rules: {holds} holds (LOITER), {resumed} resumed, {pads} sent to a pad on low fuel, "
          f"{landed} landed where they were")
    rescues = controller.rescue_latency_ms
    if rescues:
        print(f"  low-fuel pad searches: {len(rescues)} jobs, latency p50 {percentile(rescues, 50):.0f} ms, "
              f"p95 {percentile(rescues, 95):.0f} ms")
    planner = [r.message for r in controller.events.records if r.kind == "planner"]
    if planner:
        print(f"  planner process: {len(planner)} events ({planner[-1]})")
    print(f"  initial fleet plan: {report.initial_planning_ms:.0f} ms")
    return report.exit_code()


if __name__ == "__main__":
    sys.exit(main())
