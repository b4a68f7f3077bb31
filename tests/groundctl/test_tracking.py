"""Tracking: snapping with a tolerance, deviations, and the autopilot prediction."""

from __future__ import annotations

import numpy as np

from groundctl.tracking import (
    DroneTrack,
    autopilot_action,
    compare,
    predict_flight,
    snap_position,
)
from planner.world.cost import transition
from planner.world.grid import Frame, empty_world
from planner.world.route import Route, RouteStep
from planner.world.types import WAIT, Cell
from planner.world.wind import WindEpoch, WindSchedule, uniform_field

FRAME = Frame(origin_lat_deg=47.0, origin_lon_deg=8.0, origin_alt_m=400.0, cell_m=10.0, cell_up_m=5.0)


def straight_route(world, start: Cell, moves, start_step: int = 0) -> Route:
    """A route built by the planner's own transition function."""
    steps = [RouteStep(start_step, start, world.fuel.capacity)]
    for move in moves:
        prev = steps[-1]
        result = transition(world, prev.cell, prev.fuel, prev.step, move)
        assert not isinstance(result, str), result
        steps.append(RouteStep(result.step, result.cell, result.fuel, move, result.outcome.wind,
                               result.outcome.burn))
    return Route(tuple(steps))


def test_cell_centre_snaps_to_its_cell() -> None:
    cell = Cell(3, 7, 2)
    lat, lon, alt = FRAME.cell_to_geo(cell)
    snap = snap_position(FRAME, lat, lon, alt)
    assert snap.cell == cell
    assert snap.offset_m < 0.01


def test_position_between_cells_does_not_snap() -> None:
    east, north, up = FRAME.cell_to_local_m(Cell(3, 7, 2))
    lat, lon, alt = FRAME.local_m_to_geo(east + 4.9, north, up)  # almost on the boundary with x = 4
    assert snap_position(FRAME, lat, lon, alt).cell is None
    assert snap_position(FRAME, lat, lon, alt, tolerance_m=6.0).cell == Cell(3, 7, 2)
    lat, lon, alt = FRAME.local_m_to_geo(east + 2.0, north - 1.0, up + 0.5)  # hovering a little off-centre
    assert snap_position(FRAME, lat, lon, alt).cell == Cell(3, 7, 2)


def test_on_plan_observation_is_no_deviation() -> None:
    world = empty_world((6, 6, 4))
    route = straight_route(world, Cell(0, 0, 1), [(1, 0, 0), (1, 0, 0), (1, 1, 0)])
    for entry in route.steps:
        assert compare("d1", route, entry.step, entry.cell, entry.fuel) is None
    assert compare("d1", route, -3, Cell(0, 0, 0), 20.0) is None  # before its start: on the ground
    assert compare("d1", route, 9, Cell(5, 5, 0), 1.0) is None  # after its end: landed
    assert compare("d1", route, 1, None, None) is None  # nothing observed (not snapped, no fuel)


def test_position_deviation_is_reported() -> None:
    world = empty_world((6, 6, 4))
    route = straight_route(world, Cell(0, 0, 1), [(1, 0, 0), (1, 0, 0)])
    deviation = compare("d1", route, 2, Cell(2, 1, 1), 18.0)
    assert deviation is not None
    assert deviation.kind == "position"
    assert deviation.planned_cell == Cell(2, 0, 1)
    assert "(2, 1, 1)" in deviation.describe()


def test_fuel_deviation_beyond_tolerance() -> None:
    world = empty_world((6, 6, 4))
    route = straight_route(world, Cell(0, 0, 1), [(1, 0, 0), (1, 0, 0), (1, 0, 0)])
    assert route.steps[2].fuel == 18.0
    assert compare("d1", route, 2, Cell(2, 0, 1), 18.2) is None  # within 0.25
    assert compare("d1", route, 2, None, 18.2) is None
    deviation = compare("d1", route, 2, None, 17.5)
    assert deviation is not None and deviation.kind == "fuel"
    assert deviation.observed_fuel == 17.5 and deviation.planned_fuel == 18.0
    assert deviation.observed_cell == Cell(2, 0, 1)  # no position given: the planned cell stands
    assert "17.50" in deviation.describe()


