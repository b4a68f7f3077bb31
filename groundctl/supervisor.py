"""Runs a flight to its honest end: SIGINT/SIGTERM, a dead emulator and the final verdict around FleetController.

The controller flies; this module watches what can end a flight from outside it. A signal sends the safe
command (LAND by default, or LOITER) to every drone still in the air, then ends the flight; an emulator that
exits while the flight runs ends it at once, with the emulator's last stderr line. In both cases the records
are flushed and report.json is written, with the verdict of groundctl.report.
"""

from __future__ import annotations

import asyncio
import contextlib
import signal
from collections.abc import Awaitable, Callable
from dataclasses import dataclass
from typing import TYPE_CHECKING

from groundctl import commands
from groundctl.emulator import EmulatorProcess
from groundctl.errors import GroundctlError
from groundctl.report import FlightReport, build_report, write_report

if TYPE_CHECKING:
    from groundctl.controller import FleetController

SAFE_MODES = ("land", "loiter")
"""What a signal makes every airborne drone do: LAND where it is (the default: a drone left in LOITER by a
station that is gone hovers until its battery runs out), or LOITER (hold, for an operator who takes over)."""
SAFE_COMMAND_TIMEOUT_S = 5.0
"""The safe commands of a signal get this long (every drone at once, with the command's own retries)."""
WATCH_PERIOD_S = 0.1
"""How often the emulator child is checked (a dead one is reported within this)."""


@dataclass
class FlightInterruption:
    """What ended the flight from outside the controller: a failure or a signal (empty when it ended by itself)."""

    failure: str = ""
    signal_name: str = ""


async def _safe_command(ctl: FleetController, mode: str) -> int:
    """Send ``mode`` to every drone that has not ended; returns how many acknowledged."""
    action: Callable[..., Awaitable[None]] = commands.land if mode == "land" else (
        lambda link: commands.set_mode(link, "LOITER"))
    targets = [d for d in ctl.drones.values() if not d.ended and d.link.is_up]

    async def one(link: object) -> bool:
        try:
            await asyncio.wait_for(action(link), SAFE_COMMAND_TIMEOUT_S)
            return True
        except (GroundctlError, TimeoutError, OSError):
            return False

    results = await asyncio.gather(*(one(d.link) for d in targets))
    return sum(results)


def _emulator_of(ctl: FleetController) -> EmulatorProcess | None:
    emulator = getattr(ctl, "_emulator", None)
    return emulator if isinstance(emulator, EmulatorProcess) else None


async def supervise(ctl: FleetController, *, safe_mode: str = "land", handle_signals: bool = True,
                    on_signal: Callable[[str], None] | None = None) -> FlightReport:
    """Run ``ctl.run()`` under the signal handlers and the emulator watch; returns the final report.

    Args:
        ctl: the controller (not started).
        safe_mode: ``land`` or ``loiter``, sent to every airborne drone on SIGINT or SIGTERM.
        handle_signals: install the SIGINT/SIGTERM handlers (the main thread's loop only).
        on_signal: told the signal's name (``SIGTERM``) when one arrives, before the safe command goes out
            (the UI shows it and leaves once the flight has ended).
    """
    if safe_mode not in SAFE_MODES:
        raise ValueError(f"safe_mode must be one of {SAFE_MODES}, not {safe_mode!r}")
    loop = asyncio.get_running_loop()
    outcome = FlightInterruption()
    flight = loop.create_task(ctl.run())
    stopping: list[asyncio.Task[None]] = []

    async def stop_on_signal(name: str) -> None:
        ctl.paused = True  # no replan may send a drone back to AUTO while the safe command goes out
        ctl._emit("operator", None, f"{name}: {safe_mode.upper()} for every airborne drone, then stop")
        acked = await _safe_command(ctl, safe_mode)
        ctl._emit("operator", None, f"{name}: {acked} drone(s) acknowledged {safe_mode.upper()}")
        flight.cancel()

    def signalled(signum: int) -> None:
        if outcome.signal_name or flight.done():
            return  # one shutdown at a time; a second signal does not cut the report short
        outcome.signal_name = signal.Signals(signum).name
        outcome.failure = f"stopped by {outcome.signal_name}"
        if on_signal is not None:
            on_signal(outcome.signal_name)
        stopping.append(loop.create_task(stop_on_signal(outcome.signal_name)))

    async def watch_emulator() -> None:
        while not flight.done():
            await asyncio.sleep(WATCH_PERIOD_S)
            emulator = _emulator_of(ctl)
            if emulator is None or emulator.process is None or ctl.finished:
                continue
            code = emulator.process.poll()
            if code is None:
                continue
            outcome.failure = f"the emulator died (exit code {code}): {emulator.error_tail() or 'no message'}"
            ctl._emit("error", None, outcome.failure)
            flight.cancel()
            return

    installed: list[int] = []
    if handle_signals:
        for sig in (signal.SIGINT, signal.SIGTERM):
            with contextlib.suppress(NotImplementedError, RuntimeError, ValueError):
                loop.add_signal_handler(sig, signalled, int(sig))
                installed.append(int(sig))
    watcher = loop.create_task(watch_emulator())
    try:
        try:
            report = await flight
        except asyncio.CancelledError:
            if not outcome.failure:
                raise  # cancelled from outside: not ours to report
            # The controller's own teardown ran (links closed, emulator stopped, tlog closed): report here.
            report = build_report(ctl, False)
            ctl._emit("finish", None, "flight ended early")
    finally:
        watcher.cancel()
        for task in stopping:
            task.cancel()
        for signum in installed:
            loop.remove_signal_handler(signum)
    finish(ctl, report, outcome.failure)
    return report


def finish(ctl: FleetController, report: FlightReport, failure: str = "") -> None:
    """The verdict's inputs that only the whole run knows; report.json rewritten with them."""
    report.expected_drones = [d.id for d in ctl.mission.drones]
    report.uses_emulator = ctl.use_emulator
    if failure and not report.failure:
        report.failure = failure
    emulator = _emulator_of(ctl)
    if emulator is not None and not report.failure:
        report.failure = emulator_problem(emulator)
    write_report(ctl.out_dir / "report.json", report)
    ctl._emit("finish", None, f"report written; exit code {report.exit_code()}"
              + (f" ({report.verdict()[1]})" if report.exit_code() else ""))
    ctl.events.close()


def emulator_problem(emulator: EmulatorProcess) -> str:
    """Why the emulator's referee cannot be trusted for this flight ('' when it can)."""
    code = emulator.returncode
    if code not in (0, None):
        return f"the emulator exited with code {code}: {emulator.error_tail() or 'no message'}"
    try:
        summary = emulator.read_summary()
    except GroundctlError as exc:
        return str(exc)
    if summary.get("final") is not True:
        return "the emulator's referee summary is not final (it did not stop cleanly)"
    timing = summary.get("timing")
    if isinstance(timing, dict):
        ticks, late = int(timing.get("ticks", 0) or 0), int(timing.get("ticks_late", 0) or 0)
        if ticks >= 20 and late > LATE_TICKS_FRACTION * ticks:
            return (f"the emulator could not keep {summary.get('rate')} steps/s ({late} of {ticks} steps "
                    "more than a step late)")
    return ""


LATE_TICKS_FRACTION = 0.2
"""More than this share of the emulator's steps over a step late: it could not keep the rate asked."""
