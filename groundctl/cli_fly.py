"""``groundctl fly MISSION [--headless] [--rate R] [--out DIR] [--lead K] [--loss P] [--timeout-s T]
[--ardupilot BIN] [--speedup N]``."""

from __future__ import annotations

import dataclasses
import re
import sys
from pathlib import Path

import click

from groundctl.endpoints import parse_endpoint
from groundctl.errors import EndpointError
from groundctl.signing import KEY_ENV, SigningKeyError, resolve_keys
from planner.missionfile.loader import RATE_RANGE
from planner.missionfile.model import ArdupilotSpec
from planner.world.errors import MissionError

EXIT_BAD_INPUT = 2
DEFAULT_TIMEOUT_S = 1800.0
"""A stuck flight ends after this much wall time (exit 1), never a hang."""
KILL_SPEC = re.compile(r"^[A-Za-z0-9_.-]+@\d+$")


def _fail(message: str) -> None:
    click.echo(f"groundctl fly: {message}", err=True)
    sys.exit(EXIT_BAD_INPUT)


@click.command("fly")
@click.argument("mission_path", metavar="MISSION", type=click.Path(dir_okay=False, path_type=Path))
@click.option("--headless", is_flag=True, help="No UI: one line per event and a progress line.")
@click.option("--rate", type=float, default=None, help="Emulator steps per second (default: the mission's run.rate).")
@click.option("--out", "out_dir", type=click.Path(file_okay=False, path_type=Path), default=None,
              help="Where flight.tlog, events.jsonl and report.json go (default: flight-out/<mission name>).")
@click.option("--lead", "lead_steps", type=int, default=None,
              help="Replans keep this many steps ahead unchanged (default: the mission's run.lead_steps).")
@click.option("--loss", type=float, default=0.0, help="Emulator packet loss per direction, 0 <= P < 1.")
@click.option("--timeout-s", type=float, default=DEFAULT_TIMEOUT_S, show_default=True,
              help="Wall-clock limit of the whole flight (exit 1 when reached).")
@click.option("--kill", multiple=True, metavar="ID@STEP",
              help="Emulator only: drone ID stops answering from mission step STEP (fault injection).")
@click.option("--on-signal", "safe_mode", type=click.Choice(["land", "loiter"]), default="land", show_default=True,
              help="What every airborne drone is told on SIGINT or SIGTERM before the flight ends.")
@click.option("--signing-key-file", type=click.Path(dir_okay=False, path_type=Path), default=None,
              help="Sign every link (MAVLink 2): one KEY line (fleet-wide) or ID KEY lines (* for the rest). "
                   "Also $GROUNDCTL_SIGNING_KEY_FILE, or a fleet-wide key (64 hex) in $GROUNDCTL_SIGNING_KEY.")
@click.option("--ardupilot", "sitl_binary", type=click.Path(dir_okay=False, path_type=Path), default=None,
              help="Start one ArduCopter SITL instance of this binary per drone (instead of ardupilot.binary).")
@click.option("--speedup", type=float, default=None,
              help="SITL speedup for the instances groundctl starts (default: the mission's ardupilot.speedup, or 1).")
def fly(mission_path: Path, headless: bool, rate: float | None, out_dir: Path | None, lead_steps: int | None,
        loss: float, timeout_s: float, kill: tuple[str, ...], safe_mode: str, signing_key_file: Path | None,
        sitl_binary: Path | None, speedup: float | None) -> None:
    """Plan, upload and fly MISSION; exit 0 only if every drone arrived or parked and the referee saw no
    collision, crash or fuel-out."""
    from planner.missionfile.loader import load_mission

    if not mission_path.is_file():
        _fail(f"{mission_path}: no such mission file")
    try:
        mission = load_mission(mission_path)
    except MissionError as exc:
        click.echo(str(exc), err=True)
        sys.exit(EXIT_BAD_INPUT)
    if rate is not None and not RATE_RANGE[0] <= rate <= RATE_RANGE[1]:
        _fail(f"--rate must be within {RATE_RANGE[0]:g}..{RATE_RANGE[1]:g} steps/s, not {rate:g}")
    for drone in mission.drones:
        if drone.endpoint is not None:
            try:
                parse_endpoint(drone.endpoint)
            except EndpointError as exc:
                _fail(f"{mission.path}: drone {drone.id}: {exc}")
    if not 0.0 <= loss < 1.0:
        _fail(f"--loss must be in [0, 1), not {loss}")
    if lead_steps is not None and lead_steps < 0:
        _fail(f"--lead must be >= 0, not {lead_steps}")
    if not timeout_s > 0:
        _fail(f"--timeout-s must be > 0, not {timeout_s}")
    ids = {d.id for d in mission.drones}
    for spec in kill:
        if not KILL_SPEC.match(spec) or spec.split("@")[0] not in ids:
            _fail(f"--kill {spec!r}: expected ID@STEP with a drone id of the mission")
    if kill and any(d.endpoint is not None for d in mission.drones):
        _fail("--kill works only with the bundled emulator (the mission names endpoints)")
    if sitl_binary is not None and not sitl_binary.is_file():
        _fail(f"--ardupilot {sitl_binary}: no such file")
    if speedup is not None and not 0 < speedup <= 100:
        _fail(f"--speedup must be in (0, 100], not {speedup}")
    if speedup is not None and sitl_binary is None and mission.ardupilot is None:
        _fail("--speedup needs --ardupilot or an ardupilot: section in the mission")
    if (sitl_binary is not None or mission.ardupilot is not None) and kill:
        _fail("--kill works only with the bundled emulator, not with ArduCopter SITL")
    if sitl_binary is not None or speedup is not None:
        base = mission.ardupilot or ArdupilotSpec()
        mission = dataclasses.replace(mission, ardupilot=dataclasses.replace(
            base, binary=str(sitl_binary.resolve()) if sitl_binary is not None else base.binary,
            speedup=speedup if speedup is not None else base.speedup))
    # Absolute from here on: the emulator child runs in a folder of its own and must write to the same place.
    out = (out_dir if out_dir is not None else Path("flight-out") / mission.name).resolve()
    emulator_args = tuple(arg for spec in kill for arg in ("--kill", spec))
    try:
        keys, key_file = resolve_keys(signing_key_file)
    except SigningKeyError as exc:
        _fail(str(exc))
    if keys:
        unknown = sorted(set(keys) - ids - {"*"})
        if unknown:
            _fail(f"signing keys for drones the mission does not have: {', '.join(unknown)}")
        # The emulator reads the same keys the same way (a file path or the variable's name, never the key).
        emulator_args += (("--signing-key-file", str(key_file)) if key_file is not None
                          else ("--signing-key-env", KEY_ENV))
    if headless:
        from groundctl.headless import run_headless

        code = run_headless(mission, out_dir=out, rate=rate, lead_steps=lead_steps, loss=loss,
                            timeout_s=timeout_s, emulator_args=emulator_args, safe_mode=safe_mode,
                            signing_keys=keys)
    else:
        try:
            from groundctl.tui.app import run_app
        except ImportError:
            _fail("the Textual UI (groundctl.tui) is not available in this build; use --headless")
        code = run_app(mission, out_dir=out, rate=rate, lead_steps=lead_steps, loss=loss, timeout_s=timeout_s,
                       emulator_args=emulator_args, safe_mode=safe_mode, signing_keys=keys)
    from groundctl.flight_outputs import write_after_flight

    write_after_flight(mission_path, out)
    sys.exit(code)
