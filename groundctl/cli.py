"""The ``groundctl`` command line: ``check`` and ``plan`` here, ``fly`` from groundctl.cli_fly if present."""

from __future__ import annotations

import importlib
import importlib.util
import sys
import time
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path

import click

from groundctl.cli_records import COMMANDS as RECORD_COMMANDS
from planner.missionfile.loader import load_mission
from planner.missionfile.model import DroneSpec, Mission
from planner.world.errors import MissionError
from planner.world.route import Infeasible, Route, RouteQuery, RouteResult

EXIT_OK = 0
EXIT_INFEASIBLE = 1
"""``plan``: some drone has no route (the others are still planned and written)."""
EXIT_BAD_INPUT = 2


@dataclass(frozen=True)
class DronePlan:
    """One drone's planning outcome with the time it took."""

    drone: DroneSpec
    result: RouteResult
    planning_ms: float


def plan_independent(mission: Mission, on_plan: Callable[[DronePlan], None] | None = None) -> list[DronePlan]:
    """Plan every drone on its own (no reservations: collision avoidance is the fleet planner's job).

    Args:
        mission: the loaded mission; routes are planned in ``mission.world`` with its run options.
        on_plan: called with each drone's plan as soon as it is made (progress for long fleets).

    Returns:
        One DronePlan per drone, in fleet order.
    """
    from planner.search.astar import plan_route  # the search is the slow import; `check` does not need it

    plans = []
    for drone in mission.drones:
        query = RouteQuery(
            drone.start,
            drone.goal,
            drone.start_step,
            horizon=mission.options.horizon,
            objective=mission.options.objective,
        )
        began = time.perf_counter()
        result = plan_route(mission.world, query)
        plans.append(DronePlan(drone, result, (time.perf_counter() - began) * 1000.0))
        if on_plan is not None:
            on_plan(plans[-1])
    return plans


def _reason(infeasible: Infeasible | None) -> str:
    if infeasible is None:
        return "no route"
    return f"{infeasible.reason}: {infeasible.detail}" if infeasible.detail else infeasible.reason


def format_header(ids: Sequence[str]) -> tuple[str, int]:
    """The table header for these drone ids, and the id column width."""
    width = max([len("drone"), *(len(i) for i in ids)])
    return f"{'drone':<{width}}  {'steps':>5}  {'fuel':>6}  {'refuels':>7}  {'plan ms':>8}  status", width


def format_row(plan: DronePlan, width: int, status: str = "planned") -> str:
    """One drone's table row: steps, fuel burned, refuels, planning ms, status (and why when infeasible).

    ``status`` is what a drone with a route is shown as (a fleet plan's parked drones say where).
    """
    route = plan.result.route
    if route is None:
        return (f"{plan.drone.id:<{width}}  {'-':>5}  {'-':>6}  {'-':>7}  {plan.planning_ms:>8.1f}  "
                f"infeasible ({_reason(plan.result.infeasible)})")
    return (f"{plan.drone.id:<{width}}  {route.length:>5}  {route.fuel_burned:>6.1f}  "
            f"{route.refuels:>7}  {plan.planning_ms:>8.1f}  {status}")


def format_totals(plans: Sequence[DronePlan]) -> list[str]:
    """Totals: drones planned/infeasible, total/average planning ms, average steps and fuel, refuels."""
    routes = [p.result.route for p in plans if p.result.route is not None]
    total_ms = sum(p.planning_ms for p in plans)
    lines = [f"drones: {len(plans)}, planned: {len(routes)}, infeasible: {len(plans) - len(routes)}",
             f"planning ms: total {total_ms:.1f}, average {total_ms / max(len(plans), 1):.1f}"]
    if routes:
        lines.append(f"average steps: {sum(r.length for r in routes) / len(routes):.2f}, "
                     f"average fuel: {sum(r.fuel_burned for r in routes) / len(routes):.2f}, "
                     f"refuels: {sum(r.refuels for r in routes)}")
    return lines


def format_table(plans: Sequence[DronePlan]) -> list[str]:
    """The per-drone table and the totals, as lines."""
    header, width = format_header([p.drone.id for p in plans])
    return [header, *(format_row(p, width) for p in plans), "", *format_totals(plans)]


