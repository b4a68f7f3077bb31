"""GroundctlApp: the Textual front end of the fleet controller, and ``run_app``, the entry of ``fly``."""

from __future__ import annotations

import asyncio
import contextlib
import logging
import signal
import time
from collections.abc import Awaitable, Callable, Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Protocol

from textual.app import App
from textual.binding import Binding
from textual.worker import Worker, WorkerState

from groundctl.fleet_state import EventRecord, FleetSnapshot, OperatorCommands
from groundctl.printable import printable
from groundctl.tui.messages import EventsArrived, SnapshotArrived
from groundctl.tui.screens.main_screen import MainScreen
from groundctl.tui.screens.quit_dialog import QuitChoice, QuitDialog

if TYPE_CHECKING:
    from planner.missionfile.model import Mission

log = logging.getLogger(__name__)

REFRESH_HZ = 10.0
"""Widgets are redrawn at most this often, however fast telemetry arrives (the newest snapshot wins)."""
QUIET_POLL_S = 1.0
"""When the controller has published nothing for this long (bring-up, planning, a pause), the app asks it
for a snapshot itself, so the screen shows drones connecting, planning and uploading."""


class FleetEngine(OperatorCommands, Protocol):
    """What the app drives: groundctl.controller.FleetController (or a test double with the same methods)."""

    async def run(self) -> object: ...
    def snapshot(self) -> FleetSnapshot: ...
    def add_listener(self, on_event: Callable[[EventRecord], None],
                     on_snapshot: Callable[[FleetSnapshot], None] | None = None) -> None: ...


def prepare_child_processes() -> None:
    """Start multiprocessing's resource tracker while the real stderr is still in place.

    The controller may run its planner in a spawned process. The first spawn starts the resource tracker
    and hands it ``sys.stderr.fileno()``; inside a running Textual app stderr is Textual's capture, whose
    fileno() is -1, and the spawn fails ("bad value(s) in fds_to_keep"). Started before the app runs, the
    tracker is reused by every later spawn.
    """
    try:
        from multiprocessing import resource_tracker
    except ImportError:  # platforms without it (Windows) spawn without a tracker
        return
    resource_tracker.ensure_running()


def report_exit_code(report: object) -> int:
    """The exit code a flight report asks for: its ``exit_code`` attribute (or method), else 0 when it says
    ``ok`` and 1 otherwise; 1 when there is no report at all (the flight failed before it ended)."""
    if report is None:
        return 1
    code = getattr(report, "exit_code", None)
    if callable(code):
        code = code()
    if isinstance(code, int):
        return code
    ok = getattr(report, "ok", None)
    if isinstance(ok, bool):
        return 0 if ok else 1
    return 0


