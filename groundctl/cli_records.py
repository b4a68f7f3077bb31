"""Commands on a recorded flight's output folder: ``report``, ``replay``, ``animate``, ``export``."""

from __future__ import annotations

import sys
from pathlib import Path
from typing import TYPE_CHECKING

import click

from planner.world.errors import MissionError

if TYPE_CHECKING:
    from groundctl.records import FlightRecord

EXIT_BAD_INPUT = 2


def _load(out_dir: Path, mission: Path | None) -> FlightRecord:
    from groundctl.records import RecordError, load_flight

    try:
        return load_flight(out_dir, mission)
    except (RecordError, MissionError) as exc:
        click.echo(str(exc), err=True)
        sys.exit(EXIT_BAD_INPUT)


_OUT_DIR = click.argument("out_dir", metavar="OUT_DIR", type=click.Path(file_okay=False, path_type=Path))
_MISSION = click.option("--mission", "mission_path", type=click.Path(dir_okay=False, path_type=Path), default=None,
                        help="The mission flown (default: OUT_DIR/mission.yaml, which `fly` writes).")


@click.command("report")
@_OUT_DIR
@_MISSION
def report(out_dir: Path, mission_path: Path | None) -> None:
    """Draw the pictures (OUT_DIR/pictures/*.png, *.svg) and write OUT_DIR/report.html for a recorded flight."""
    from groundctl.flight_outputs import PICTURE_DIR, write_outputs
    flight = _load(out_dir, mission_path)
    written = write_outputs(flight)
    click.echo(f"Wrote {len(written) - 1} pictures to {out_dir / PICTURE_DIR} and {written[-1]}")


@click.command("animate")
@_OUT_DIR
@_MISSION
@click.option("--fps", type=int, default=10, show_default=True, help="Frames per second.")
@click.option("--duration-s", type=float, default=8.0, show_default=True, help="Length of the animation.")
@click.option("--output", type=click.Path(dir_okay=False, path_type=Path), default=None,
              help="The file to write (.gif, or .mp4 when ffmpeg is installed; default OUT_DIR/flight.gif).")
def animate(out_dir: Path, mission_path: Path | None, fps: int, duration_s: float, output: Path | None) -> None:
    """Animate a recorded flight from above: drones, their trails, storms as they open and close."""
    from groundctl.animation import write_animation
    if fps < 1 or fps > 60:
        click.echo(f"groundctl animate: --fps must be in 1..60, not {fps}", err=True)
        sys.exit(EXIT_BAD_INPUT)
    if not 0 < duration_s <= 120:
        click.echo(f"groundctl animate: --duration-s must be in (0, 120], not {duration_s}", err=True)
        sys.exit(EXIT_BAD_INPUT)
    target = output if output is not None else out_dir / "flight.gif"
    if target.suffix not in (".gif", ".mp4"):
        click.echo(f"groundctl animate: --output must end in .gif or .mp4, not {target.name}", err=True)
        sys.exit(EXIT_BAD_INPUT)
    flight = _load(out_dir, mission_path)
    try:
        frames = write_animation(flight, target, fps=fps, duration_s=duration_s)
    except RuntimeError as exc:
        click.echo(f"groundctl animate: {exc}", err=True)
        sys.exit(EXIT_BAD_INPUT)
    click.echo(f"Wrote {target}: {frames} frames at {fps} fps")


@click.command("replay")
@_OUT_DIR
@_MISSION
@click.option("--speed", type=float, default=1.0, show_default=True,
              help="Mission steps per second to start with ([ and ] change it while playing).")
def replay(out_dir: Path, mission_path: Path | None, speed: float) -> None:
    """Play a recorded flight in the terminal UI: space pause, left/right seek, [ ] speed, q quit."""
    from groundctl.tui.replay_app import ReplayApp

    if not speed > 0:
        click.echo(f"groundctl replay: --speed must be > 0, not {speed}", err=True)
        sys.exit(EXIT_BAD_INPUT)
    flight = _load(out_dir, mission_path)
    ReplayApp(flight, speed=speed).run()


@click.command("export")
@_OUT_DIR
@_MISSION
@click.option("--to", "export_dir", type=click.Path(file_okay=False, path_type=Path), default=None,
              help="Where the files go (default: OUT_DIR/exchange).")
def export(out_dir: Path, mission_path: Path | None, export_dir: Path | None) -> None:
    """Write each drone's last uploaded route (.plan, .waypoints) and the fleet's (GeoJSON, KML) of a recorded
    flight: the missions the vehicles flew in the end, replans included."""
    from groundctl.exchange import export_routes, route_missions
    from groundctl.exchange.route_mission import route_from_cells

    flight = _load(out_dir, mission_path)
    mission = flight.mission
    routes = {d.id: route_from_cells(d.uploads[-1].cells, d.uploads[-1].start_step) for d in flight.drones
              if d.uploads}
    missions = route_missions(mission.drones, routes, mission.world.frame, mission.options.step_s)
    target = export_dir if export_dir is not None else out_dir / "exchange"
    written = export_routes(target, missions, mission.world, mission.name)
    click.echo(f"exported {len(missions)} routes to {target} ({len(written)} files)")


COMMANDS = (report, animate, replay, export)
