"""Hand-built cases for plan_route: wind, waits, refuelling, closures, reservations, horizon, bad input."""

from __future__ import annotations

import pytest

from planner.search.astar import plan_route
from planner.search.reservations import Reservations
from planner.search.validate import validate_route
from planner.world.grid import Closure, FuelParams, empty_world
from planner.world.route import RouteQuery
from planner.world.types import WAIT, Cell
from planner.world.wind import WindEpoch, WindSchedule, uniform_field


def _valid(world, query, result, reservations=None) -> None:  # type: ignore[no-untyped-def]
    assert result.route is not None, result.infeasible
    assert validate_route(world, result.route, start=query.start, goal=query.goal, start_step=query.start_step,
                          start_fuel=query.fuel, reservations=reservations,
                          horizon_step=query.start_step + query.horizon) == []


def test_calm_straight_line_costs_one_per_cell() -> None:
    world = empty_world((6, 3, 2))
    query = RouteQuery(Cell(0, 1, 0), Cell(5, 1, 0))
    result = plan_route(world, query)
    _valid(world, query, result)
    assert result.route is not None
    assert result.route.fuel_burned == 5.0 and result.route.length == 5
    assert result.route.steps[0].action is None and result.route.steps[0].fuel == 20.0


def test_tailwind_moves_two_cells_for_half_fuel() -> None:
    size = (9, 1, 1)
    world = empty_world(size, wind=WindSchedule(size, (WindEpoch(0, uniform_field(size, (1, 0, 0))),)))
    query = RouteQuery(Cell(0, 0, 0), Cell(8, 0, 0))
    result = plan_route(world, query)
    _valid(world, query, result)
    assert result.route is not None
    assert result.route.length == 4 and result.route.fuel_burned == 2.0
    assert all(s.wind == (1, 0, 0) for s in result.route.steps[1:])


def test_start_equals_goal_is_an_empty_route() -> None:
    world = empty_world((2, 2, 2))
    result = plan_route(world, RouteQuery(Cell(1, 1, 1), Cell(1, 1, 1)))
    assert result.route is not None and result.route.length == 0


def test_refuels_at_a_station_when_the_tank_is_too_small() -> None:
    world = empty_world((9, 1, 1), stations=frozenset({Cell(4, 0, 0)}), fuel=FuelParams(5.0, 10.0))
    query = RouteQuery(Cell(0, 0, 0), Cell(8, 0, 0))
    result = plan_route(world, query)
    _valid(world, query, result)
    assert result.route is not None
    assert result.route.refuels == 1 and result.route.fuel_burned == 8.0
    assert result.route.steps[4].fuel == 5.0  # arrived with 1, refuelled to the capacity


def test_waits_on_a_station_to_fill_up_when_one_arrival_is_not_enough() -> None:
    world = empty_world((9, 1, 1), stations=frozenset({Cell(3, 0, 0)}), fuel=FuelParams(5.0, 1.0))
    query = RouteQuery(Cell(0, 0, 0), Cell(8, 0, 0))
    result = plan_route(world, query)
    _valid(world, query, result)
    assert result.route is not None
    waits = [s for s in result.route.steps if s.action == WAIT]
    assert len(waits) == 2  # 2 left after 3 moves, +1 on arrival, +1 per wait: 5 needed for 5 more cells
    assert result.route.fuel_burned == 8.0


def test_not_enough_fuel_without_stations() -> None:
    world = empty_world((9, 1, 1), fuel=FuelParams(5.0, 10.0))
    result = plan_route(world, RouteQuery(Cell(0, 0, 0), Cell(8, 0, 0)))
    assert result.infeasible is not None and result.infeasible.reason == "not-enough-fuel"


def test_unreachable_behind_a_wall() -> None:
    world = empty_world((5, 1, 1))
    world.blocked[2, 0, 0] = True
    result = plan_route(world, RouteQuery(Cell(0, 0, 0), Cell(4, 0, 0)))
    assert result.infeasible is not None and result.infeasible.reason == "unreachable"


