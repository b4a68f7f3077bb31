"""Proof of optimality: plan_route against the exhaustive reference Dijkstra on 500 seeded random worlds."""

from __future__ import annotations

import pytest

from planner.search.astar import plan_route
from planner.search.validate import validate_route
from planner.world.route import RouteQuery
from tests.planner.reference import reference_cost
from tests.planner.worlds import random_case

WORLDS = 500
BATCH = 50


@pytest.mark.parametrize("first", range(0, WORLDS, BATCH))
def test_matches_exhaustive_reference(first: int) -> None:
    """Same optimal cost, same feasibility verdict, and every route valid, on each world of the batch."""
    for seed in range(first, first + BATCH):
        case = random_case(seed)
        objective = "fuel" if seed % 2 == 0 else "steps"
        query = RouteQuery(case.start, case.goal, case.start_step, None, case.horizon, objective)  # type: ignore[arg-type]
        result = plan_route(case.world, query)
        expected = reference_cost(case.world, case.start, case.goal, case.start_step, case.world.fuel.capacity,
                                  case.start_step + case.horizon, objective)
        if expected is None:
            assert result.route is None, f"seed {seed}: planner found a route the reference says is impossible"
            assert result.infeasible is not None
            continue
        assert result.route is not None, f"seed {seed}: planner says {result.infeasible}, reference {expected}"
        burned, steps = round(result.route.fuel_burned, 6), result.route.length
        got = (burned, steps) if objective == "fuel" else (steps, burned)
        assert got == expected, f"seed {seed} ({objective}): planner {got}, reference {expected}"
        problems = validate_route(case.world, result.route, start=case.start, goal=case.goal,
                                  start_step=case.start_step, horizon_step=case.start_step + case.horizon)
        assert problems == [], f"seed {seed}: {problems}"


def test_the_worlds_exercise_refuelling_and_every_verdict() -> None:
    """The random worlds are not trivial: some routes refuel, some queries fail for each kind of reason."""
    refuelled = 0
    reasons: set[str] = set()
    for seed in range(0, 120):
        case = random_case(seed)
        result = plan_route(case.world, RouteQuery(case.start, case.goal, case.start_step, None, case.horizon))
        if result.route is not None:
            refuelled += result.route.refuels > 0
        else:
            assert result.infeasible is not None
            reasons.add(result.infeasible.reason)
    assert refuelled >= 5
    assert {"unreachable", "not-enough-fuel", "beyond-horizon"} <= reasons