class GroundctlApp(App[int]):
    """Watch and steer a fleet. The controller's ``run()`` is a worker on this app's own asyncio loop:
    there is no second loop and no flight logic here; the app renders snapshots and forwards commands."""

    CSS_PATH = "groundctl.tcss"
    TITLE = "groundctl"
    BINDINGS = [
        Binding("ctrl+q", "request_quit", "Quit", show=False, priority=True),
        # In raw mode ctrl+c is a key, not SIGINT: treat it as a request to quit (the dialog asks).
        Binding("ctrl+c", "request_quit", "Quit", show=False),
    ]

    def __init__(self, engine: FleetEngine, *, refresh_hz: float = REFRESH_HZ, fly: bool = True,
                 clock: Callable[[], float] = time.monotonic,
                 flight: Callable[[], Awaitable[object]] | None = None) -> None:
        """Build the app around a controller; nothing runs until the app is.

        Args:
            engine: The controller to drive.
            refresh_hz: Redraw rate cap.
            fly: Start the flight on mount (False: only show ``engine.snapshot()``).
            clock: Monotonic seconds, for the quiet-controller poll.
            flight: What flies it (default ``engine.run``; ``run_app`` runs it under groundctl.supervisor,
                which handles SIGINT/SIGTERM and writes report.json).
        """
        super().__init__()
        if fly:
            prepare_child_processes()
        self.engine = engine
        self._flight = flight if flight is not None else engine.run
        self._clock = clock
        self.refresh_hz = refresh_hz
        self._fly = fly
        self._latest: FleetSnapshot | None = None
        self._shown: FleetSnapshot | None = None
        self._pending: list[EventRecord] = []
        self._news_s = clock()
        self.report: object | None = None
        """What ``engine.run()`` returned, once it has."""
        self.flight_done = False
        """The controller's run() has returned (or failed)."""
        self.quit_choice: QuitChoice | None = None
        """What the operator chose in the quit dialog (None until then)."""
        self.leave_when_done = False
        """A signal ended the flight: leave as soon as it has ended, without waiting for q."""
        self.flight_exit_code = 1
        self.frames = 0
        """Snapshots pushed to the screen (the benchmark reads it)."""

    @property
    def main(self) -> MainScreen:
        screen = self.get_screen("main")
        if not isinstance(screen, MainScreen):
            raise TypeError("the main screen is not installed")
        return screen

    def on_mount(self) -> None:
        self.install_screen(MainScreen(self.engine), "main")
        self.push_screen("main")
        self.engine.add_listener(self._on_event, self._on_snapshot)
        self._latest = self.engine.snapshot()
        self.set_interval(1.0 / self.refresh_hz, self.flush)
        self.flush()
        if self._fly:
            self.run_worker(self._run_flight(), name="flight", group="flight", exclusive=True,
                            exit_on_error=False)

    # --- controller -> screen ------------------------------------------------------------------------------

    def _on_snapshot(self, snapshot: FleetSnapshot) -> None:
        # Called on this loop by the controller, possibly many times per frame: only remember the newest.
        self._latest = snapshot
        self._news_s = self._clock()

    def _on_event(self, event: EventRecord) -> None:
        self._pending.append(event)

    def poll_engine(self) -> None:
        """Take a fresh snapshot now (after an operator command, so its effect shows in the next frame even
        if the controller publishes nothing new, e.g. while paused)."""
        self._latest = self.engine.snapshot()
        self._news_s = self._clock()

    def flush(self) -> None:
        """Push what arrived since the last frame to the screen (the refresh timer calls it)."""
        screen = self.main
        if not self.flight_done and self._clock() - self._news_s > QUIET_POLL_S:
            self.poll_engine()
        if self._pending:
            events, self._pending = tuple(self._pending), []
            screen.post_message(EventsArrived(events))
        latest = self._latest
        if latest is not None and latest is not self._shown:
            self._shown = latest
            self.frames += 1
            screen.post_message(SnapshotArrived(latest))

    async def _run_flight(self) -> None:
        try:
            self.report = await self._flight()
            self.flight_exit_code = report_exit_code(self.report)
        except Exception as exc:  # the UI edge: show the failure, keep the screen, exit non-zero
            log.exception("the flight controller failed")
            self.flight_exit_code = 1
            self._pending.append(EventRecord(step=self._step, kind="error", drone=None,
                                             message=f"controller failed: {exc!r}"))
            self.notify(printable(f"controller failed: {exc}"), severity="error", timeout=30, markup=False)
        finally:
            self.flight_done = True
            self._latest = self.engine.snapshot()
            self.flush()
        if self.quit_choice is not None or self.leave_when_done:
            self.exit(self.flight_exit_code, return_code=self.flight_exit_code)
            return
        self.main.header.status = f"FINISHED (exit {self.flight_exit_code}): press q to quit"
        self.notify("flight finished: press q to quit", timeout=30)
        if self._fly:
            # The supervisor's handlers are gone with the flight: a signal now leaves as q would (the report
            # is written), and gives the terminal back instead of killing the process in raw mode.
            loop = asyncio.get_running_loop()
            for sig in (signal.SIGINT, signal.SIGTERM):
                with contextlib.suppress(NotImplementedError, RuntimeError, ValueError):
                    loop.add_signal_handler(sig, self.exit, self.flight_exit_code, self.flight_exit_code)

    @property
    def _step(self) -> int:
        return 0 if self._latest is None else self._latest.step

    def on_worker_state_changed(self, event: Worker.StateChanged) -> None:
        if event.worker.name == "flight" and event.state == WorkerState.ERROR:
            # _run_flight catches Exception; only a BaseException (not cancellation) gets here.
            self.flight_done = True
            self.flight_exit_code = 1

    # --- quitting ------------------------------------------------------------------------------------------

    def signalled(self, name: str, safe_mode: str) -> None:
        """SIGINT or SIGTERM reached the station: the supervisor sends ``safe_mode`` to every airborne drone
        and ends the flight; the app shows it and leaves once the report is written."""
        self.leave_when_done = True
        self.main.header.status = f"{name}: {safe_mode.upper()} for every airborne drone, then stop"

    def action_quit(self) -> None:  # type: ignore[override]
        self.action_request_quit()

    def action_request_quit(self) -> None:
        """q: after the flight, exit at once; during it, ask whether to land every drone or leave them flying;
        while a shutdown is under way, a second q leaves without waiting for the controller."""
        if self.flight_done or not self._fly:
            self.exit(self.flight_exit_code if self._fly else 0,
                      return_code=self.flight_exit_code if self._fly else 0)
            return
        if self.quit_choice is not None:
            self.exit(1, return_code=1)
            return
        if isinstance(self.screen, QuitDialog):
            return
        self.push_screen(QuitDialog(), self._quit_chosen)

    def _quit_chosen(self, choice: QuitChoice | None) -> None:
        if choice is None:
            return
        if self.flight_done:
            # The flight ended while the dialog was open: nothing left to land or leave.
            self.exit(self.flight_exit_code, return_code=self.flight_exit_code)
            return
        self.quit_choice = choice
        land_all = choice == "land"
        self.main.header.status = ("SHUTTING DOWN: landing every drone" if land_all
                                   else "SHUTTING DOWN: drones keep flying their missions")
        try:
            self.engine.shutdown(land_all)
        except Exception as exc:  # the UI edge: a failed shutdown must still let the operator out
            self.notify(printable(f"shutdown failed: {exc}; press q again to leave"), severity="error",
                        timeout=30, markup=False)