def test_track_counts_refuels_and_keeps_history() -> None:
    track = DroneTrack("d1")
    assert not track.record(0, Cell(0, 0, 1), 20.0)
    assert not track.record(1, Cell(1, 0, 1), 19.0)
    assert track.record(2, Cell(2, 0, 1), 20.0)
    assert not track.record(2, None, 20.0)
    assert not track.note_fuel(18.0)
    assert track.note_fuel(19.0)
    assert track.refuels == 2
    assert track.last_fuel == 19.0
    track.note_fuel(20.0)
    assert track.cells == {0: Cell(0, 0, 1), 1: Cell(1, 0, 1), 2: Cell(2, 0, 1)}
    assert track.last_step == 2 and track.fuel[2] == 20.0


def test_autopilot_compensates_for_wind() -> None:
    size = (6, 6, 4)
    wind = WindSchedule(size, (WindEpoch(0, uniform_field(size, (0, 1, 0))),))
    world = empty_world(size, wind=wind)
    # To land on (1, 1, 1) from (0, 0, 1) with a north wind of one cell, fly east only.
    assert autopilot_action(world, Cell(0, 0, 1), 0, Cell(1, 1, 1), hold=False) == (1, 0, 0)


def test_autopilot_holds_at_an_obstacle_and_waits_on_a_pad() -> None:
    size = (4, 4, 3)
    blocked = np.zeros(size, dtype=bool)
    blocked[1, 0, 1] = True
    world = empty_world(size).__class__(size=size, blocked=blocked, stations=frozenset({Cell(0, 0, 1)}))
    assert autopilot_action(world, Cell(0, 0, 1), 0, Cell(1, 0, 1), hold=False) is None
    assert autopilot_action(world, Cell(0, 0, 1), 0, Cell(0, 0, 1), hold=True) == WAIT


def test_prediction_follows_the_waypoints_from_an_off_route_state() -> None:
    world = empty_world((8, 8, 4))
    waypoints = [(Cell(2, 0, 1), False), (Cell(3, 0, 1), False), (Cell(4, 0, 1), False)]
    # Blown one cell north at step 1: the vehicle still aims at (2, 0, 1), diagonally.
    predicted, used = predict_flight(world, RouteStep(1, Cell(1, 1, 1), 19.0), waypoints, until_step=3)
    assert [s.cell for s in predicted] == [Cell(2, 0, 1), Cell(3, 0, 1)]
    assert [s.step for s in predicted] == [2, 3]
    assert used == 2
    assert predicted[-1].fuel == 17.0
    for prev, cur in zip([RouteStep(1, Cell(1, 1, 1), 19.0), *predicted], predicted, strict=False):
        result = transition(world, prev.cell, prev.fuel, prev.step, cur.action)
        assert not isinstance(result, str) and result.cell == cur.cell and result.fuel == cur.fuel


def test_prediction_stops_when_waypoints_run_out() -> None:
    world = empty_world((8, 8, 4))
    predicted, used = predict_flight(world, RouteStep(0, Cell(0, 0, 1), 20.0), [(Cell(1, 0, 1), False)], 5)
    assert [s.cell for s in predicted] == [Cell(1, 0, 1)]
    assert used == 1


def test_prediction_hovers_at_hold_items_off_a_pad() -> None:
    """A route from a hold waits in its hold cell (hold items, one step each) before it moves on: the vehicle
    hovers there, burning 1.0 a step, and the prediction does too (it used to skip them and fly on at once)."""
    world = empty_world((8, 8, 4))
    waypoints = [(Cell(2, 0, 1), True), (Cell(2, 0, 1), True), (Cell(3, 0, 1), False)]
    predicted, used = predict_flight(world, RouteStep(4, Cell(2, 0, 1), 20.0), waypoints, until_step=7)
    assert [(s.step, s.cell, s.action, s.fuel) for s in predicted] == [
        (5, Cell(2, 0, 1), WAIT, 19.0), (6, Cell(2, 0, 1), WAIT, 18.0), (7, Cell(3, 0, 1), (1, 0, 0), 17.0)]
    assert used == 3
