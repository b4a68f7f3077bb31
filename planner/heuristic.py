"""Admissible, consistent cost-to-go bounds for the search, derived from the step types a world allows.

Why not the paper's Euclidean distance: with a tailwind one step moves a drone two cells for 0.5 fuel, so the
Euclidean distance overestimates the fuel to go and A* loses optimality. Instead the bounds here are *norms*
of the remaining displacement, each scaled so that no single step the world can produce (from the step
being expanded on) decreases the norm by more than that step costs.

Proof of consistency. Let T_t be the set of step types (displacement d, lower bound c of its cost) that the
world can produce at any step >= t (all 26 moves against every wind vector present in the epoch in force at
t or any later epoch, every clipped variant of the displacement, with the minimum turbulence factor of the
grid; plus the wait, d = 0, cost 0). For a seminorm N let k = min over types with N(d) > 0 of c / N(d).
Then h_t(D) = k * N(D) satisfies, for any real step from s (step t) to s' (step t+1) of displacement d and
cost C >= c:  h_t(D) <= k N(d) + k N(D - d) <= C + h_t(D - d) <= C + h_{t+1}(D - d), the first by the
triangle inequality, the second by the choice of k, the third because T_{t+1} is a subset of T_t (the
minimum only grows). h = 0 at the goal, so it is consistent and therefore admissible. A maximum of
consistent heuristics is consistent, so we take the maximum over several norms:

* ``|dz| + cheb(D)``: in calm air with alpha_min = 1 this is *exact* free-space fuel to go
  (2|dz| + max(0, max(|dx|, |dy|) - |dz|)): every vertical unit needs a 2-fuel vertical move, which can
  carry one horizontal unit along.
* ``cheb(D)``, ``max(|dx|, |dy|)`` and ``|dz|``: better when the wind makes some directions cheap.

The step bound is ``cheb(D) / m`` where m (1 or 2) is the largest Chebyshev displacement of a type in T_t;
each step costs exactly 1, so the same argument applies.

Lexicographic objectives (fuel then steps, or steps then fuel) use one bound per component: if each
component is consistent, the pair is consistent under lexicographic order.
"""

from __future__ import annotations

from dataclasses import dataclass
from itertools import product
from weakref import WeakKeyDictionary

import numpy as np

from planner.cost import burn
from planner.grid import World
from planner.types import MOVES, Move, Wind


@dataclass(frozen=True, slots=True)
class Bounds:
    """Norm weights valid from some step on (see the module docstring)."""

    zcheb: float
    """Weight of |dz| + cheb(D)."""
    cheb: float
    """Weight of cheb(D) (3D Chebyshev)."""
    cheb_xy: float
    """Weight of max(|dx|, |dy|)."""
    z: float
    """Weight of |dz|."""
    step_reach: int
    """Largest Chebyshev displacement of one step (1 in calm air, 2 with wind)."""

    def fuel_to_go(self, dx: int, dy: int, dz: int) -> float:
        """Lower bound of the fuel needed to cover displacement (dx, dy, dz); dx etc. may be signed."""
        adx, ady, adz = abs(dx), abs(dy), abs(dz)
        hxy = adx if adx > ady else ady
        c3 = hxy if hxy > adz else adz
        return max(self.zcheb * (adz + c3), self.cheb * c3, self.cheb_xy * hxy, self.z * adz)

    def steps_to_go(self, dx: int, dy: int, dz: int) -> float:
        """Lower bound of the number of steps needed to cover (dx, dy, dz)."""
        return max(abs(dx), abs(dy), abs(dz)) / self.step_reach


def _clipped_variants(wind: Wind) -> set[Wind]:
    """The wind itself and every vector with some of its components zeroed (clipping at the grid edge)."""
    options = [(0, w) if w != 0 else (0,) for w in wind]
    return {(a, b, c) for a, b, c in product(*options)}


def step_types(winds: set[Wind], alpha_min: float) -> list[tuple[tuple[int, int, int], float]]:
    """Every (displacement, cost lower bound) a move can have under the given winds.

    Args:
        winds: the wind vectors that may be in force.
        alpha_min: the smallest turbulence factor of any landing cell.

    Returns:
        Pairs (displacement, cost); the displacement includes clipped variants, the cost uses the true wind.
    """
    types: dict[tuple[int, int, int], float] = {}
    for wind in winds:
        variants = _clipped_variants(wind)
        for move in MOVES:
            cost = burn(move, wind, alpha_min)
            for shown in variants:
                disp = (move[0] + shown[0], move[1] + shown[1], move[2] + shown[2])
                if disp != (0, 0, 0) and cost < types.get(disp, float("inf")):
                    types[disp] = cost
    return list(types.items())


def bounds_for(types: list[tuple[tuple[int, int, int], float]]) -> Bounds:
    """The largest weights for which each norm stays below the cost of every step type."""
    norms = (
        lambda d: abs(d[2]) + max(abs(d[0]), abs(d[1]), abs(d[2])),
        lambda d: max(abs(d[0]), abs(d[1]), abs(d[2])),
        lambda d: max(abs(d[0]), abs(d[1])),
        lambda d: abs(d[2]),
    )
    weights = []
    for norm in norms:
        ratios = [cost / norm(disp) for disp, cost in types if norm(disp) > 0]
        # No step changes this norm: weight 0 is trivially safe (such a goal is unreachable anyway).
        weights.append(max(0.0, min(ratios)) if ratios else 0.0)
    reach = max((max(abs(c) for c in disp) for disp, _ in types), default=1)
    return Bounds(weights[0], weights[1], weights[2], weights[3], max(1, reach))


_CACHE: WeakKeyDictionary[World, dict[int, Bounds]] = WeakKeyDictionary()


def _winds_of(field: np.ndarray) -> set[Wind]:
    flat = np.unique(field.reshape(-1, 3), axis=0)
    return {(int(a), int(b), int(c)) for a, b, c in flat}


def world_bounds(world: World, step: int) -> Bounds:
    """Bounds valid for every transition taken at ``step`` or later in ``world`` (cached per world and epoch).

    Args:
        world: the world searched (its wind schedule and turbulence).
        step: the step being expanded from.

    Returns:
        The norm weights for the epoch in force at ``step`` and all later epochs.
    """
    per_world = _CACHE.get(world)
    if per_world is None:
        per_world = {}
        _CACHE[world] = per_world
    epoch = world.wind.epoch_index(step)
    found = per_world.get(epoch)
    if found is not None:
        return found
    winds: set[Wind] = set()
    if epoch < 0:
        winds.add((0, 0, 0))
    for e in world.wind.epochs[max(epoch, 0):]:
        winds |= _winds_of(e.field)
    if not winds:
        winds.add((0, 0, 0))
    alpha_min = max(0.0, float(np.min(world.alpha))) if world.alpha is not None else 1.0
    found = bounds_for(step_types(winds, alpha_min))
    per_world[epoch] = found
    return found


def calm_fuel_to_go(move_costs_alpha: float, delta: Move) -> float:
    """The exact free-space fuel to go in calm air: alpha * (2|dz| + max(0, max(|dx|, |dy|) - |dz|))."""
    dx, dy, dz = (abs(v) for v in delta)
    return move_costs_alpha * (2 * dz + max(0, max(dx, dy) - dz))
