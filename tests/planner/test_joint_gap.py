"""Prioritized fleet planning against the exhaustive joint optimum on tiny fleets (2-3 drones, tiny grids)."""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np
import pytest

from planner.fleet.coordination import DroneTask, FleetPlan, plan_fleet, route_cost
from planner.search.astar import plan_route
from planner.world.grid import World
from planner.world.route import RouteQuery
from planner.world.types import Cell
from planner.world.wind import WindSchedule
from tests.planner.joint_reference import joint_optimum
from tests.planner.worlds import random_world

HORIZON = 9


@dataclass(frozen=True)
class Tiny:
    world: World
    starts: list[Cell]
    goals: list[Cell]


def tiny_case(seed: int, drones: int) -> Tiny | None:
    """A seeded tiny world (wind epochs, closures, pads, small tank) and distinct starts and goals.

    None when the world has too few free cells for the fleet.
    """
    big = (4, 3, 2) if drones == 2 else (3, 3, 1)
    world = random_world(seed, min_size=(3, 3, 1), max_size=big, capacity_range=(3, 6), obstacle_density=0.1)
    rng = np.random.default_rng(seed + 77)
    free = [Cell(*map(int, c)) for c in np.argwhere(~world.blocked)]
    if len(free) < 2 * drones:
        return None
    picks = rng.choice(len(free), size=2 * drones, replace=False)
    cells = [free[int(i)] for i in picks]
    return Tiny(world, cells[:drones], cells[drones:])


def fleet_cost(plan: FleetPlan, objective: str) -> tuple[float, float]:
    costs = [route_cost(r, objective) for r in plan.routes.values()]  # type: ignore[arg-type]
    return (round(sum(c[0] for c in costs), 6), round(sum(c[1] for c in costs), 6))


def solve(case: Tiny, objective: str = "fuel") -> FleetPlan:
    tasks = [DroneTask(f"d{i}", s, g) for i, (s, g) in enumerate(zip(case.starts, case.goals, strict=True))]
    return plan_fleet(case.world, tasks, horizon=HORIZON, objective=objective, park_blocked=False)  # type: ignore[arg-type]


def gap_figures(seeds: range, drones: int) -> dict[str, float]:
    """Solve every case both ways; return counts, the miss rate and the sum-of-costs gap."""
    solvable = missed = both = 0
    ratios: list[float] = []
    cases = 0
    for seed in seeds:
        case = tiny_case(seed, drones)
        if case is None:
            continue
        cases += 1
        plan = solve(case)
        joint = joint_optimum(case.world, case.starts, case.goals, HORIZON)
        placed = not plan.infeasible
        if joint is None:
            # Soundness: prioritized planning cannot find what does not exist (the plan was validated too).
            assert not placed, f"seed {seed}: fleet plan found although the joint search proves none exists"
            continue
        solvable += 1
        if not placed:
            missed += 1
            continue
        both += 1
        mine = fleet_cost(plan, "fuel")
        # The joint optimum is a lower bound of every collision-free plan.
        assert mine[0] > joint[0] + 1e-6 or (abs(mine[0] - joint[0]) <= 1e-6 and mine[1] >= joint[1]), (
            seed,
            mine,
            joint,
        )
        ratios.append(mine[0] / joint[0] if joint[0] > 0 else 1.0)
    return {
        "cases": cases,
        "solvable": solvable,
        "missed": missed,
        "miss_rate": missed / solvable if solvable else 0.0,
        "mean_gap": (sum(ratios) / len(ratios)) if ratios else 1.0,
        "max_gap": max(ratios, default=1.0),
        "optimal_share": sum(1 for r in ratios if r <= 1.0 + 1e-9) / len(ratios) if ratios else 1.0,
        "compared": both,
    }


@pytest.mark.parametrize(("drones", "seeds"), [(2, range(0, 200)), (3, range(1000, 1120))])
def test_prioritized_vs_joint_optimum(drones: int, seeds: range) -> None:
    figures = gap_figures(seeds, drones)
    print(f"\njoint gap, {drones} drones: {figures}")
    assert figures["solvable"] > 0
    assert figures["mean_gap"] >= 1.0 - 1e-9


def guaranteed_case(seed: int, drones: int) -> tuple[World, list[DroneTask], int] | None:
    """A case of the guaranteed class (docs/fleet.md), or None when the seed does not give one.

    The class: a static world (one wind field from step 0, no closures), separation 0, every drone
    starting on a pad at step 0 with a full tank, each drone able to reach its goal alone with every other
    start cell blocked, and a horizon of at least the sum of those routes' step counts.
    """
    base = random_world(
        seed, min_size=(4, 3, 1), max_size=(5, 4, 2), capacity_range=(4, 8), obstacle_density=0.1
    )
    first = base.wind.epochs[:1]
    world = replace(
        base, closures=(), wind=WindSchedule(base.size, tuple(replace(e, from_step=0) for e in first))
    )
    rng = np.random.default_rng(seed + 5)
    free = [Cell(*map(int, c)) for c in np.argwhere(~world.blocked)]
    order = [free[int(i)] for i in rng.permutation(len(free))]
    starts = order[:drones]
    goals = order[drones : 2 * drones]
    world = replace(world, safe_zones=world.safe_zones | frozenset(starts))
    total = 0
    for index, (start, goal) in enumerate(zip(starts, goals, strict=True)):
        blocked = world.blocked.copy()
        for other, cell in enumerate(starts):
            if other != index:
                blocked[cell] = True
        alone = plan_route(replace(world, blocked=blocked), RouteQuery(start, goal, 0, None, 60, "steps"))
        if alone.route is None:
            return None
        total += alone.route.length
    tasks = [DroneTask(f"d{i}", s, g) for i, (s, g) in enumerate(zip(starts, goals, strict=True))]
    return world, tasks, total


@pytest.mark.parametrize("drones", [3, 4])
def test_guaranteed_class_is_always_placed(drones: int) -> None:
    cases = [c for c in (guaranteed_case(seed, drones) for seed in range(60)) if c is not None]
    assert len(cases) >= 12, "the generator should give enough cases of the class"
    repaired = 0
    for world, tasks, horizon in cases:
        plan = plan_fleet(world, tasks, horizon=horizon, objective="steps", park_blocked=False)
        assert not plan.infeasible and not plan.parked, (plan.infeasible, plan.parked)
        assert set(plan.routes) == {t.id for t in tasks}
        repaired += plan.conflicts_resolved > 0
    print(f"\nguaranteed class, {drones} drones: {len(cases)} cases, {repaired} needed conflict repairs")
    assert repaired > 0, "the class should include cases where the drones really get in each other's way"
