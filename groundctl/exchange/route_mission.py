"""A drone's route as the MAVLink mission groundctl uploads (groundctl.mission_client.route_to_items), for export."""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass

from groundctl.mission_client import MissionItem, home_of, route_to_items
from planner.missionfile.model import DroneSpec
from planner.world.grid import Frame
from planner.world.route import Route, RouteStep
from planner.world.types import WAIT, Cell


@dataclass(frozen=True)
class RouteMission:
    """One drone's mission: item 0 home, item 1 NAV_TAKEOFF, one NAV_WAYPOINT per step, NAV_LAND."""

    drone_id: str
    start_step: int
    home: tuple[float, float, float]
    """(lat_deg, lon_deg, alt_m AMSL): the ground below the start cell."""
    items: tuple[MissionItem, ...]
    cells: tuple[Cell, ...]
    """The route's cell at each step (item k + 1 is cells[k])."""

    def geo_points(self) -> list[tuple[float, float, float]]:
        """(lat_deg, lon_deg, alt_m AMSL) of every route step, from the items (what a consumer sees)."""
        home_alt_m = self.home[2]
        return [(i.x / 1e7, i.y / 1e7, home_alt_m + i.z) for i in self.items[1:-1]]


def route_missions(drones: Sequence[DroneSpec], routes: Mapping[str, Route], frame: Frame,
                   step_s: float) -> list[RouteMission]:
    """The mission of every drone that has a route, in fleet order."""
    missions = []
    for drone in drones:
        route = routes.get(drone.id)
        if route is None:
            continue
        home = home_of(route, frame)
        items = tuple(route_to_items(route, frame, home, step_s))
        missions.append(RouteMission(drone.id, route.start.step, home, items,
                                     tuple(Cell(*s.cell) for s in route.steps)))
    return missions


def route_from_cells(cells: Sequence[Cell], start_step: int) -> Route:
    """A route from its cells alone (a recorded upload): a repeated cell is a wait; fuel is not known (0)."""
    steps = [RouteStep(start_step, cells[0], 0.0)]
    for k, cell in enumerate(cells[1:], start=1):
        steps.append(RouteStep(start_step + k, cell, 0.0, WAIT if cell == cells[k - 1] else None))
    return Route(tuple(steps))
