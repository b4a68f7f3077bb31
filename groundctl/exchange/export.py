"""Write every exchange file of a fleet's routes into one folder."""

from __future__ import annotations

import json
from collections.abc import Sequence
from pathlib import Path

from groundctl.exchange.geojson import fleet_geojson
from groundctl.exchange.kml import fleet_kml
from groundctl.exchange.qgc_plan import qgc_plan
from groundctl.exchange.route_mission import RouteMission
from groundctl.exchange.wpl import wpl_text
from planner.world.grid import World


def export_routes(directory: str | Path, missions: Sequence[RouteMission], world: World, name: str) -> list[Path]:
    """``<id>.plan`` and ``<id>.waypoints`` per drone, ``<name>.geojson`` and ``<name>.kml`` for the fleet.

    Returns:
        The files written.
    """
    out = Path(directory)
    out.mkdir(parents=True, exist_ok=True)
    written = []
    for mission in missions:
        plan = out / f"{mission.drone_id}.plan"
        plan.write_text(json.dumps(qgc_plan(mission), indent=2) + "\n", encoding="utf-8")
        waypoints = out / f"{mission.drone_id}.waypoints"
        waypoints.write_text(wpl_text(mission), encoding="utf-8")
        written += [plan, waypoints]
    geojson = out / f"{name}.geojson"
    geojson.write_text(json.dumps(fleet_geojson(missions, world), indent=1) + "\n", encoding="utf-8")
    kml = out / f"{name}.kml"
    kml.write_text(fleet_kml(missions, world, name), encoding="utf-8")
    return [*written, geojson, kml]
