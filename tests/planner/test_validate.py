"""The validator: it accepts legal routes and fleets and names each kind of breach."""

from __future__ import annotations

from dataclasses import replace

from planner.search.astar import plan_route
from planner.search.reservations import Reservations
from planner.search.validate import validate_fleet, validate_route
from planner.world.grid import empty_world
from planner.world.route import Route, RouteQuery, RouteStep
from planner.world.types import WAIT, Cell


def _line(cells: list[Cell], start_step: int = 0, fuel: float = 20.0) -> Route:
    steps = [RouteStep(start_step, cells[0], fuel)]
    for i, cell in enumerate(cells[1:], start=1):
        prev = cells[i - 1]
        move = (cell[0] - prev[0], cell[1] - prev[1], cell[2] - prev[2])
        action = WAIT if move == (0, 0, 0) else move
        burn = 0.0 if action == WAIT else (2.0 if move[2] else 1.0)
        fuel -= burn
        steps.append(RouteStep(start_step + i, cell, fuel, action, (0, 0, 0), burn))
    return Route(tuple(steps))


WORLD = empty_world((5, 5, 2), safe_zones=frozenset({Cell(2, 2, 0)}))


def test_a_planned_route_is_valid() -> None:
    result = plan_route(WORLD, RouteQuery(Cell(0, 0, 0), Cell(4, 3, 1)))
    assert result.route is not None
    assert validate_route(WORLD, result.route, start=Cell(0, 0, 0), goal=Cell(4, 3, 1), start_step=0) == []


def test_wrong_fuel_wrong_cell_and_wrong_goal_are_reported() -> None:
    route = _line([Cell(0, 0, 0), Cell(1, 0, 0), Cell(2, 0, 0)])
    assert validate_route(WORLD, route, start=Cell(0, 0, 0), goal=Cell(2, 0, 0), start_step=0) == []
    bad_fuel = Route((*route.steps[:2], replace(route.steps[2], fuel=19.0)))
    assert any("fuel" in p for p in validate_route(WORLD, bad_fuel, start=Cell(0, 0, 0), goal=Cell(2, 0, 0),
                                                   start_step=0))
    assert any("not at the goal" in p for p in validate_route(WORLD, route, start=Cell(0, 0, 0),
                                                              goal=Cell(3, 0, 0), start_step=0))
    assert any("starts in" in p for p in validate_route(WORLD, route, start=Cell(1, 1, 0), goal=Cell(2, 0, 0),
                                                        start_step=0))
    teleport = Route((route.steps[0], replace(route.steps[1], cell=Cell(3, 3, 0))))
    assert any("lands in" in p for p in validate_route(WORLD, teleport, start=Cell(0, 0, 0), goal=None,
                                                       start_step=0))


def test_illegal_moves_fuel_out_and_horizon() -> None:
    world = empty_world((5, 5, 2))
    world.blocked[1, 0, 0] = True
    route = _line([Cell(0, 0, 0), Cell(1, 0, 0)])
    assert any("blocked" in p for p in validate_route(world, route, start=Cell(0, 0, 0), goal=Cell(1, 0, 0),
                                                      start_step=0))
    wait_off_pad = _line([Cell(0, 1, 0), Cell(0, 1, 0)])
    assert any("wait-off-pad" in p for p in validate_route(world, wait_off_pad, start=Cell(0, 1, 0), goal=None,
                                                           start_step=0))
    dry = _line([Cell(0, 1, 0), Cell(0, 1, 1)], fuel=1.0)
    assert any("out-of-fuel" in p for p in validate_route(world, dry, start=Cell(0, 1, 0), goal=Cell(0, 1, 1),
                                                          start_step=0, start_fuel=1.0))
    ok = _line([Cell(0, 1, 0), Cell(1, 1, 0), Cell(2, 1, 0)])
    assert any("horizon" in p for p in validate_route(world, ok, start=Cell(0, 1, 0), goal=Cell(2, 1, 0),
                                                      start_step=0, horizon_step=1))


def test_continuing_past_the_goal_and_parking_off_a_pad() -> None:
    route = _line([Cell(0, 0, 0), Cell(1, 0, 0), Cell(2, 0, 0)])
    assert any("after landing" in p for p in validate_route(WORLD, route, start=Cell(0, 0, 0), goal=Cell(1, 0, 0),
                                                            start_step=0))
    assert any("off a pad" in p for p in validate_route(WORLD, route, start=Cell(0, 0, 0), goal=None,
                                                        start_step=0))
    parked = _line([Cell(0, 0, 0), Cell(1, 1, 0), Cell(2, 2, 0), Cell(2, 2, 0)])
    assert validate_route(WORLD, parked, start=Cell(0, 0, 0), goal=None, start_step=0) == []


