"""Exchange formats other ground stations and map tools read: QGC .plan, QGC WPL 110, GeoJSON, KML."""

from __future__ import annotations

from groundctl.exchange.export import export_routes
from groundctl.exchange.geojson import fleet_geojson
from groundctl.exchange.kml import fleet_kml
from groundctl.exchange.qgc_plan import qgc_plan
from groundctl.exchange.route_mission import RouteMission, route_missions
from groundctl.exchange.wpl import parse_wpl, wpl_text

__all__ = ["RouteMission", "export_routes", "fleet_geojson", "fleet_kml", "parse_wpl", "qgc_plan",
           "route_missions", "wpl_text"]