def test_beyond_horizon() -> None:
    world = empty_world((9, 1, 1))
    result = plan_route(world, RouteQuery(Cell(0, 0, 0), Cell(8, 0, 0), horizon=7))
    assert result.infeasible is not None and result.infeasible.reason == "beyond-horizon"
    assert plan_route(world, RouteQuery(Cell(0, 0, 0), Cell(8, 0, 0), horizon=8)).ok


def test_waits_on_a_safe_zone_for_a_storm_to_pass() -> None:
    # A corridor x = 0..4; the storm closes x = 2 for steps 1..5; a safe zone at x = 1.
    world = empty_world((5, 1, 1), safe_zones=frozenset({Cell(1, 0, 0)}),
                        closures=(Closure(1, 6, frozenset({Cell(2, 0, 0)})),))
    query = RouteQuery(Cell(0, 0, 0), Cell(4, 0, 0))
    result = plan_route(world, query)
    _valid(world, query, result)
    assert result.route is not None
    assert result.route.fuel_burned == 4.0
    assert result.route.steps[-1].step == 8  # reach x=2 at step 6 at the earliest
    assert sum(1 for s in result.route.steps if s.action == WAIT) == 4


def test_fuel_objective_waits_for_a_tailwind_and_steps_objective_does_not() -> None:
    # Calm until step 5, then a tailwind; the drone starts on a safe zone where waiting costs nothing.
    size = (6, 1, 1)
    wind = WindSchedule(size, (WindEpoch(5, uniform_field(size, (1, 0, 0))),))
    world = empty_world(size, wind=wind, safe_zones=frozenset({Cell(0, 0, 0)}))
    start, goal = Cell(0, 0, 0), Cell(5, 0, 0)
    by_fuel = plan_route(world, RouteQuery(start, goal, objective="fuel"))
    by_steps = plan_route(world, RouteQuery(start, goal, objective="steps"))
    assert by_fuel.route is not None and by_steps.route is not None
    assert (by_fuel.route.fuel_burned, by_fuel.route.length) == (1.5, 8)
    assert (by_steps.route.length, by_steps.route.fuel_burned) == (5, 5.0)


def test_reservations_block_and_are_reported_as_traffic() -> None:
    world = empty_world((5, 1, 1))
    held = Reservations()
    for step in range(0, 50):
        held.hold(Cell(2, 0, 0), step)
    result = plan_route(world, RouteQuery(Cell(0, 0, 0), Cell(4, 0, 0)), held)
    assert result.infeasible is not None and result.infeasible.reason == "blocked-by-traffic"


def test_reservations_make_the_drone_wait_or_detour() -> None:
    world = empty_world((5, 2, 1), safe_zones=frozenset({Cell(0, 0, 0)}))
    held = Reservations()
    held.hold_path([(s, Cell(s, 0, 0)) for s in range(5)])
    held.hold_path([(s, Cell(4 - s, 1, 0)) for s in range(5)])
    query = RouteQuery(Cell(0, 0, 0), Cell(4, 0, 0), start_step=1)
    result = plan_route(world, query, held)
    _valid(world, query, result, held)


def test_swap_is_refused() -> None:
    world = empty_world((2, 1, 1))
    held = Reservations()
    held.hold_path([(0, Cell(1, 0, 0)), (1, Cell(0, 0, 0))])
    result = plan_route(world, RouteQuery(Cell(0, 0, 0), Cell(1, 0, 0)), held)
    assert result.infeasible is not None and result.infeasible.reason == "blocked-by-traffic"


def test_forever_held_goal_is_blocked() -> None:
    world = empty_world((3, 1, 1))
    held = Reservations()
    held.hold_forever(Cell(2, 0, 0), 0)
    result = plan_route(world, RouteQuery(Cell(0, 0, 0), Cell(2, 0, 0)), held)
    assert result.infeasible is not None and result.infeasible.reason == "blocked-by-traffic"


def test_partial_start_fuel_is_used() -> None:
    world = empty_world((6, 1, 1))
    assert plan_route(world, RouteQuery(Cell(0, 0, 0), Cell(5, 0, 0), fuel=5.0)).ok
    result = plan_route(world, RouteQuery(Cell(0, 0, 0), Cell(5, 0, 0), fuel=4.5))
    assert result.infeasible is not None and result.infeasible.reason == "not-enough-fuel"


