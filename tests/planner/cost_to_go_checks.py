"""What the search kernel reads from a cost-to-go table, and the consistency check both table builders must pass."""

from __future__ import annotations

import math
from dataclasses import replace

import planner.search.cost_to_go as ctg
from planner.search.heuristic import world_bounds
from planner.world.cost import transition
from planner.world.grid import World
from planner.world.types import MOVES, WAIT, Cell
from tests.planner.reference import reaches


def effective(world: World, table: ctg.CostToGo, goal: Cell, objective: str, cell: Cell, step: int) -> float:
    """What the search kernel uses at (cell, step): max(closed-form bound, table inside its box and rows)."""
    folded = min(step, world.last_change_step)
    bounds = world_bounds(world, folded)
    delta = (cell[0] - goal[0], cell[1] - goal[1], cell[2] - goal[2])
    value = bounds.fuel_to_go(*delta) if objective == "fuel" else bounds.steps_to_go(*delta)
    x0, y0, z0, bx, by, bz = table.box
    row = folded - table.lo
    inside = 0 <= cell[0] - x0 < bx and 0 <= cell[1] - y0 < by and 0 <= cell[2] - z0 < bz
    if 0 <= row < table.values.shape[0] and inside:
        value = max(value, float(table.values[row, ((cell[0] - x0) * by + cell[1] - y0) * bz + cell[2] - z0]))
    return value


def check_consistent(world: World, table: ctg.CostToGo, goal: Cell, objective: str, label: object,
                     tolerance: float = 0.0) -> int:
    """Assert h(c, t) <= cost + h(c', t + 1) (+ ``tolerance``) on every free cell, action and step from the table's
    first step to past the last change, h(goal) = 0, inf only where no route exists (such a state is pruned, never
    on a route); returns the transitions checked."""
    checked = 0
    free = [c for c in world.cells() if not world.blocked[c] and c != goal]
    for step in range(table.lo, world.last_change_step + 3):
        assert effective(world, table, goal, objective, goal, step) == 0.0
        for cell in free:
            here = effective(world, table, goal, objective, cell, step)
            if here == math.inf:
                assert not reaches(replace(world, closures=()), cell, step, goal), (label, cell, step)
                continue
            for action in (*MOVES, WAIT):
                result = transition(world, cell, math.inf, step, action)
                if isinstance(result, str):
                    continue
                cost = result.outcome.burn if objective == "fuel" else 1.0
                after = effective(world, table, goal, objective, result.cell, step + 1)
                assert here <= cost + after + tolerance, (label, cell, step, action, here, cost, after)
                checked += 1
    return checked
