"""The app in a real terminal (tmux): it starts, draws the main screen, and quits cleanly on q.

tmux is required: without it this test fails (install it with ``apt-get install -y tmux``).
"""

from __future__ import annotations

import json
import os
import shlex
import shutil
import signal
import subprocess
import sys
import time
import uuid
from collections.abc import Callable, Iterator
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[3]
COLUMNS, LINES = 160, 50


class Tmux:
    """One detached session on a private tmux server (its own socket), so nothing else is touched."""

    def __init__(self, tmp_path: Path) -> None:
        tmux = shutil.which("tmux")
        if tmux is None:
            pytest.fail("tmux is not installed: apt-get install -y tmux (the README's install step has it)")
        self.tmux = tmux
        self.socket = f"groundctl-test-{uuid.uuid4().hex[:8]}"
        self.session = "app"
        self.exit_file = tmp_path / "exit-code"

    def _run(self, *args: str) -> str:
        done = subprocess.run([self.tmux, "-L", self.socket, *args], capture_output=True, text=True,
                              timeout=10, check=True)
        return done.stdout

    def start(self, command: list[str], env: dict[str, str]) -> None:
        # A clean environment: the tmux server inherits ours, and a COLUMNS/LINES left there by pytest
        # would make the app draw for the wrong terminal size. The shell records the app's exit status, then
        # stays so the final screen can be read.
        assignments = " ".join(f"{k}={shlex.quote(v)}" for k, v in env.items())
        line = (f"env -i {assignments} {shlex.join(command)}"
                f"; echo $? > {shlex.quote(str(self.exit_file))}; sleep 60")
        self._run("-f", "/dev/null", "new-session", "-d", "-s", self.session, "-x", str(COLUMNS),
                  "-y", str(LINES), "-c", str(REPO), line)

    def pane_pid(self) -> str:
        """The pid of the shell in the pane (the command runs as its child)."""
        return self._run("display-message", "-p", "-t", self.session, "#{pane_pid}").strip()

    def screen(self) -> str:
        return self._run("capture-pane", "-p", "-t", self.session)

    def keys(self, *keys: str) -> None:
        for key in keys:
            # One key per call, with a pause: tmux would send "Escape q" as a single Alt+q.
            self._run("send-keys", "-t", self.session, key)
            time.sleep(0.3)

    def wait(self, condition: Callable[[], bool], timeout_s: float, what: str) -> None:
        deadline = time.monotonic() + timeout_s
        while not condition():
            if time.monotonic() > deadline:
                raise AssertionError(f"timed out waiting for {what}; screen:\n{self.screen()}")
            time.sleep(0.2)

    def close(self) -> None:
        subprocess.run([self.tmux, "-L", self.socket, "kill-server"], capture_output=True, timeout=10,
                       check=False)


@pytest.fixture
def tmux(tmp_path: Path) -> Iterator[Tmux]:
    session = Tmux(tmp_path)
    yield session
    session.close()


def test_app_starts_draws_and_quits_in_a_real_terminal(tmux: Tmux) -> None:
    env = {"TERM": "xterm-256color", "PYTHONPATH": str(REPO), "PATH": os.environ.get("PATH", ""),
           "HOME": os.environ.get("HOME", "/tmp"), "LANG": "C.UTF-8"}
    tmux.start([sys.executable, "-m", "tests.groundctl.tui.fake_app", "5", "1.0"], env)
    # Wait for the whole first frame: on a loaded machine the event log can be drawn a frame after the table.
    expected = ("links 5/5", "d5", "slice z=", "Pause/Resume", "planned 5 drones")
    tmux.wait(lambda: all(text in tmux.screen() for text in expected), 20, "the main screen")
    screen = tmux.screen()
    assert all(text in screen for text in expected)
    tmux.keys("q")
    tmux.wait(lambda: "Quit groundctl?" in tmux.screen(), 10, "the quit dialog")
    tmux.keys("Escape")
    tmux.wait(lambda: "Quit groundctl?" not in tmux.screen(), 10, "the dialog to close")
    tmux.keys("q")
    tmux.wait(lambda: "Quit groundctl?" in tmux.screen(), 10, "the quit dialog again")
    tmux.keys("k")
    tmux.wait(tmux.exit_file.exists, 20, "the app to exit")
    time.sleep(0.2)
    # The fake counts a flight cut short as a failure (exit 1); what matters is a clean exit, no traceback,
    # and the terminal given back (the alternate screen is gone).
    assert tmux.exit_file.read_text().strip() == "1"
    after = tmux.screen()
    assert "Traceback" not in after
    assert "slice z=" not in after


@pytest.mark.sitl
def test_groundctl_fly_in_a_real_terminal_signed_and_ended_by_sigterm(tmux: Tmux, tmp_path: Path) -> None:
    """`groundctl fly missions/fleet5.yaml` itself, in the UI: the real controller and emulator, signed with a
    fleet-wide key from the environment and drawn in tmux; SIGTERM lands every airborne drone, writes the
    records and the report, leaves no emulator behind, exits 1 and gives the terminal back."""
    from groundctl.event_recorder import read_events
    from tests.groundctl.test_signals import children, wait_gone
    from tests.groundctl.test_signed_flight import signed_frames

    out = tmp_path / "flight"
    env = {"TERM": "xterm-256color", "PYTHONPATH": str(REPO), "PATH": os.environ.get("PATH", ""),
           "HOME": os.environ.get("HOME", "/tmp"), "LANG": "C.UTF-8", "GROUNDCTL_SIGNING_KEY": "ab" * 32}
    tmux.start([sys.executable, "-m", "groundctl.cli", "fly", "missions/fleet5.yaml", "--rate", "4",
                "--out", str(out)], env)

    def airborne() -> bool:
        path = out / "events.jsonl"
        if not path.is_file():
            return False
        events = read_events(path)
        steps = [int(e["step"]) for e in events]  # type: ignore[call-overload]
        return len({e["drone"] for e in events if e["kind"] == "upload"}) == 5 and bool(steps) and max(steps) >= 3

    tmux.wait(lambda: "links 5/5" in tmux.screen() and airborne(), 90, "fleet5 flying on screen")
    app = int(tmux.pane_pid())
    family = children(app)
    (station,) = [p for p in family if Path(f"/proc/{p}/cmdline").read_bytes().count(b"groundctl.cli")]
    os.kill(station, signal.SIGTERM)
    tmux.wait(tmux.exit_file.exists, 60, "the app to exit")
    time.sleep(0.2)
    after = tmux.screen()
    assert "Traceback" not in after
    assert "links 5/5" not in after  # the alternate screen is gone
    assert tmux.exit_file.read_text().strip() == "1"
    report = json.loads((out / "report.json").read_text())
    assert report["exit_code"] == 1 and report["verdict"] == "stopped by SIGTERM"
    events = read_events(out / "events.jsonl")
    acked = [e["message"] for e in events if "acknowledged LAND" in str(e["message"])]
    assert acked == ["SIGTERM: 5 drone(s) acknowledged LAND"], acked
    assert events[-1]["kind"] == "finish"
    assert wait_gone(family, 5.0) == []
    total, signed = signed_frames(out / "flight.tlog")
    assert total > 100 and signed == total, (total, signed)
    print(f"UI SIGTERM: 5/5 LAND acknowledged, report written, {len(family)} children none left, "
          f"{signed}/{total} tlog frames signed")