@pytest.mark.parametrize("query", [
    RouteQuery(Cell(0, 0, 0), Cell(9, 0, 0)),
    RouteQuery(Cell(-1, 0, 0), Cell(1, 0, 0)),
    RouteQuery(Cell(0, 0, 0), Cell(1, 0, 0), horizon=-1),
    RouteQuery(Cell(0, 0, 0), Cell(1, 0, 0), objective="time"),  # type: ignore[arg-type]
    RouteQuery(Cell(0, 0, 0), Cell(1, 0, 0), fuel=-1.0),
])
def test_bad_queries_raise_value_error(query: RouteQuery) -> None:
    with pytest.raises(ValueError):
        plan_route(empty_world((2, 1, 1)), query)


# --- the goal-table heuristic, forced on for small worlds --------------------------------------------------

import numpy as np  # noqa: E402

import planner.search.heuristic as heuristic  # noqa: E402
from tests.planner.reference import reaches, reference_cost  # noqa: E402
from tests.planner.worlds import random_case  # noqa: E402


@pytest.mark.parametrize("first", range(0, 240, 60))
def test_goal_tables_keep_the_optimum(first: int, monkeypatch: pytest.MonkeyPatch) -> None:
    """With goal tables (and the fuel-aware station bound) on every world: the reference's optimum, verdict
    and a valid route, for both objectives, some queries against another drone's reservations."""
    monkeypatch.setattr(heuristic, "TABLE_MIN_CELLS", 0)
    tabled = 0
    for seed in range(first, first + 60):
        case = random_case(seed)
        tabled += heuristic.use_goal_table(case.world, case.start_step)
        objective = "fuel" if seed % 2 == 0 else "steps"
        held = None
        if seed % 3 == 0:
            rng = np.random.default_rng(seed)
            free = [c for c in case.world.cells() if not case.world.blocked[c]]
            held = Reservations()
            held.hold_path([(case.start_step + k, free[int(i)]) for k, i in enumerate(rng.integers(len(free), size=6))])
        query = RouteQuery(case.start, case.goal, case.start_step, None, case.horizon, objective)  # type: ignore[arg-type]
        result = plan_route(case.world, query, held)
        expected = reference_cost(case.world, case.start, case.goal, case.start_step, case.world.fuel.capacity,
                                  case.start_step + case.horizon, objective, held)
        if expected is None:
            assert result.route is None and result.infeasible is not None, f"seed {seed}"
            continue
        assert result.route is not None, f"seed {seed}: planner says {result.infeasible}, reference {expected}"
        burned, steps = round(result.route.fuel_burned, 6), result.route.length
        got = (burned, steps) if objective == "fuel" else (steps, burned)
        assert got == expected, f"seed {seed} ({objective}): planner {got}, reference {expected}"
        _valid(case.world, query, result, held)
    assert tabled >= 50  # nearly every random world has wind ahead, so the tables were really in use


@pytest.mark.parametrize("first", range(0, 120, 40))
def test_early_reachability_check_gives_the_same_verdicts(first: int, monkeypatch: pytest.MonkeyPatch) -> None:
    """reachable() agrees with the reference ignoring fuel and time; checked from the first expansion on, the
    verdicts and optima are unchanged."""
    import planner.search.astar as astar

    monkeypatch.setattr(astar, "CHECK_REACH_AFTER", 1)
    unreachable = 0
    for seed in range(first, first + 40):
        case = random_case(seed)
        relaxed = reaches(case.world, case.start, case.start_step, case.goal)
        assert astar.reachable(case.world, case.start, case.start_step, case.goal) == relaxed, seed
        unreachable += not relaxed
        query = RouteQuery(case.start, case.goal, case.start_step, None, case.horizon)
        result = plan_route(case.world, query)
        expected = reference_cost(case.world, case.start, case.goal, case.start_step, case.world.fuel.capacity,
                                  case.start_step + case.horizon)
        assert (result.route is None) == (expected is None), seed
        if not relaxed:
            assert result.infeasible is not None and result.infeasible.reason == "unreachable", seed
        elif expected is not None:
            assert result.route is not None and (round(result.route.fuel_burned, 6), result.route.length) == expected
    assert unreachable >= 1
