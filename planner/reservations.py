"""A space-time reservation table: the cells and swaps other drones (and traffic) hold, step by step."""

from __future__ import annotations

from collections import defaultdict
from collections.abc import Iterable
from dataclasses import dataclass, field

from planner.types import Cell


@dataclass
class Reservations:
    """Cells held per step, swaps held per step pair, and cells held forever from a step on (parked drones).

    A search that honours this table must not occupy a held cell at a held step, must not move a -> b between
    steps t and t+1 when (t, b, a) is held (a swap), and must not occupy a cell held forever at or after the
    step it is held from. Mutable: the fleet planner adds each placed drone's route.
    """

    cells: dict[int, set[Cell]] = field(default_factory=lambda: defaultdict(set))
    swaps: set[tuple[int, Cell, Cell]] = field(default_factory=set)
    """(t, a, b): some drone moves from a (at t) to b (at t+1)."""
    forever: dict[Cell, int] = field(default_factory=dict)
    """cell -> first step from which it is held for good."""

    def is_free(self, cell: Cell, step: int) -> bool:
        held_from = self.forever.get(cell)
        if held_from is not None and step >= held_from:
            return False
        held = self.cells.get(step)
        return held is None or cell not in held

    def move_allowed(self, step: int, origin: Cell, landing: Cell) -> bool:
        """May a drone at ``origin`` at ``step`` be at ``landing`` at ``step + 1``?"""
        return self.is_free(landing, step + 1) and (step, landing, origin) not in self.swaps

    def hold(self, cell: Cell, step: int) -> None:
        self.cells[step].add(cell)

    def hold_path(self, cells_by_step: Iterable[tuple[int, Cell]], radius: int = 0) -> None:
        """Hold a timed path's cells (and, with ``radius`` 1, their Chebyshev neighbours) and its swaps."""
        previous: tuple[int, Cell] | None = None
        for step, cell in cells_by_step:
            for held in neighbourhood(cell, radius):
                self.cells[step].add(held)
            if previous is not None and previous[0] == step - 1 and previous[1] != cell:
                self.swaps.add((step - 1, previous[1], cell))
            previous = (step, cell)

    def hold_forever(self, cell: Cell, from_step: int, radius: int = 0) -> None:
        for held in neighbourhood(cell, radius):
            self.forever[held] = min(from_step, self.forever.get(held, from_step))

    @property
    def last_step(self) -> int:
        """After this step the table no longer changes (only ``forever`` holds, which are static)."""
        steps = [s for s, held in self.cells.items() if held]
        last = max(steps) if steps else 0
        if self.swaps:
            last = max(last, max(t for t, _, _ in self.swaps) + 1)
        if self.forever:
            last = max(last, max(self.forever.values()))
        return last

    def copy(self) -> Reservations:
        cells: dict[int, set[Cell]] = defaultdict(set)
        for step, held in self.cells.items():
            cells[step] = set(held)
        return Reservations(cells, set(self.swaps), dict(self.forever))


def neighbourhood(cell: Cell, radius: int) -> list[Cell]:
    """``cell`` and, for radius 1, its 26 Chebyshev neighbours (unclipped: off-grid cells are harmless)."""
    if radius <= 0:
        return [cell]
    x, y, z = cell
    return [Cell(x + dx, y + dy, z + dz) for dx in range(-radius, radius + 1)
            for dy in range(-radius, radius + 1) for dz in range(-radius, radius + 1)]
