"""Random small worlds for tests (also reusable by the fleet tests): seeded, so every run sees the same ones."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from planner.world.grid import Closure, FuelParams, World
from planner.world.types import Cell
from planner.world.wind import WindEpoch, WindSchedule


@dataclass(frozen=True)
class Case:
    """A world and one query in it."""

    world: World
    start: Cell
    goal: Cell
    start_step: int
    horizon: int


def random_world(seed: int, *, min_size: tuple[int, int, int] = (4, 4, 2),
                 max_size: tuple[int, int, int] = (6, 6, 4), obstacle_density: float = 0.15,
                 capacity_range: tuple[int, int] = (3, 8), epochs: int = 3, period: int = 3,
                 closures: int = 1) -> World:
    """A seeded world with obstacles, stations, safe zones, turbulence, several wind epochs and closures.

    Fuel capacity is small so that refuelling is often needed.
    """
    rng = np.random.default_rng(seed)
    size = tuple(int(rng.integers(lo, hi + 1)) for lo, hi in zip(min_size, max_size, strict=True))
    blocked = rng.random(size) < obstacle_density
    free = [Cell(*map(int, c)) for c in np.argwhere(~blocked)]
    order = rng.permutation(len(free))
    n_stations = int(rng.integers(1, 4))
    n_safe = int(rng.integers(0, 3))
    stations = frozenset(free[i] for i in order[:n_stations])
    safe = frozenset(free[i] for i in order[n_stations:n_stations + n_safe])
    alpha = np.ones(size)
    alpha[rng.random(size) < 0.15] = 1.5
    wind_epochs = []
    for index in range(int(rng.integers(1, epochs + 1))):
        field = rng.integers(-1, 2, size=(*size, 3)).astype(np.int8)
        field[rng.random(size) < 0.65] = 0  # most cells calm, so both calm and windy steps occur
        wind_epochs.append(WindEpoch(index * period + int(rng.integers(0, 2)) * (index > 0), field))
    closure_list = []
    for _ in range(int(rng.integers(0, closures + 1))):
        cells = frozenset(free[i] for i in rng.choice(len(free), size=min(4, len(free)), replace=False))
        start = int(rng.integers(0, 6))
        to = None if rng.random() < 0.3 else start + int(rng.integers(1, 6))
        closure_list.append(Closure(start, to, cells))
    capacity = float(rng.integers(capacity_range[0], capacity_range[1] + 1))
    return World(size=size, blocked=blocked, stations=stations, safe_zones=safe, alpha=alpha,  # type: ignore[arg-type]
                 closures=tuple(closure_list), wind=WindSchedule(size, tuple(wind_epochs)),  # type: ignore[arg-type]
                 fuel=FuelParams(capacity, float(rng.integers(1, 5))))


def random_case(seed: int, **kwargs: object) -> Case:
    """A random world plus a start and goal in free cells, a start step and a horizon.

    The start is open at the start step (no drone takes off into a storm; the validator refuses it).
    """
    world = random_world(seed, **kwargs)  # type: ignore[arg-type]
    rng = np.random.default_rng(seed + 1_000_003)
    free = [Cell(*map(int, c)) for c in np.argwhere(~world.blocked)]
    start = free[int(rng.integers(len(free)))]
    goal = free[int(rng.integers(len(free)))]
    nx, ny, nz = world.size
    start_step, horizon = int(rng.integers(0, 3)), int(rng.integers(3, nx + ny + nz))
    if world.is_closed(start, start_step):
        # Drawn last, so every case whose start was open stays the case it was.
        open_cells = [c for c in free if not world.is_closed(c, start_step)]
        start = open_cells[int(rng.integers(len(open_cells)))]
    return Case(world, start, goal, start_step, horizon)
