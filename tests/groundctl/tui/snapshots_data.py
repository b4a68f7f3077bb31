"""Hand-made FleetSnapshots for widget tests."""

from __future__ import annotations

from groundctl.fleet_state import AirspaceView, DroneView, FleetSnapshot
from planner.world.types import Cell


def drone_view(drone_id: str, cell: Cell | None, goal: Cell, *, state: str = "flying", fuel: float = 15.0,
               route: tuple[Cell, ...] = (), link_up: bool = True, replans: int = 0) -> DroneView:
    return DroneView(id=drone_id, state=state, cell=cell, goal=goal, fuel=fuel, fuel_capacity=20.0,
                     next_waypoint=route[0] if route else None, eta_steps=len(route) if route else None,
                     replans=replans, link_up=link_up, route=route, fuel_history=(20.0, 19.0, fuel))


def tiny_snapshot(step: int = 3) -> FleetSnapshot:
    """A 4 x 3 x 2 world: obstacle (1,1,0), station (0,0,0), safe pad (3,0,0), storm (0,2,0), turbulence
    (3,2,0), traffic at (0,1,1), wind east at (2,0,0); d1 at (2,1,0) heading for (3,1,1) by (3,1,0);
    d2 at (3,2,1)."""
    airspace = AirspaceView(
        size=(4, 3, 2), obstacles=frozenset({Cell(1, 1, 0)}), stations=frozenset({Cell(0, 0, 0)}),
        safe_zones=frozenset({Cell(3, 0, 0)}), closed=frozenset({Cell(0, 2, 0)}),
        turbulence=frozenset({Cell(3, 2, 0)}), traffic=(("N1", Cell(0, 1, 1)),),
        wind={Cell(2, 0, 0): (1, 0, 0)})
    drones = (
        drone_view("d1", Cell(2, 1, 0), Cell(3, 1, 1), route=(Cell(3, 1, 0), Cell(3, 1, 1))),
        drone_view("d2", Cell(3, 2, 1), Cell(0, 0, 1), route=(Cell(2, 1, 1),)),
    )
    return FleetSnapshot(mission="tiny", step=step, mission_time_s=step * 1.0, wind_epoch=0, links_up=2,
                         links_total=2, paused=False, finished=False, drones=drones, airspace=airspace)
