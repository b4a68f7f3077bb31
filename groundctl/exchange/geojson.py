"""The fleet's routes as GeoJSON (RFC 7946: lon, lat, alt), with the pads as points."""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

from groundctl.exchange.route_mission import RouteMission
from planner.world.grid import World


def fleet_geojson(missions: Sequence[RouteMission], world: World) -> dict[str, Any]:
    """A FeatureCollection: one LineString per drone (altitude AMSL in metres), a Point per pad."""
    features: list[dict[str, Any]] = []
    for mission in missions:
        points = mission.geo_points()
        features.append({
            "type": "Feature",
            "geometry": {"type": "LineString", "coordinates": [[lon, lat, alt] for lat, lon, alt in points]},
            "properties": {"drone": mission.drone_id, "kind": "route", "start_step": mission.start_step,
                           "steps": len(points) - 1, "start": list(mission.cells[0]),
                           "goal": list(mission.cells[-1])},
        })
    frame = world.frame
    for kind, cells in (("station", world.stations), ("safe_zone", world.safe_zones)):
        for cell in sorted(cells):
            lat, lon, alt = frame.cell_to_geo(cell)
            features.append({"type": "Feature", "geometry": {"type": "Point", "coordinates": [lon, lat, alt]},
                             "properties": {"kind": kind, "cell": list(cell)}})
    return {"type": "FeatureCollection", "features": features}
