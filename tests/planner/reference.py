"""A deliberately simple exhaustive reference: plain Dijkstra over the full (cell, fuel, step) space.

No heuristic, no dominance, no step folding: an exact visited set over (cell, fuel, step) and a step bound.
It uses only planner.world.cost.transition for the physics, so it checks the search, not the physics.
"""

from __future__ import annotations

from heapq import heappop, heappush

from planner.search.reservations import Reservations
from planner.world.cost import outcome, transition
from planner.world.grid import World
from planner.world.types import MOVES, WAIT, Cell

State = tuple[Cell, float, int]


def reference_cost(world: World, start: Cell, goal: Cell, start_step: int, start_fuel: float, last_step: int,
                   objective: str = "fuel", reservations: Reservations | None = None,
                   ) -> tuple[float, int] | None:
    """Optimal (burn, steps) of a route from start to the first landing at goal by ``last_step``, or None.

    The pair is ordered as the objective orders it: (burn, steps) for "fuel", (steps, burn) for "steps".
    """
    if reservations is not None and not reservations.is_free(start, start_step):
        return None
    heap: list[tuple[tuple[float, float], int, State]] = [((0.0, 0.0), 0, (start, start_fuel, start_step))]
    seen: set[State] = set()
    counter = 1
    while heap:
        cost, _, state = heappop(heap)
        if state in seen:
            continue
        seen.add(state)
        cell, fuel, step = state
        if cell == goal:
            return (round(cost[0], 6), int(cost[1])) if objective == "fuel" else (int(cost[0]), round(cost[1], 6))
        if step >= last_step:
            continue
        for action in (*MOVES, WAIT):
            result = transition(world, cell, fuel, step, action)
            if isinstance(result, str):
                continue
            landing = result.cell
            if reservations is not None and (not reservations.is_free(landing, step + 1)
                                             or (step, landing, cell) in reservations.swaps):
                continue
            burned = result.outcome.burn
            new_cost = (cost[0] + burned, cost[1] + 1) if objective == "fuel" else (cost[0] + 1, cost[1] + burned)
            heappush(heap, (new_cost, counter, (landing, result.fuel, step + 1)))
            counter += 1
    return None


def reaches(world: World, start: Cell, start_step: int, goal: Cell) -> bool:
    """Whether any route leads from ``start`` at ``start_step`` to ``goal``, fuel ignored: a plain search over
    (cell, step folded at the world's last change) with planner.world.cost.outcome."""
    last = world.last_change_step
    seen = {(start, min(start_step, last))}
    frontier = [(start, start_step)]
    while frontier:
        cell, step = frontier.pop()
        if cell == goal:
            return True
        for action in (*MOVES, WAIT):
            result = outcome(world, cell, action, step)
            if isinstance(result, str):
                continue
            key = (result.landing, min(step + 1, last))
            if key not in seen:
                seen.add(key)
                frontier.append(key)
    return False
