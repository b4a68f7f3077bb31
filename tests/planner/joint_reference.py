"""Exhaustive joint search for tiny fleets: the optimal collision-free sum of costs, or proof there is none.

A* (the summed exact per-drone cost-to-go is a consistent heuristic) over the joint state (step, per drone:
cell, fuel, landed?) with every combination of the drones' actions, using only planner.world.cost for the physics
and the collision rules of docs/fleet.md: a drone occupies its cell from its start step to its arrival step
inclusive, then it is gone; no two present drones share a cell, none swap, and with separation 1 none are
within Chebyshev distance 1. The cost is the
pair (sum of burns, sum of steps flown) for "fuel", (sum of steps, sum of burns) for "steps". Only usable on
tiny grids with 2-3 drones.
"""

from __future__ import annotations

from heapq import heappop, heappush
from itertools import product

from planner.world.cost import Outcome, fuel_after, outcome
from planner.world.grid import World
from planner.world.types import MOVES, WAIT, Action, Cell

Drone = tuple[Cell, float, bool]
"""(cell, fuel, landed)."""

_ACTIONS: tuple[Action, ...] = (*MOVES, WAIT)


class _Physics:
    """planner.world.cost with the outcomes memoised per (cell, phase pair): the same physics, asked once."""

    def __init__(self, world: World) -> None:
        self.world = world
        self._rows: dict[tuple[Cell, int, int], list[Outcome]] = {}

    def moves(self, cell: Cell, fuel: float, step: int) -> list[tuple[Cell, float, float]]:
        """(landing, fuel after, burn) of every legal action from (cell, fuel) at ``step``."""
        world = self.world
        key = (cell, world.phase(step), world.phase(step + 1))
        row = self._rows.get(key)
        if row is None:
            row = [r for r in (outcome(world, cell, a, step) for a in _ACTIONS) if not isinstance(r, str)]
            self._rows[key] = row
        found = []
        for result in row:
            left = fuel_after(world, fuel, result)
            if left is not None:
                found.append((result.landing, left, result.burn))
        return found


Single = dict[tuple[Cell, float, int], tuple[float, float]]
"""One drone's live states (cell, fuel, step) -> its exact optimal cost-to-go alone (the pair)."""


def single_table(physics: _Physics, start: Cell, goal: Cell, horizon: int, objective: str) -> Single:
    """Every state the drone can reach from its start from which it can still land by ``horizon``.

    The states are time-indexed, so they form a DAG: one forward sweep finds them, one backward sweep gives
    each its optimal cost-to-go alone. Summed over the drones that is a consistent heuristic for the joint
    search (each term obeys Bellman's inequality; lexicographic order is compatible with addition), and
    dropping dead states (no way to the goal in time) loses no joint solution.
    """
    capacity = physics.world.fuel.capacity
    layers: list[dict[tuple[Cell, float], list[tuple[tuple[Cell, float], float]]]] = [{(start, capacity): []}]
    for step in range(horizon):
        nxt: dict[tuple[Cell, float], list[tuple[tuple[Cell, float], float]]] = {}
        for (cell, fuel), edges in layers[step].items():
            if cell == goal:
                continue
            for landing, left, burned in physics.moves(cell, fuel, step):
                key = (landing, left)
                edges.append((key, burned))
                nxt.setdefault(key, [])
        layers.append(nxt)
    table: Single = {}
    for step in range(horizon, -1, -1):
        for (cell, fuel), edges in layers[step].items():
            if cell == goal:
                table[(cell, fuel, step)] = (0.0, 0.0)
                continue
            best: tuple[float, float] | None = None
            for key, burned in edges:
                after = table.get((key[0], key[1], step + 1))
                if after is None:
                    continue
                pair = (burned, 1.0) if objective == "fuel" else (1.0, burned)
                total = (round(pair[0] + after[0], 6), round(pair[1] + after[1], 6))
                if best is None or total < best:
                    best = total
            if best is not None:
                table[(cell, fuel, step)] = best
    return table


def _options(
    physics: _Physics, drone: Drone, goal: Cell, step: int, alive: Single
) -> list[tuple[Drone, float]]:
    cell, fuel, landed = drone
    if landed:
        return [(drone, 0.0)]
    return [
        ((landing, left, landing == goal), burned)
        for landing, left, burned in physics.moves(cell, fuel, step)
        if (landing, left, step + 1) in alive
    ]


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


def joint_optimum(
    world: World,
    starts: list[Cell],
    goals: list[Cell],
    horizon: int,
    objective: str = "fuel",
    max_states: int = 400_000,
) -> tuple[float, float] | None:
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
    physics = _Physics(world)
    tables = [single_table(physics, s, g, horizon, objective) for s, g in zip(starts, goals, strict=True)]
    capacity = world.fuel.capacity
    if any((s, capacity, 0) not in t for s, t in zip(starts, tables, strict=True)):
        return None  # some drone cannot make it even alone

    def estimate(state: tuple[Drone, ...], step: int) -> tuple[float, float]:
        parts = [(0.0, 0.0) if d[2] else t[(d[0], d[1], step)] for d, t in zip(state, tables, strict=True)]
        return (sum(p[0] for p in parts), sum(p[1] for p in parts))

    first = tuple((s, capacity, s == g) for s, g in zip(starts, goals, strict=True))
    if _clash(world, tuple((c, f, False) for c, f, _ in first), first):
        return None
    h0 = estimate(first, 0)
    heap: list[tuple[tuple[float, float], tuple[float, float], int, int, tuple[Drone, ...]]] = [
        ((round(h0[0], 6), round(h0[1], 6)), (0.0, 0.0), 0, 0, first)
    ]
    seen: set[tuple[int, tuple[Drone, ...]]] = set()
    counter = 1
    while heap:
        _, cost, step, _, state = heappop(heap)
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
        choices = [_options(physics, d, g, step, t) for d, g, t in zip(state, goals, tables, strict=True)]
        for combo in product(*choices):
            after = tuple(d for d, _ in combo)
            if (step + 1, after) in seen or _clash(world, state, after):
                continue
            burned = sum(b for _, b in combo)
            if objective == "fuel":
                new = (round(cost[0] + burned, 6), cost[1] + flying)
            else:
                new = (cost[0] + flying, round(cost[1] + burned, 6))
            h = estimate(after, step + 1)
            heappush(
                heap, ((round(new[0] + h[0], 6), round(new[1] + h[1], 6)), new, step + 1, counter, after)
            )
            counter += 1
    return None
