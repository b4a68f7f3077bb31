"""The meeting rules of the safety guard: flights predicted from where drones are, and who meets whom."""

from __future__ import annotations

from groundctl.meeting import expected_flight, hold_is_clear, meetings
from planner.missionfile.model import Traffic
from planner.world.grid import empty_world
from planner.world.route import Route, RouteStep
from planner.world.types import WAIT, Cell


def east(y: int, start_step: int = 0, length: int = 6) -> Route:
    """A route one cell east per step along row ``y`` of a flat world."""
    return Route(tuple(RouteStep(start_step + i, Cell(i, y, 0), 20.0 - i, (1, 0, 0) if i else None)
                       for i in range(length)))


def test_a_drone_on_its_route_flies_the_route() -> None:
    world = empty_world((10, 10, 1))
    route = east(2)
    flight = expected_flight(world, route, RouteStep(2, Cell(2, 2, 0), 18.0), 3, 4)
    assert [(s.step, s.cell) for s in flight] == [(2, Cell(2, 2, 0)), (3, Cell(3, 2, 0)), (4, Cell(4, 2, 0))]


def test_a_drone_pushed_off_its_route_flies_it_late() -> None:
    world = empty_world((10, 10, 1))
    route = east(2)
    # At step 2 it is still at (1, 2) (held back a step): its autopilot flies the same waypoints a step late.
    flight = expected_flight(world, route, RouteStep(2, Cell(1, 2, 0), 18.0), 3, 4)
    assert [(s.step, s.cell) for s in flight] == [(2, Cell(1, 2, 0)), (3, Cell(2, 2, 0)), (4, Cell(3, 2, 0))]


def test_meetings_in_a_cell_by_a_swap_and_with_an_aircraft() -> None:
    a = [RouteStep(s, Cell(s, 0, 0), 9.0) for s in range(5)]
    b = [RouteStep(s, Cell(4 - s, 0, 0), 9.0) for s in range(5)]  # head-on along the same row
    c = [RouteStep(s, Cell(3, 5, 0), 9.0, WAIT) for s in range(5)]
    found = meetings({"a": a, "b": b, "c": c}, [], 0)
    assert [(m.drone, m.other, m.step) for m in found] == [("a", "b", 2)]  # both in (2, 0, 0) at step 2
    tfc = Traffic("T1", 1, Cell(3, 9, 0), (0, -1, 0), 0, 20)  # south along x=3: in (3, 5) at step 4
    found = meetings({"c": c}, [tfc], 0)
    assert [(m.drone, m.other, m.step, m.cell, m.traffic) for m in found] == [("c", "T1", 4, Cell(3, 5, 0), True)]
    swap_a = [RouteStep(0, Cell(0, 0, 0), 9.0), RouteStep(1, Cell(1, 0, 0), 9.0)]
    swap_b = [RouteStep(0, Cell(1, 0, 0), 9.0), RouteStep(1, Cell(0, 0, 0), 9.0)]
    assert [(m.drone, m.step) for m in meetings({"a": swap_a, "b": swap_b}, [], 0)] == [("a", 1)]
    assert meetings({"a": a, "b": b}, [], 2) == []  # only meetings after from_step


def test_a_hold_is_clear_unless_someone_flies_through_it() -> None:
    a = [RouteStep(s, Cell(s, 0, 0), 9.0) for s in range(5)]
    tfc = Traffic("T1", 1, Cell(3, 9, 0), (0, -1, 0), 0, 20)
    assert not hold_is_clear(Cell(3, 0, 0), 1, 4, "b", {"a": a}, [])
    assert hold_is_clear(Cell(3, 0, 0), 4, 6, "b", {"a": a}, [])
    assert hold_is_clear(Cell(3, 0, 0), 1, 4, "a", {"a": a}, [])  # its own flight does not count
    assert not hold_is_clear(Cell(3, 5, 0), 1, 4, "b", {}, [tfc])


def test_a_flight_meets_an_aircraft_in_its_buffer_unless_it_holds() -> None:
    """One cell from the aircraft's track at the same step is a meeting with a buffer, not without one; a drone
    holding beside the track (nothing to mispredict) meets only an aircraft that flies into its cell."""
    tfc = Traffic("T1", 1, Cell(5, 5, 0), (0, -1, 0), 0, 20)  # south along x=5: (5, 1) at step 4
    c = [RouteStep(s, Cell(s + 1, 0, 0), 9.0) for s in range(6)]  # in (5, 0) at step 4, (6, 0) at step 5
    assert meetings({"c": c}, [tfc], 0) == []
    found = meetings({"c": c}, [tfc], 0, buffer_cells=1)
    assert [(m.step, m.cell) for m in found] == [(4, Cell(5, 0, 0))]
    hold = [RouteStep(s, Cell(4, 1, 0), 9.0, WAIT) for s in range(6)]  # beside the track
    assert meetings({"h": hold}, [tfc], 0, buffer_cells=1) == []
    assert [m.step for m in meetings({"h": [*hold[:3], RouteStep(3, Cell(4, 2, 0), 9.0)]}, [tfc], 0,
                                     buffer_cells=1)] == [3]  # moving up beside it is a meeting
    into = [RouteStep(s, Cell(5, 1, 0), 9.0, WAIT) for s in range(6)]
    assert [m.step for m in meetings({"h": into}, [tfc], 0, buffer_cells=1)] == [4]  # it flies into the hold


def test_a_flight_hovering_beside_an_aircraft_s_track_does_not_meet_it() -> None:
    """A route that waits beside the track (hold items after a hold) is where it is, late or not: only its moves
    into a cell are judged with the buffer."""
    tfc = Traffic("T1", 1, Cell(5, 5, 0), (0, -1, 0), 0, 20)  # south along x=5: (5, 1) at step 4
    waits = [RouteStep(s, Cell(4, 1, 0), 9.0, WAIT) for s in range(6)] + [RouteStep(6, Cell(3, 1, 0), 8.0)]
    assert meetings({"w": waits}, [tfc], 0, buffer_cells=1) == []
    arrives = [RouteStep(0, Cell(4, 0, 0), 9.0), *waits[1:]]  # moves in at step 1, beside (5, 4): not in the buffer
    assert meetings({"w": arrives}, [tfc], 0, buffer_cells=1) == []
    late = [RouteStep(s, Cell(4, 0, 0), 9.0) for s in range(3)] + waits[3:]  # moves in at step 3, beside (5, 2)
    assert [m.step for m in meetings({"w": late}, [tfc], 0, buffer_cells=1)] == [3]


def test_an_aircraft_past_the_grid_s_edge_meets_nobody() -> None:
    tfc = Traffic("T1", 1, Cell(5, 2, 0), (0, -1, 0), 0, 20)  # (5, 0) at step 2, (5, -1) at step 3: gone
    edge = [RouteStep(s, Cell(2 + s, 0, 0), 9.0) for s in range(5)]  # (4, 0) at step 2, (5, 0) at step 3
    assert [m.step for m in meetings({"e": edge}, [tfc], 0, buffer_cells=1)] == [2]
    assert meetings({"e": edge[2:]}, [tfc], 2, buffer_cells=1, size=(10, 10, 1)) == []
    assert [m.step for m in meetings({"e": edge[2:]}, [tfc], 2, buffer_cells=1)] == [3]
