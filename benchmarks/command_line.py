"""The benchmarks read their command lines as the emulator's entry points do (`sitl_sim.command_line`): a usage
error is one line and exit 2, an abort exit 1, --help exit 0; otherwise what the click command returned."""

from __future__ import annotations

from sitl_sim.command_line import read_command_line as read_options

__all__ = ["read_options"]