def test_reservations_cells_and_swaps() -> None:
    route = _line([Cell(0, 0, 0), Cell(1, 0, 0), Cell(2, 0, 0)])
    held = Reservations()
    held.hold(Cell(2, 0, 0), 2)
    assert any("reserved" in p for p in validate_route(WORLD, route, start=Cell(0, 0, 0), goal=Cell(2, 0, 0),
                                                       start_step=0, reservations=held))
    swap = Reservations()
    swap.hold_path([(0, Cell(1, 0, 0)), (1, Cell(0, 0, 0))])
    swap.cells.clear()
    assert any("swaps" in p for p in validate_route(WORLD, route, start=Cell(0, 0, 0), goal=Cell(2, 0, 0),
                                                    start_step=0, reservations=swap))


def test_fleet_collision_swap_and_separation() -> None:
    a = _line([Cell(0, 0, 0), Cell(1, 0, 0), Cell(2, 0, 0)])
    b = _line([Cell(2, 0, 0), Cell(1, 0, 0), Cell(0, 0, 0)])
    problems = validate_fleet(WORLD, {"a": a, "b": b}, {"a": Cell(2, 0, 0), "b": Cell(0, 0, 0)})
    assert any("collision" in p for p in problems)
    c = _line([Cell(0, 0, 0), Cell(1, 0, 0)])
    d = _line([Cell(1, 0, 0), Cell(0, 0, 0)])
    assert any("swap" in p for p in validate_fleet(WORLD, {"c": c, "d": d}, {"c": Cell(1, 0, 0), "d": Cell(0, 0, 0)}))
    e = _line([Cell(0, 0, 0), Cell(0, 1, 0)])
    f = _line([Cell(2, 0, 0), Cell(1, 1, 1)])
    goals = {"e": Cell(0, 1, 0), "f": Cell(1, 1, 1)}
    assert validate_fleet(WORLD, {"e": e, "f": f}, goals) == []
    assert any("separation" in p for p in validate_fleet(replace(WORLD, separation=1), {"e": e, "f": f}, goals))


def test_arrival_cell_counts_at_arrival_step_then_the_drone_is_gone() -> None:
    first = _line([Cell(0, 0, 0), Cell(1, 0, 0)])               # lands at (1,0,0) at step 1
    late = _line([Cell(3, 0, 0), Cell(2, 0, 0), Cell(1, 0, 0)])  # passes (1,0,0) at step 2: fine
    at_once = _line([Cell(2, 0, 0), Cell(1, 0, 0)])             # also at (1,0,0) at step 1: collision
    assert validate_fleet(WORLD, {"a": first, "b": late}, {"a": Cell(1, 0, 0), "b": Cell(1, 0, 0)}) == []
    assert any("collision" in p for p in validate_fleet(WORLD, {"a": first, "b": at_once},
                                                        {"a": Cell(1, 0, 0), "b": Cell(1, 0, 0)}))


def test_parked_drone_stays_forever() -> None:
    parked = _line([Cell(1, 2, 0), Cell(2, 2, 0)])  # parks on the safe zone at step 1
    later = _line([Cell(4, 2, 0), Cell(3, 2, 0), Cell(3, 2, 0)][:2] + [Cell(2, 2, 0)], start_step=3)
    problems = validate_fleet(WORLD, {"p": parked, "q": later}, {"q": Cell(2, 2, 0)})
    assert any("collision" in p and "step 5" in p for p in problems)


def test_drones_planned_in_turn_against_reservations_form_a_valid_fleet() -> None:
    """plan_route honours the table; validate_fleet agrees the result is collision-free."""
    world = empty_world((6, 6, 2), safe_zones=frozenset({Cell(0, 0, 0), Cell(5, 5, 0)}))
    pairs = {"a": (Cell(0, 0, 0), Cell(5, 5, 0)), "b": (Cell(5, 5, 1), Cell(0, 0, 1)),
             "c": (Cell(0, 5, 0), Cell(5, 0, 0)), "d": (Cell(5, 0, 1), Cell(0, 5, 1))}
    held = Reservations()
    for start, _ in pairs.values():
        held.hold(start, 0)
    routes = {}
    for name, (start, goal) in pairs.items():
        held.cells[0].discard(start)
        result = plan_route(world, RouteQuery(start, goal), held)
        assert result.route is not None, (name, result.infeasible)
        routes[name] = result.route
        held.hold_path((s.step, s.cell) for s in result.route.steps)
    assert validate_fleet(world, routes, {n: g for n, (_, g) in pairs.items()}) == []
