"""The app in a real terminal (tmux): it starts, draws the main screen, and quits cleanly on q.

tmux is required: without it this test fails (install it with ``apt-get install -y tmux``).
"""

from __future__ import annotations

import json
import os
import re
import shlex
import shutil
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
def test_groundctl_fly_in_a_real_terminal(tmux: Tmux, tmp_path: Path) -> None:
    """`groundctl fly missions/fleet5.yaml` itself: the real controller and emulator, drawn in tmux; q, then
    land all, ends the flight, writes the records and gives the terminal back."""
    out = tmp_path / "flight"
    env = {"TERM": "xterm-256color", "PYTHONPATH": str(REPO), "PATH": os.environ.get("PATH", ""),
           "HOME": os.environ.get("HOME", "/tmp"), "LANG": "C.UTF-8"}
    tmux.start([sys.executable, "-m", "groundctl.cli", "fly", "missions/fleet5.yaml", "--rate", "4",
                "--out", str(out)], env)

    def flying() -> bool:
        screen = tmux.screen()
        step = re.search(r"│ step +(\d+) │", screen)
        return "fleet5" in screen and "links 5/5" in screen and step is not None and int(step.group(1)) >= 2

    tmux.wait(flying, 60, "fleet5 flying on screen")
    tmux.keys("q")
    tmux.wait(lambda: "Quit groundctl?" in tmux.screen(), 10, "the quit dialog")
    tmux.keys("l")
    tmux.wait(tmux.exit_file.exists, 60, "the app to exit")
    time.sleep(0.2)
    after = tmux.screen()
    assert "Traceback" not in after
    assert "links 5/5" not in after  # the alternate screen is gone
    report = json.loads((out / "report.json").read_text())
    assert tmux.exit_file.read_text().strip() == str(report["exit_code"])
    assert (out / "flight.tlog").stat().st_size > 0
    events = [json.loads(line) for line in (out / "events.jsonl").read_text().splitlines()]
    assert max(e["step"] for e in events) >= 1  # it flew
    assert any(e["kind"] == "finish" for e in events)  # and the controller finished its run (report written)