def run_app(mission: Mission, *, out_dir: Path, rate: float | None, lead_steps: int | None,
            loss: float, timeout_s: float | None = None, emulator_args: Sequence[str] = (),
            safe_mode: str = "land", signing_keys: dict[str, bytes] | None = None) -> int:
    """Fly a mission with the terminal UI (``groundctl fly MISSION`` without ``--headless``).

    The same FleetController as headless mode does the flying and writes the same tlog, events.jsonl and
    report.json into ``out_dir``.

    Args:
        mission: The loaded mission.
        out_dir: Where the flight's records go.
        rate: Emulator steps per second (None: the mission's).
        lead_steps: Replan lead k (None: the mission's).
        loss: Simulated packet loss on the emulator links, 0..1.
        timeout_s: Wall-clock limit of the whole flight (None: the controller's default).
        emulator_args: Extra sitl_sim arguments (fault injection such as ``--kill d3@20``).
        safe_mode: ``land`` or ``loiter``: what SIGINT or SIGTERM sends every airborne drone (as headless).
        signing_keys: MAVLink 2 signing keys by drone id (``*`` for the rest; groundctl.signing).

    Returns:
        The process exit code: the flight report's (0 when every drone arrived or parked safely and the
        referee saw no incident), 1 when the flight failed or was cut short.
    """
    from groundctl.controller import FleetController
    from groundctl.supervisor import supervise

    controller = FleetController(mission, out_dir=out_dir, rate=rate, lead_steps=lead_steps, loss=loss,
                                 timeout_s=timeout_s, emulator_args=emulator_args, signing_keys=signing_keys)

    def fly() -> Awaitable[object]:
        return supervise(controller, safe_mode=safe_mode,
                         on_signal=lambda name: app.signalled(name, safe_mode))

    app = GroundctlApp(controller, flight=fly)
    app.run()
    code = app.return_code
    return app.flight_exit_code if code is None else code
