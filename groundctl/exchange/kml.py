"""The fleet's routes as KML 2.2 (Google Earth and most map tools): one placemark per drone, absolute altitude."""

from __future__ import annotations

import xml.etree.ElementTree as ET
from collections.abc import Sequence

from groundctl.exchange.route_mission import RouteMission
from planner.world.grid import World

KML_NS = "http://www.opengis.net/kml/2.2"


def _colour(i: int, n: int) -> str:
    """KML's aabbggrr, spread over the hue wheel."""
    import colorsys

    r, g, b = colorsys.hsv_to_rgb(i / max(n, 1), 0.9, 0.9)
    return f"ff{int(b * 255):02x}{int(g * 255):02x}{int(r * 255):02x}"


def fleet_kml(missions: Sequence[RouteMission], world: World, name: str) -> str:
    """The KML document text."""
    ET.register_namespace("", KML_NS)
    kml = ET.Element(f"{{{KML_NS}}}kml")
    doc = ET.SubElement(kml, f"{{{KML_NS}}}Document")
    ET.SubElement(doc, f"{{{KML_NS}}}name").text = name
    for i, mission in enumerate(missions):
        style = ET.SubElement(doc, f"{{{KML_NS}}}Style", id=f"route-{mission.drone_id}")
        line = ET.SubElement(style, f"{{{KML_NS}}}LineStyle")
        ET.SubElement(line, f"{{{KML_NS}}}color").text = _colour(i, len(missions))
        ET.SubElement(line, f"{{{KML_NS}}}width").text = "3"
    for mission in missions:
        mark = ET.SubElement(doc, f"{{{KML_NS}}}Placemark")
        ET.SubElement(mark, f"{{{KML_NS}}}name").text = mission.drone_id
        ET.SubElement(mark, f"{{{KML_NS}}}styleUrl").text = f"#route-{mission.drone_id}"
        geometry = ET.SubElement(mark, f"{{{KML_NS}}}LineString")
        ET.SubElement(geometry, f"{{{KML_NS}}}altitudeMode").text = "absolute"
        ET.SubElement(geometry, f"{{{KML_NS}}}coordinates").text = " ".join(
            f"{lon:.8f},{lat:.8f},{alt:.3f}" for lat, lon, alt in mission.geo_points())
    frame = world.frame
    for kind, cells in (("station", world.stations), ("safe pad", world.safe_zones)):
        for cell in sorted(cells):
            lat, lon, alt = frame.cell_to_geo(cell)
            mark = ET.SubElement(doc, f"{{{KML_NS}}}Placemark")
            ET.SubElement(mark, f"{{{KML_NS}}}name").text = f"{kind} {tuple(cell)}"
            point = ET.SubElement(mark, f"{{{KML_NS}}}Point")
            ET.SubElement(point, f"{{{KML_NS}}}altitudeMode").text = "absolute"
            ET.SubElement(point, f"{{{KML_NS}}}coordinates").text = f"{lon:.8f},{lat:.8f},{alt:.3f}"
    ET.indent(kml)
    return '<?xml version="1.0" encoding="UTF-8"?>\n' + ET.tostring(kml, encoding="unicode") + "\n"
