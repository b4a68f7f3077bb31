"""The Textual terminal UI: watch and steer a fleet driven by groundctl.controller.FleetController."""

from __future__ import annotations

from groundctl.tui.app import GroundctlApp, run_app

__all__ = ["GroundctlApp", "run_app"]
