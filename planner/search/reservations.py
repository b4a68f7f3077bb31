"""A space-time reservation table: the cells and swaps other drones (and traffic) hold, step by step."""

from __future__ import annotations

from collections import defaultdict
from collections.abc import Iterable
from dataclasses import dataclass, field
from typing import Any

from planner.world.types import Cell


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
    _flat: Any = field(default=None, init=False, repr=False, compare=False)
    """The cache behind ``flat()`` (a snapshot of the table and its array form)."""

    def is_free(self, cell: Cell, step: int) -> bool:
        held_from = self.forever.get(cell)
        if held_from is not None and step >= held_from:
            return False
        held = self.cells.get(step)
        return held is None or cell not in held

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

    def flat(self, size: tuple[int, int, int]) -> FlatReservations:
        """This table as integer hash sets over flat cell indices (what the search kernel reads), cached.

        The cache keeps a snapshot of the table and updates the sets by the difference, so a table that
        changed by one route since the last call costs that route, not the whole table. The snapshot is
        compared by value, so direct edits of ``cells``, ``swaps`` and ``forever`` (as FleetTable makes) are
        seen too. Cells outside the grid are left out (no move lands there).

        Args:
            size: the grid size (flat index ``(x * Y + y) * Z + z``).

        Returns:
            The sets and ``last_step`` as of now (the arrays are updated in place by later calls).
        """
        cache: FlatReservations | None = self._flat
        if cache is None or cache.size != size:
            cache = FlatReservations(size)
            self._flat = cache
        cache.update(self)
        return cache

    def __getstate__(self) -> dict[str, Any]:
        """Pickle without the array cache (it is rebuilt on the next ``flat()``)."""
        state = self.__dict__.copy()
        state["_flat"] = None
        return state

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


class FlatReservations:
    """A Reservations table as open-addressing sets of int64 keys (see planner.search.primitives.set_contains).

    ``held`` holds ``step * N + cell`` for each held (step, cell); ``swaps`` holds ``(t * N + a) * N + b``
    for each swap (t, a, b); ``forever[cell]`` is the step a cell is held from for good (int64 max: never).
    """

    def __init__(self, size: tuple[int, int, int]) -> None:
        import numpy as np

        from planner.search.primitives import NO_STEP

        self.size = size
        self.count = size[0] * size[1] * size[2]
        self.held = np.full(16, -1, dtype=np.int64)
        self.swaps = np.full(16, -1, dtype=np.int64)
        self.forever = np.full(self.count, NO_STEP, dtype=np.int64)
        self.last_step = 0
        self._used = (np.zeros(1, dtype=np.int64), np.zeros(1, dtype=np.int64))
        self._cells: dict[int, frozenset[Cell]] = {}
        self._swaps: frozenset[tuple[int, Cell, Cell]] = frozenset()
        self._forever: dict[Cell, int] = {}
        self._held_last = 0
        self._swap_last = 0
        self._forever_last = 0

    def _flat(self, cell: Cell) -> int:
        nx, ny, nz = self.size
        x, y, z = cell
        if 0 <= x < nx and 0 <= y < ny and 0 <= z < nz:
            return (x * ny + y) * nz + z
        return -1

    def update(self, table: Reservations) -> None:
        """Bring the sets up to date with ``table`` (by the difference from the last snapshot)."""
        import numpy as np

        from planner.search.primitives import NO_STEP, set_update

        count, flat = self.count, self._flat
        added: list[int] = []
        removed: list[int] = []
        shrunk = False
        snapshot = self._cells
        for step, held in table.cells.items():
            old = snapshot.get(step)
            if old is None:
                if held:
                    added.extend(step * count + i for i in map(flat, held) if i >= 0)
                    snapshot[step] = frozenset(held)
                    self._held_last = max(self._held_last, step)
            elif held != old:
                added.extend(step * count + i for i in map(flat, held - old) if i >= 0)
                gone = old - held
                removed.extend(step * count + i for i in map(flat, gone) if i >= 0)
                shrunk |= bool(gone)
                snapshot[step] = frozenset(held)
                if held:
                    self._held_last = max(self._held_last, step)
        stale = [s for s in snapshot if s not in table.cells]
        for step in stale:
            removed.extend(step * count + i for i in map(flat, snapshot.pop(step)) if i >= 0)
        if stale or shrunk:
            self._held_last = max((s for s, held in snapshot.items() if held), default=0)
        if added or removed:
            self.held = set_update(self.held, self._used[0], np.asarray(added, dtype=np.int64),
                                   np.asarray(removed, dtype=np.int64))
        if table.swaps != self._swaps:
            new_swaps = table.swaps - self._swaps
            gone_swaps = self._swaps - table.swaps

            def keys(swaps: Iterable[tuple[int, Cell, Cell]]) -> np.ndarray:
                out = [(t * count + a) * count + b for t, a, b in ((t, flat(a), flat(b)) for t, a, b in swaps)
                       if a >= 0 and b >= 0]
                return np.asarray(out, dtype=np.int64)

            self.swaps = set_update(self.swaps, self._used[1], keys(new_swaps), keys(gone_swaps))
            self._swaps = frozenset(table.swaps)
            if gone_swaps:
                self._swap_last = max((t + 1 for t, _, _ in self._swaps), default=0)
            elif new_swaps:
                self._swap_last = max(self._swap_last, max(t + 1 for t, _, _ in new_swaps))
        if table.forever != self._forever:
            self.forever[:] = NO_STEP
            for cell, from_step in table.forever.items():
                i = flat(cell)
                if i >= 0:
                    self.forever[i] = from_step
            self._forever = dict(table.forever)
            self._forever_last = max(self._forever.values(), default=0)
        self.last_step = max(self._held_last, self._swap_last, self._forever_last)
