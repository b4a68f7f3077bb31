"""Headless front end: one line per event and a live progress line (``\\r`` on a TTY, periodic lines otherwise)."""

from __future__ import annotations

import asyncio
import sys
import time
from collections.abc import Callable
from pathlib import Path
from typing import TextIO

from groundctl.fleet_state import EventRecord, FleetSnapshot
from groundctl.printable import printable
from planner.missionfile.model import Mission

PROGRESS_PERIOD_S = 2.0
"""Without a TTY, a progress line is printed at most this often (logs stay readable)."""


def format_event(record: EventRecord) -> str:
    """``[step   12] replan     d3     wind (1, 0, 0) at (4, 5, 6)`` (control characters escaped)."""
    return printable(f"[step {record.step:>4}] {record.kind:<13} {record.drone or '-':<6} {record.message}")


def format_progress(snapshot: FleetSnapshot) -> str:
    """One line: step, mission time, drones by state, links, replans so far."""
    counts: dict[str, int] = {}
    for drone in snapshot.drones:
        counts[drone.state] = counts.get(drone.state, 0) + 1
    states = " ".join(f"{name} {n}" for name, n in sorted(counts.items()))
    replans = sum(d.replans for d in snapshot.drones)
    flag = " PAUSED" if snapshot.paused else ""
    return (f"step {snapshot.step:>4}  t={snapshot.mission_time_s:7.1f}s  {states}  "
            f"links {snapshot.links_up}/{snapshot.links_total}  replans {replans}{flag}")


class HeadlessPrinter:
    """Prints the controller's events and progress to a text stream; the controller calls it on its loop."""

    def __init__(self, stream: TextIO | None = None, *, tty: bool | None = None,
                 period_s: float = PROGRESS_PERIOD_S, clock: Callable[[], float] = time.monotonic) -> None:
        self.stream = stream if stream is not None else sys.stdout
        self.tty = self.stream.isatty() if tty is None else tty
        self.period_s = period_s
        self._clock = clock
        self._last_progress_s = -float("inf")
        self._progress = ""

    def on_event(self, record: EventRecord) -> None:
        if self.tty and self._progress:
            self.stream.write("\r\x1b[2K")  # clear the progress line, print the event, redraw it below
        self.stream.write(format_event(record) + "\n")
        if self.tty and self._progress:
            self.stream.write(self._progress)
        self.stream.flush()

    def on_snapshot(self, snapshot: FleetSnapshot) -> None:
        line = format_progress(snapshot)
        if self.tty:
            if line != self._progress:
                self._progress = line
                self.stream.write("\r\x1b[2K" + line)
                self.stream.flush()
            return
        now = self._clock()
        if now - self._last_progress_s >= self.period_s or snapshot.finished:
            self._last_progress_s = now
            self.stream.write("progress: " + line + "\n")
            self.stream.flush()

    def close(self) -> None:
        if self.tty and self._progress:
            self.stream.write("\n")
            self.stream.flush()
            self._progress = ""


def run_headless(mission: Mission, *, out_dir: Path, rate: float | None, lead_steps: int | None, loss: float,
                 timeout_s: float | None, emulator_args: tuple[str, ...] = (), stream: TextIO | None = None,
                 safe_mode: str = "land", errors: TextIO | None = None,
                 signing_keys: dict[str, bytes] | None = None) -> int:
    """Fly a mission without a UI; prints events, progress and the final report; returns the exit code.

    SIGINT and SIGTERM send ``safe_mode`` (LAND or LOITER) to every airborne drone and end the flight with
    its report (groundctl.supervisor); a non-zero exit is explained in one line on ``errors`` (stderr).
    """
    from groundctl.controller import FleetController
    from groundctl.report import format_table1
    from groundctl.supervisor import supervise

    printer = HeadlessPrinter(stream)
    controller = FleetController(mission, out_dir=out_dir, rate=rate, lead_steps=lead_steps, loss=loss,
                                 timeout_s=timeout_s, emulator_args=emulator_args, signing_keys=signing_keys)
    controller.add_listener(printer.on_event, printer.on_snapshot)

    async def main() -> int:
        report = await supervise(controller, safe_mode=safe_mode)
        printer.close()
        out = printer.stream
        out.write("\n".join(printable(line) for line in format_table1(report).splitlines()) + "\n")
        out.write(f"Wrote {out_dir / 'flight.tlog'}, {out_dir / 'events.jsonl'}, {out_dir / 'report.json'}\n")
        out.flush()
        code, why = report.verdict()
        if code:
            err = errors if errors is not None else sys.stderr
            err.write(printable(f"groundctl fly: FAILED: {why}") + "\n")
            err.flush()
        return code

    return asyncio.run(main())
