"""The benchmarks read their command lines through benchmarks.command_line: one line and exit 2 on bad usage."""

from __future__ import annotations

from dataclasses import dataclass

import click
import pytest

from benchmarks.command_line import read_options
from benchmarks.fleet import FleetOptions
from benchmarks.fleet import parse_command_line as fleet_command_line


@dataclass(frozen=True)
class _Options:
    count: int


@click.command()
@click.option("--count", type=int, default=1)
def _read(count: int) -> _Options:
    return _Options(count)


def test_options_come_back_as_the_callback_returned_them() -> None:
    assert read_options(_read, ["--count", "3"], "prog", _Options) == _Options(3)
    assert isinstance(fleet_command_line(["--cases", "sweep"]), FleetOptions)


def test_bad_usage_is_one_line_and_exit_2(capsys: pytest.CaptureFixture[str]) -> None:
    with pytest.raises(SystemExit) as exited:
        fleet_command_line(["--replans", "many"])
    assert exited.value.code == 2
    err = capsys.readouterr().err
    assert err.startswith("python -m benchmarks.fleet: ") and err.count("\n") == 1


def test_help_exits_0(capsys: pytest.CaptureFixture[str]) -> None:
    with pytest.raises(SystemExit) as exited:
        read_options(_read, ["--help"], "prog", _Options)
    assert exited.value.code == 0
    assert "--count" in capsys.readouterr().out
