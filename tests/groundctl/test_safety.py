"""The safety rules' judgement of a route against closures (groundctl.safety): pure, hand-built worlds."""

from __future__ import annotations

import pytest

from groundctl.safety import HOLD_SAFE_STEPS, closure_threat, hold_safe, live_closures
from planner.world.cost import transition
from planner.world.grid import Closure, empty_world
from planner.world.route import Route, RouteStep
from planner.world.types import Cell

EAST = (1, 0, 0)
WALL = frozenset(Cell(x, y, z) for x in (6, 7) for y in range(1, 6) for z in range(3))


def world_with(*closures: Closure):
    world = empty_world((14, 6, 3))
    for closure in closures:
        world = world.with_closure(closure)
    return world


def east_route(world, start: Cell, n: int, start_step: int = 0) -> Route:
    """``n`` steps east from ``start``, built by the planner's own transition function."""
    steps = [RouteStep(start_step, start, world.fuel.capacity)]
    for _ in range(n):
        prev = steps[-1]
        result = transition(empty_world(world.size), prev.cell, prev.fuel, prev.step, EAST)
        assert not isinstance(result, str), result
        steps.append(RouteStep(result.step, result.cell, result.fuel, EAST, result.outcome.wind,
                               result.outcome.burn))
    return Route(tuple(steps))


def test_a_route_into_a_storm_holds_at_the_last_cell_that_stays_open() -> None:
    world = world_with(Closure(6, 40, WALL, "storm"))
    route = east_route(world, Cell(1, 2, 1), 11)  # x = 1 + step
    threat = closure_threat(world, route, 0)
    assert threat is not None
    # At step 5 it would be at x = 6, open then but closing at 6 (not a place to hold); at step 6 at x = 7.
    assert (threat.danger_step, threat.danger_cell, threat.kind) == (6, Cell(7, 2, 1), "storm")
    assert (threat.hold_step, threat.hold_cell) == (4, Cell(5, 2, 1))
    assert "enters a storm" in threat.describe()


def test_a_drone_already_inside_an_area_about_to_close_has_no_hold_cell() -> None:
    world = world_with(Closure(6, 40, WALL, "storm"))
    route = east_route(world, Cell(1, 2, 1), 11)
    threat = closure_threat(world, route, 5)  # at x = 6, inside the wall that closes at step 6
    assert threat is not None
    assert threat.danger_step == 6 and threat.hold_step is None and threat.hold_cell is None
    assert "inside" in threat.describe()


def test_the_move_into_a_closed_cell_counts_even_when_the_wind_would_carry_it_past() -> None:
    # A closure of the single cell the route steers into at step 3 (x = 4); it lands there too (calm).
    world = world_with(Closure(3, 4, frozenset({Cell(4, 2, 1)}), "obstacle"))
    threat = closure_threat(world, east_route(world, Cell(1, 2, 1), 6), 0)
    assert threat is not None and threat.danger_step == 3 and threat.hold_step == 2


@pytest.mark.parametrize("closure", [
    Closure(20, 40, WALL, "storm"),  # after the route has landed
    Closure(0, 3, WALL, "storm"),  # over before it gets there
    Closure(0, None, frozenset({Cell(5, 4, 1)}), "obstacle"),  # beside its corridor
])
def test_routes_clear_of_every_closure_are_left_alone(closure: Closure) -> None:
    world = world_with(closure)
    assert closure_threat(world, east_route(world, Cell(1, 2, 1), 11), 0) is None


def test_only_closures_still_to_come_matter() -> None:
    past, future = Closure(0, 3, WALL, "storm"), Closure(5, None, WALL, "obstacle")
    assert live_closures(world_with(past, future), 4) == [future]
    assert closure_threat(world_with(past), east_route(empty_world((14, 6, 3)), Cell(1, 2, 1), 11), 3) is None


def test_a_hold_cell_must_stay_open_for_the_whole_wait() -> None:
    closures = [Closure(30, 35, frozenset({Cell(5, 2, 1)}), "storm")]
    assert not hold_safe(closures, Cell(5, 2, 1), 0)  # closes within HOLD_SAFE_STEPS
    assert hold_safe(closures, Cell(5, 2, 1), 35)  # over
    assert hold_safe(closures, Cell(5, 2, 1), 30 - HOLD_SAFE_STEPS - 1)  # too far ahead to matter
    assert hold_safe(closures, Cell(4, 2, 1), 0)


def test_a_closure_at_the_drones_next_step_is_found_directly() -> None:
    # An obstacle reported at step 4 on the cell the route enters at step 5: a threat now, hold where it is.
    world = world_with(Closure(4, None, frozenset({Cell(6, 2, 1)}), "obstacle"))
    threat = closure_threat(world, east_route(world, Cell(1, 2, 1), 11), 4)
    assert threat is not None
    assert (threat.danger_step, threat.hold_step, threat.hold_cell, threat.kind) == (5, 4, Cell(5, 2, 1), "obstacle")
    # Its current cell closing under it (a closure learnt late): nowhere to hold on its route.
    inside = closure_threat(world_with(Closure(4, None, frozenset({Cell(5, 2, 1)}), "obstacle")),
                            east_route(world, Cell(1, 2, 1), 11), 4)
    assert inside is not None and inside.danger_step == 4 and inside.hold_step is None


def test_the_hold_step_leaves_room_for_the_command_latency() -> None:
    # The route dips into the storm's future footprint at step 3 (x = 4 is part of it), then out, then in.
    footprint = WALL | {Cell(4, 2, 1)}
    world = world_with(Closure(6, 40, footprint, "storm"))
    route = east_route(world, Cell(1, 2, 1), 11)  # x = 1 + step: safe at steps 0-2 and 4, then the wall
    assert closure_threat(world, route, 0).hold_step == 4  # no latency: the last safe cell
    # A hold that may take effect up to a step before its step needs two safe steps in a row: steps 1-2.
    threat = closure_threat(world, route, 0, window_steps=1)
    assert (threat.hold_step, threat.hold_cell) == (2, Cell(3, 2, 1))
