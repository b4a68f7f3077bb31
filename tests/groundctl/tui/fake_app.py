"""The terminal UI against the fake controller: ``python -m tests.groundctl.tui.fake_app [DRONES [STEP_S]]``.

Used by the tmux check and by hand, to look at the UI without an emulator.
"""

from __future__ import annotations

import sys

from groundctl.tui.app import GroundctlApp
from tests.groundctl.tui.fake_controller import FakeController


def make_app(drones: int = 5, step_interval_s: float | None = 0.2, fly: bool = True) -> GroundctlApp:
    """The app the snapshot tests, the tmux check and a person at a terminal all look at."""
    return GroundctlApp(FakeController(drones, step_interval_s=step_interval_s), fly=fly)


def main() -> int:
    drones = int(sys.argv[1]) if len(sys.argv) > 1 else 5
    step_s = float(sys.argv[2]) if len(sys.argv) > 2 else 0.2
    app = make_app(drones, step_s)
    app.run()
    return app.return_code or 0


if __name__ == "__main__":
    sys.exit(main())
