"""Exhaustive joint search for tiny fleets: the optimal collision-free sum of costs, or proof there is none.

Dijkstra over the joint state (step, per drone: cell, fuel, landed?) with every combination of the drones'
actions, using only planner.cost.transition for the physics and the collision rules of docs/fleet.md: a
drone occupies its cell from its start step to its arrival step inclusive, then it is gone; no two present
drones share a cell, none swap, and with separation 1 none are within Chebyshev distance 1. The cost is the
pair (sum of burns, sum of steps flown) for "fuel", (sum of steps, sum of burns) for "steps". Only usable on
tiny grids with 2-3 drones.
"""

from __future__ import annotations

from heapq import heappop, heappush
from itertools import product

from planner.cost import transition
from planner.grid import World
from planner.types import MOVES, WAIT, Action, Cell

Drone = tuple[Cell, float, bool]
"""(cell, fuel, landed)."""

_ACTIONS: tuple[Action, ...] = (*MOVES, WAIT)


def _options(world: World, drone: Drone, goal: Cell, step: int) -> list[tuple[Drone, float]]:
    cell, fuel, landed = drone
    if landed:
        return [(drone, 0.0)]
    found = []
    for action in _ACTIONS:
        moved = transition(world, cell, fuel, step, action)
        if isinstance(moved, str):
            continue
        found.append(((moved.cell, moved.fuel, moved.cell == goal), moved.outcome.burn))
    return found


def _clash(world: World, before: tuple[Drone, ...], after: tuple[Drone, ...]) -> bool:
    present = [(i, d[0]) for i, d in enumerate(after) if not before[i][2]]
    for a in range(len(present)):
        ia, ca = present[a]
        for b in range(a + 1, len(present)):
            ib, cb = present[b]
            gap = max(abs(ca[0] - cb[0]), abs(ca[1] - cb[1]), abs(ca[2] - cb[2]))
            if gap <= world.separation:
                return True
            if before[ia][0] == cb and before[ib][0] == ca:
                return True
    return False


def joint_optimum(world: World, starts: list[Cell], goals: list[Cell], horizon: int,
                  objective: str = "fuel", max_states: int = 400_000) -> tuple[float, float] | None:
    """The least joint cost for all drones (start step 0, full tanks) to reach their goals by ``horizon``.

    Args:
        world: the world.
        starts: start cells (distinct).
        goals: goal cells, same order.
        horizon: every drone must have landed by this step.
        objective: "fuel" or "steps" (the pair order, as for a single route).
        max_states: a guard: raise RuntimeError rather than run for minutes.

    Returns:
        The optimal (primary, secondary) sum, or None when no joint solution exists.
    """
    first = tuple((s, world.fuel.capacity, s == g) for s, g in zip(starts, goals, strict=True))
    if _clash(world, tuple((c, f, False) for c, f, _ in first), first):
        return None
    heap: list[tuple[tuple[float, float], int, int, tuple[Drone, ...]]] = [((0.0, 0.0), 0, 0, first)]
    seen: set[tuple[int, tuple[Drone, ...]]] = set()
    counter = 1
    while heap:
        cost, step, _, state = heappop(heap)
        if (step, state) in seen:
            continue
        seen.add((step, state))
        if len(seen) > max_states:
            raise RuntimeError("joint search too large for a test")
        if all(d[2] for d in state):
            return cost
        if step >= horizon:
            continue
        flying = sum(1 for d in state if not d[2])
        choices = [_options(world, d, g, step) for d, g in zip(state, goals, strict=True)]
        for combo in product(*choices):
            after = tuple(d for d, _ in combo)
            if _clash(world, state, after):
                continue
            burned = sum(b for _, b in combo)
            if objective == "fuel":
                new = (round(cost[0] + burned, 6), cost[1] + flying)
            else:
                new = (cost[0] + flying, round(cost[1] + burned, 6))
            if (step + 1, after) not in seen:
                heappush(heap, (new, step + 1, counter, after))
                counter += 1
    return None