def _load(path: str) -> Mission:
    """Load a mission or exit 2 with the loader's one-line message on stderr."""
    try:
        return load_mission(path)
    except MissionError as err:
        click.echo(str(err), err=True)
        sys.exit(EXIT_BAD_INPUT)


@click.group(name="groundctl", context_settings={"help_option_names": ["-h", "--help"]})
def groundctl() -> None:
    """Plan, check and fly drone-fleet missions."""


@groundctl.command()
@click.argument("mission", type=click.Path(dir_okay=False))
def check(mission: str) -> None:
    """Check MISSION: print a summary (exit 0) or the first error as file:line:column: field: msg (exit 2)."""
    loaded = _load(mission)
    world = loaded.world
    nx, ny, nz = world.size
    closures = len(world.closures)
    epochs = len(world.wind.epochs)
    events = len(loaded.events)
    click.echo(
        f"{mission}: ok: mission {loaded.name!r}, grid {nx}x{ny}x{nz}, "
        f"{int(world.blocked.sum())} obstacle cells ({world.blocked.mean():.1%}), "
        f"{len(world.stations)} stations, {len(world.safe_zones)} safe zones, {closures} storms, "
        f"wind {'calm' if world.wind.is_calm() else f'{epochs} epochs'}, "
        f"fuel {world.fuel.capacity:g}/{world.fuel.refuel:g}, {len(loaded.drones)} drones, "
        f"{events} events"
    )


@groundctl.command()
@click.argument("mission", type=click.Path(dir_okay=False))
@click.option(
    "--json",
    "json_path",
    type=click.Path(dir_okay=False),
    default=None,
    help="Write the plan document (groundctl-plan/1) to this file.",
)
@click.option(
    "--independent",
    is_flag=True,
    help="Plan each drone on its own, without collision avoidance.",
)
@click.option(
    "--export",
    "export_dir",
    type=click.Path(file_okay=False),
    default=None,
    help="Write each route as a QGroundControl .plan and a QGC WPL 110 file, the fleet as GeoJSON and KML.",
)
def plan(mission: str, json_path: str | None, independent: bool, export_dir: str | None) -> None:
    """Plan the fleet of MISSION collision-free (or each drone alone) and print the table and Table 1.

    Exit 0 when every drone has a route to its goal (and, for a fleet plan, the validator accepts the
    whole plan), 1 when some drone is infeasible or parked or the plan is invalid, 2 on bad input.
    """
    loaded = _load(mission)
    if independent:
        header, width = format_header([d.id for d in loaded.drones])
        click.echo(header)
        plans = plan_independent(loaded, lambda p: click.echo(format_row(p, width)))
        click.echo("")
        for line in format_totals(plans):
            click.echo(line)
        from planner.plandoc.document import plan_document

        _write_document(json_path, lambda: plan_document(loaded, [p.drone for p in plans],
                                                         [p.result for p in plans]))
        _export(export_dir, loaded, {p.drone.id: p.result.route for p in plans if p.result.route is not None})
        sys.exit(EXIT_OK if all(p.result.ok for p in plans) else EXIT_INFEASIBLE)

    from planner.fleet.metrics import compute_metrics, format_table1
    from planner.plandoc.fleet_io import fleet_plan_document, plan_mission_fleet

    fleet = plan_mission_fleet(loaded)
    header, width = format_header([d.id for d in loaded.drones])
    click.echo(header)
    for drone in loaded.drones:
        route = fleet.routes.get(drone.id)
        result = RouteResult(route) if route is not None else RouteResult(None, fleet.infeasible.get(drone.id))
        pad = fleet.parked.get(drone.id)
        status = f"parked at {tuple(pad)}" if pad is not None else "planned"
        click.echo(format_row(DronePlan(drone, result, fleet.planning_ms.get(drone.id, 0.0)), width, status))
    metrics = compute_metrics(fleet, loaded.options.objective)
    click.echo("")
    click.echo(format_table1(metrics))
    _write_document(json_path, lambda: fleet_plan_document(loaded, fleet))
    _export(export_dir, loaded, fleet.routes)
    complete = metrics.valid and not fleet.infeasible and not fleet.parked
    sys.exit(EXIT_OK if complete else EXIT_INFEASIBLE)


