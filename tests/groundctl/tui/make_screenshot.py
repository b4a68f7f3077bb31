"""Regenerate docs/tui-screenshot.svg: fleet5 flown by the real controller on the emulator, a few steps in,
d4 selected and the slice following its altitude. ``python -m tests.groundctl.tui.make_screenshot``."""

from __future__ import annotations

import asyncio
import tempfile
from pathlib import Path

from groundctl.controller import FleetController
from groundctl.tui.app import GroundctlApp
from planner.missionfile.loader import load_mission

REPO = Path(__file__).resolve().parents[3]


async def shoot(target: Path) -> int:
    mission = load_mission(REPO / "missions" / "fleet5.yaml")
    with tempfile.TemporaryDirectory(prefix="groundctl-tui-shot-") as out:
        controller = FleetController(mission, out_dir=Path(out), rate=2.0, timeout_s=300)
        app = GroundctlApp(controller)
        async with app.run_test(size=(160, 48)) as pilot:
            while app.main.snapshot is None or app.main.snapshot.step < 4:
                await pilot.pause(0.2)
            app.main.selected = "d4"
            app.main.follow = True
            await pilot.pause(0.6)
            app.save_screenshot(target.name, path=str(target.parent))
            step = app.main.snapshot.step
            controller.shutdown(False)
            while not app.flight_done:
                await pilot.pause(0.2)
    return step


def main() -> None:
    target = REPO / "docs" / "tui-screenshot.svg"
    step = asyncio.run(shoot(target))
    print(f"wrote {target} at mission step {step}")


if __name__ == "__main__":
    main()
