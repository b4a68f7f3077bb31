"""The README's "After the flight" commands, run as written from the root of the fresh clone where the README's
headless fly line flew (tests/conftest.py `readme_flight`: one flight serves both)."""

from __future__ import annotations

import re
import shlex
import subprocess
from pathlib import Path

import pytest

from tests.fresh_clone import ReadmeFlight, clone_env

REPO = Path(__file__).resolve().parents[3]
MARKER = "<!-- outputs:commands -->"


def readme_output_commands() -> list[str]:
    """The command lines of the README's block after MARKER (without their trailing comments)."""
    text = (REPO / "README.md").read_text(encoding="utf-8")
    block = re.search(re.escape(MARKER) + r"\n```bash\n(.*?)```", text, re.S)
    if block is None:
        raise AssertionError(f"README.md has no bash block after {MARKER}")
    lines = []
    for line in block.group(1).splitlines():
        command = line.split("  #")[0].strip()
        if command:
            lines.append(command)
    return lines


def readme_command(program: str) -> str:
    """The README line that runs ``program`` (e.g. ``groundctl report``)."""
    found = [c for c in readme_output_commands() if c.startswith(program + " ")]
    if len(found) != 1:
        raise AssertionError(f"expected one {program!r} line in the README's outputs block, found {found}")
    return found[0]


def option_value(command: str, option: str) -> str:
    words = shlex.split(command)
    return words[words.index(option) + 1]


def run_readme(flight: ReadmeFlight, command: str, timeout_s: float = 240.0) -> subprocess.CompletedProcess[str]:
    """Run a README line with bash from the clone's root, as a reader would paste it after the flight."""
    return subprocess.run(["bash", "-c", command], cwd=flight.clone, env=clone_env(flight.clone), capture_output=True,
                          text=True, timeout=timeout_s)


@pytest.fixture(scope="session")
def fleet5_out(readme_flight: ReadmeFlight) -> Path:
    """The folder the README's fly line wrote (flown once per test session)."""
    command = readme_command("groundctl fly")
    assert command == readme_flight.command, "the outputs block starts with the README's headless fly line"
    done = readme_flight.run
    assert done.returncode == 0, done.stdout[-3000:] + done.stderr[-3000:]
    out = readme_flight.clone / option_value(command, "--out")
    assert (out / "report.json").is_file(), done.stdout[-2000:]
    return out
