"""Seeded generation of obstacles at a density, spread-out pads, and a fleet with unique, reachable goals.

The fleet guarantee (docs/missions.md): every generated drone can reach its goal *in calm air*, ignoring
storms and other drones, with the mission's fuel model, refuelling at stations (and waiting there to fill
up) whenever a leg would be too long. Each leg between start, stations and goal costs at most
``(1 - fuel_margin) * capacity``, so the margin is left for headwinds. That is the guarantee a generator can
give without the search; the shipped missions are also checked with the search in the tests.
"""

from __future__ import annotations

from collections.abc import Iterable

import numpy as np

from planner.world.types import Cell

_HORIZONTAL = [(dx, dy, 0) for dx in (-1, 0, 1) for dy in (-1, 0, 1) if (dx, dy) != (0, 0)]
_VERTICAL = [(dx, dy, dz) for dx in (-1, 0, 1) for dy in (-1, 0, 1) for dz in (-1, 1)]


class GenerationError(ValueError):
    """The generator could not satisfy its constraints (too dense, too few cells, goals too far)."""


def seeded_obstacles(blocked: np.ndarray, density: float, seed: int, protected: Iterable[Cell]) -> np.ndarray:
    """Top ``blocked`` up with seeded obstacles until ``density`` of all cells are obstacles.

    Args:
        blocked: bool (X, Y, Z) array of the explicit obstacles (not modified).
        density: target obstacle fraction of the whole grid, 0 <= density < 1.
        seed: the random seed.
        protected: cells that must stay free (starts, goals, pads).

    Returns:
        A new bool array.
    """
    result = blocked.copy()
    target = int(round(density * blocked.size)) - int(blocked.sum())
    if target <= 0:
        return result
    free = ~blocked
    for cell in protected:
        free[cell] = False
    candidates = np.flatnonzero(free)
    if target > candidates.size:
        raise GenerationError(f"cannot block {target} more cells: only {candidates.size} are free")
    rng = np.random.default_rng(seed)
    chosen = rng.choice(candidates, size=target, replace=False)
    result.flat[chosen] = True
    return result


def _candidate_mask(
    blocked: np.ndarray, taken: Iterable[Cell], altitude: tuple[int, int] | None
) -> np.ndarray:
    mask = ~blocked
    for cell in taken:
        mask[cell] = False
    if altitude is not None:
        z = np.arange(blocked.shape[2])
        mask &= ((z >= altitude[0]) & (z <= altitude[1]))[None, None, :]
    return mask


def spread_cells(
    blocked: np.ndarray,
    count: int,
    seed: int,
    taken: Iterable[Cell] = (),
    altitude: tuple[int, int] | None = None,
    sample: int = 256,
) -> list[Cell]:
    """``count`` free cells spread over the grid (greedy farthest-point over a seeded sample).

    The first cell is the sampled one nearest the grid centre, so a single pad sits where most drones
    pass; each further one is the sampled cell farthest (Chebyshev) from those chosen.
    """
    mask = _candidate_mask(blocked, taken, altitude)
    candidates = np.argwhere(mask)
    if len(candidates) < count:
        raise GenerationError(f"only {len(candidates)} free cells for {count} pads")
    rng = np.random.default_rng(seed)
    picks = candidates[rng.choice(len(candidates), size=min(sample, len(candidates)), replace=False)]
    centre = (np.asarray(blocked.shape) - 1) / 2.0
    chosen = [int(np.argmin(np.abs(picks - centre).max(axis=1)))]
    nearest = np.abs(picks - picks[chosen[0]]).max(axis=1)
    while len(chosen) < count:
        index = int(np.argmax(nearest))
        chosen.append(index)
        nearest = np.minimum(nearest, np.abs(picks - picks[index]).max(axis=1))
    return [Cell(*(int(v) for v in picks[i])) for i in chosen]


