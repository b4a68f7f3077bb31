"""Snapshot tests of the main screen and its dialogs (pytest-textual-snapshot), with a fixed seed.

Update after an intended layout change with ``python -m pytest tests/groundctl/tui/test_snapshots.py
--snapshot-update`` and review the SVGs in ``__snapshots__/``.
"""

from __future__ import annotations

from typing import Any

from groundctl.tui.app import GroundctlApp
from tests.groundctl.tui.fake_controller import FakeController

TERMINAL = (160, 50)


def seeded_app() -> GroundctlApp:
    """Five drones of the fake fleet (seed 0), four steps into the flight, standing still."""
    fake = FakeController(5, seed=0, step_interval_s=None)
    fake.advance(4)
    return GroundctlApp(fake)


def test_main_screen(snap_compare: Any) -> None:
    """The main screen: header at step 4 (links 5/5, FLYING); the z=8 slice following d1, highlighted in
    yellow with its cyan route and goal; the fleet table with five rows and fuel gauges; d1's detail with its
    fuel sparkline; the event log with the plan line; the footer with every operator key."""
    assert snap_compare(seeded_app(), terminal_size=TERMINAL, press=["f"])


def test_top_projection_with_wind(snap_compare: Any) -> None:
    """The top projection: obstacles shaded by how much of each column they fill, the storm block in
    magenta, turbulence in yellow, pads, the traffic aircraft, every drone, and wind arrows of the ground
    slice."""
    assert snap_compare(seeded_app(), terminal_size=TERMINAL, press=["v", "w"])


def test_quit_dialog(snap_compare: Any) -> None:
    """The quit confirmation over the main screen: Land all, Keep flying, Cancel."""
    assert snap_compare(seeded_app(), terminal_size=TERMINAL, press=["q"])


def test_goal_dialog(snap_compare: Any) -> None:
    """The goal dialog for d1, its input prefilled with the current goal."""
    assert snap_compare(seeded_app(), terminal_size=TERMINAL, press=["g"])
