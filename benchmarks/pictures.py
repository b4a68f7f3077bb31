"""``python -m benchmarks.pictures [OUT_DIR]``: how long fleet100's pictures take, from its records.

Without OUT_DIR it first flies fleet100 headless at 10 steps/s into a temporary folder. It then times, over
``--runs`` runs (median): reading the folder (groundctl.records: the tlog scanned, only the packets the
pictures use decoded), drawing each picture and writing it as PNG and SVG. The peer, in the same run: reading
the same tlog with pymavlink's mavutil the usual way (every packet decoded).
"""

from __future__ import annotations

import os
import statistics
import subprocess
import sys
import tempfile
import time
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import click

from benchmarks.command_line import read_options

ROOT = Path(__file__).resolve().parent.parent


def _fly_fleet100(out: Path) -> None:
    command = [sys.executable, "-m", "groundctl.cli", "fly", str(ROOT / "missions" / "fleet100.yaml"), "--headless",
               "--rate", "10", "--out", str(out)]
    print("flying fleet100:", " ".join(command), flush=True)
    done = subprocess.run(command, capture_output=True, text=True, env={**os.environ, "PYTHONPATH": str(ROOT)})
    if not (out / "report.json").exists():
        sys.exit(f"the flight wrote no report (exit {done.returncode}):\n{done.stdout[-2000:]}{done.stderr[-2000:]}")


def _mavutil_read_s(tlog: Path) -> tuple[float, int]:
    from pymavlink import mavutil

    began = time.perf_counter()
    log = mavutil.mavlink_connection(str(tlog), robust_parsing=True)
    count = 0
    while log.recv_msg() is not None:
        count += 1
    log.close()
    return time.perf_counter() - began, count


@dataclass(frozen=True)
class PicturesOptions:
    """The command line, as click read it."""

    out_dir: Path | None
    runs: int


def parse_command_line(argv: Sequence[str] | None = None) -> PicturesOptions:
    """Read ``argv`` (None: the process's arguments); a usage error exits 2 with one line, --help exits 0."""
    context: dict[str, object] = {"help_option_names": ["-h", "--help"]}

    @click.command(help=__doc__, context_settings=context)
    @click.argument("out_dir", type=click.Path(path_type=Path), required=False, default=None)
    @click.option("--runs", type=int, default=3, show_default=True)
    def read(out_dir: Path | None, runs: int) -> PicturesOptions:
        return PicturesOptions(out_dir, runs)

    return read_options(read, argv, "python -m benchmarks.pictures", PicturesOptions)


def main(argv: list[str] | None = None) -> int:
    args = parse_command_line(argv)
    # The peer reads the tlog through mavutil, which speaks MAVLink 2 only when told before its first import.
    os.environ.setdefault("MAVLINK20", "1")

    from groundctl.pictures import DRAWERS, FORMATS
    from groundctl.records import MISSION_COPY, load_flight
    from planner.missionfile.loader import load_mission

    with tempfile.TemporaryDirectory(prefix="bench-pictures-") as scratch:
        out = args.out_dir
        if out is None:
            out = Path(scratch) / "fleet100"
            _fly_fleet100(out)
        tlog = out / "flight.tlog"
        load_s: list[float] = []
        mission_s: list[float] = []
        draw_s: dict[str, list[float]] = {stem: [] for stem in DRAWERS}
        total_s: list[float] = []
        peer_s: list[float] = []
        packets = 0
        pictures = Path(scratch) / "pictures"
        pictures.mkdir()
        for _ in range(args.runs):
            start = time.perf_counter()
            load_mission(out / MISSION_COPY)
            mission_s.append(time.perf_counter() - start)
            began = time.perf_counter()
            flight = load_flight(out)
            loaded = time.perf_counter()
            load_s.append(loaded - began)
            for stem, draw in DRAWERS.items():
                start = time.perf_counter()
                figure = draw(flight)
                for fmt in FORMATS:
                    figure.savefig(pictures / f"{stem}.{fmt}", format=fmt)
                draw_s[stem].append(time.perf_counter() - start)
            total_s.append(time.perf_counter() - began)
            seconds, packets = _mavutil_read_s(tlog)
            peer_s.append(seconds)
        median = statistics.median
        print(f"records: {out} ({len(flight.drones)} drones, {tlog.stat().st_size / 1e6:.1f} MB tlog, "
              f"{packets} packets, final step {flight.final_step})")
        records_s = median(load_s) - median(mission_s)
        print(f"read the folder (groundctl.records)   {median(load_s):6.2f} s: the mission file (its seeded fleet "
              f"generated again) {median(mission_s):.2f} s, the tlog and the rest {records_s:.2f} s")
        for stem, times in draw_s.items():
            print(f"  {stem:<18} png + svg          {median(times):6.2f} s")
        print(f"all pictures, from the folder         {median(total_s):6.2f} s (median of {args.runs})")
        print(f"peer: the tlog through mavutil alone  {median(peer_s):6.2f} s (every packet decoded): the records' "
              f"tlog read is {median(peer_s) / records_s:.1f}x faster; folder to all pictures is "
              f"{median(total_s) / median(peer_s):.2f}x the peer's bare read")
    return 0


if __name__ == "__main__":
    sys.exit(main())