def calm_costs(blocked: np.ndarray, alpha: np.ndarray, source: Cell, limit: float) -> np.ndarray:
    """The least calm-air fuel from ``source`` to every cell, np.inf where it exceeds ``limit``.

    Burn per move is ``(1 + [dz != 0]) * alpha(landing)`` as in planner.world.cost with no wind. Every move burns
    at least 1 (alpha >= 1), so ``limit`` rounds of relaxation over the 26 moves reach every cell within
    ``limit`` fuel.
    """
    nx, ny, nz = blocked.shape
    dist = np.full(blocked.shape, np.inf)
    dist[source] = 0.0
    padded = np.full((nx + 2, ny + 2, nz + 2), np.inf)
    for _ in range(int(limit) + 1):
        padded[1:-1, 1:-1, 1:-1] = dist
        best = []
        for moves in (_HORIZONTAL, _VERTICAL):
            low = np.full(blocked.shape, np.inf)
            for dx, dy, dz in moves:
                np.minimum(
                    low, padded[1 - dx : 1 - dx + nx, 1 - dy : 1 - dy + ny, 1 - dz : 1 - dz + nz], out=low
                )
            best.append(low)
        new = np.minimum(dist, np.minimum(best[0] + alpha, best[1] + 2.0 * alpha))
        new[blocked] = np.inf
        if np.array_equal(new, dist):
            break
        dist = new
    dist[dist > limit + 1e-9] = np.inf
    return dist


def generate_fleet(
    blocked: np.ndarray,
    alpha: np.ndarray,
    stations: Iterable[Cell],
    capacity: float,
    count: int,
    seed: int,
    *,
    taken: Iterable[Cell] = (),
    min_distance: int = 1,
    max_distance: int | None = None,
    altitude: tuple[int, int] | None = None,
    fuel_margin: float = 0.25,
    attempts: int = 40,
) -> list[tuple[Cell, Cell]]:
    """Seeded (start, goal) pairs, all cells distinct, each goal reachable in calm air with refuelling.

    Args:
        blocked: bool (X, Y, Z) obstacles (static ones; storms are ignored).
        alpha: float (X, Y, Z) turbulence factors.
        stations: refuelling pads.
        capacity: fuel capacity F.
        count: number of drones.
        seed: the random seed.
        taken: cells no start or goal may use (pads, explicit drones' starts and goals).
        min_distance: least Chebyshev distance between a start and its goal.
        max_distance: largest Chebyshev distance (None: no bound).
        altitude: inclusive (z_min, z_max) for starts and goals (None: any).
        fuel_margin: fraction of the tank each calm leg must leave unused (headroom for wind).
        attempts: start cells tried per drone before giving up.

    Returns:
        ``count`` pairs.

    Raises:
        GenerationError: when some drone gets no start/goal pair within ``attempts``.
    """
    leg = capacity * (1.0 - fuel_margin)
    pads = list(stations)
    used = set(taken) | set(pads)
    mask = _candidate_mask(blocked, used, altitude)
    station_reach = [calm_costs(blocked, alpha, pad, leg) <= leg for pad in pads]
    rng = np.random.default_rng(seed)
    grid = np.indices(blocked.shape).transpose(1, 2, 3, 0)
    pairs: list[tuple[Cell, Cell]] = []
    for index in range(count):
        for _ in range(attempts):
            free = np.argwhere(mask)
            if len(free) < 2:
                raise GenerationError("no free cells left for more drones")
            start = Cell(*(int(v) for v in free[rng.integers(len(free))]))
            goal_ok = _reachable_goals(blocked, alpha, start, leg, pads, station_reach) & mask
            distance = np.abs(grid - np.asarray(start)).max(axis=3)
            goal_ok &= distance >= min_distance
            if max_distance is not None:
                goal_ok &= distance <= max_distance
            goal_ok[start] = False
            goals = np.argwhere(goal_ok)
            if len(goals):
                goal = Cell(*(int(v) for v in goals[rng.integers(len(goals))]))
                pairs.append((start, goal))
                mask[start] = mask[goal] = False
                break
        else:
            raise GenerationError(
                f"found only {index} of {count} drones with a reachable goal "
                f"after {attempts} tries; lower min_distance or add stations"
            )
    return pairs


def _reachable_goals(
    blocked: np.ndarray,
    alpha: np.ndarray,
    start: Cell,
    leg: float,
    pads: list[Cell],
    station_reach: list[np.ndarray],
) -> np.ndarray:
    """Cells reachable from ``start`` by calm legs of at most ``leg`` fuel, refuelling at pads."""
    reach = calm_costs(blocked, alpha, start, leg) <= leg
    visited: set[int] = set()
    frontier = [k for k, pad in enumerate(pads) if reach[pad]]
    while frontier:
        k = frontier.pop()
        if k in visited:
            continue
        visited.add(k)
        frontier.extend(j for j, pad in enumerate(pads) if j not in visited and station_reach[k][pad])
    for k in visited:
        reach |= station_reach[k]
    return reach