def _write_document(json_path: str | None, make_document: Callable[[], dict[str, object]]) -> None:
    """Write the plan document to ``json_path`` (if given) atomically, or exit 2 if it cannot be written."""
    if json_path is None:
        return
    from planner.plandoc.document import write_plan_document

    try:
        write_plan_document(json_path, make_document())
    except OSError as exc:
        click.echo(f"{json_path}: cannot write the plan document: {exc.strerror or exc}", err=True)
        sys.exit(EXIT_BAD_INPUT)
    click.echo(f"plan written to {json_path}")


def _export(export_dir: str | None, mission: Mission, routes: Mapping[str, Route]) -> None:
    """Write the exchange files of these routes into ``export_dir`` (if given), or exit 2 if it cannot."""
    if export_dir is None:
        return
    from groundctl.exchange import export_routes, route_missions

    missions = route_missions(mission.drones, routes, mission.world.frame, mission.options.step_s)
    try:
        written = export_routes(export_dir, missions, mission.world, mission.name)
    except OSError as exc:
        click.echo(f"{export_dir}: cannot write the exchange files: {exc.strerror or exc}", err=True)
        sys.exit(EXIT_BAD_INPUT)
    click.echo(f"exported {len(missions)} routes to {export_dir} ({len(written)} files: .plan, .waypoints, "
               f"{mission.name}.geojson, {mission.name}.kml)")


for _command in RECORD_COMMANDS:
    groundctl.add_command(_command)

@groundctl.command()
@click.argument("mission", type=click.Path(dir_okay=False))
@click.option("--timeout-s", type=float, default=600.0, show_default=True,
              help="Give up (exit 1) if not every vehicle is on the ground by then.")
@click.option("--signing-key-file", type=click.Path(dir_okay=False, path_type=Path), default=None,
              help="The keys the vehicles were flown with (see `fly`); also the GROUNDCTL_SIGNING_KEY variables.")
def resume(mission: str, timeout_s: float, signing_key_file: Path | None) -> None:
    """Take over MISSION's vehicles after the ground station died: each flying its own mission to its goal
    finishes it, any other airborne one lands where it is; exit 0 once all are on the ground."""
    import asyncio

    from groundctl.printable import printable
    from groundctl.resume import resume_fleet
    from groundctl.signing import SigningKeyError, resolve_keys

    loaded = _load(mission)
    missing = [d.id for d in loaded.drones if d.endpoint is None]
    if missing:
        click.echo(f"{mission}: resume needs an endpoint for every drone (the bundled emulator ends with the "
                   f"station that started it); none for: {', '.join(missing)}", err=True)
        sys.exit(EXIT_BAD_INPUT)
    try:
        keys, _ = resolve_keys(signing_key_file)
    except SigningKeyError as exc:
        click.echo(f"groundctl resume: {exc}", err=True)
        sys.exit(EXIT_BAD_INPUT)
    outcomes = asyncio.run(resume_fleet(loaded, timeout_s=timeout_s, signing_keys=keys,
                                        emit=lambda line: click.echo(line)))
    for outcome in outcomes:
        state = "" if outcome.action == "on the ground" else (
            "; on the ground" if outcome.landed else "; NOT on the ground")
        click.echo(printable(f"{outcome.drone}: {outcome.action}{state}"
                             + (f" ({outcome.detail})" if outcome.detail else "")))
    sys.exit(EXIT_OK if all(o.landed for o in outcomes) else EXIT_INFEASIBLE)


# `fly` lives in its own module (another engineer's); a missing module is fine, a broken one must show.
if importlib.util.find_spec("groundctl.cli_fly") is not None:
    groundctl.add_command(importlib.import_module("groundctl.cli_fly").fly)


def main(argv: Sequence[str] | None = None) -> None:
    """Console-script entry point (``groundctl = "groundctl.cli:main"``)."""
    groundctl.main(args=list(argv) if argv is not None else None, prog_name="groundctl")


if __name__ == "__main__":
    main()
