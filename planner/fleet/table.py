"""The fleet's reservation table: who holds which cells, swaps and pads, with holds released per owner."""

from __future__ import annotations

from collections.abc import Iterable, Iterator, Sequence
from contextlib import contextmanager

from planner.missionfile.model import Traffic
from planner.search.reservations import Reservations, neighbourhood
from planner.world.grid import World
from planner.world.route import Route
from planner.world.types import Cell

TRAFFIC_BUFFER = 1
"""Chebyshev radius blocked around each predicted traffic cell (DESIGN section 3: a one-cell buffer)."""

TRAFFIC_PREFIX = "traffic:"
"""Owner names of traffic holds (drone ids may not start with it)."""


class FleetTable(Reservations):
    """Reservations with per-owner bookkeeping: ``add_route``/``add_traffic`` hold, ``remove`` releases.

    It is a plain :class:`Reservations` to the search (same ``cells``, ``swaps`` and ``forever`` fields), so
    ``plan_route`` honours it unchanged. Counts per held entry let two owners hold the same cell (radius-1
    neighbourhoods overlap) and either of them release it without freeing the other's hold.
    """

    def __init__(self, radius: int = 0) -> None:
        super().__init__()
        self.radius = radius
        """Chebyshev radius held around every drone cell: the world's separation (0 or 1)."""
        self._cell_count: dict[tuple[int, Cell], int] = {}
        self._swap_count: dict[tuple[int, Cell, Cell], int] = {}
        self._forever_by: dict[Cell, dict[str, int]] = {}
        self._owned: dict[str, tuple[list[tuple[int, Cell]], list[tuple[int, Cell, Cell]], list[Cell]]] = {}

    # --- holding ---------------------------------------------------------------------------------------

    def _hold_cells(
        self,
        owner: str,
        held: list[tuple[int, Cell]],
        swaps: list[tuple[int, Cell, Cell]],
        forever: list[tuple[Cell, int]],
    ) -> None:
        if owner in self._owned:
            raise ValueError(f"{owner!r} already holds reservations; remove them first")
        cells, counts = self.cells, self._cell_count
        for key in held:
            n = counts.get(key, 0)
            counts[key] = n + 1
            if n == 0:
                cells[key[0]].add(key[1])
        for swap in swaps:
            n = self._swap_count.get(swap, 0)
            self._swap_count[swap] = n + 1
            if n == 0:
                self.swaps.add(swap)
        for cell, from_step in forever:
            self._forever_by.setdefault(cell, {})[owner] = from_step
            self.forever[cell] = min(self._forever_by[cell].values())
        self._owned[owner] = (held, swaps, [cell for cell, _ in forever])

    def add_route(
        self, owner: str, route: Route, *, from_step: int | None = None, parked: bool = False
    ) -> None:
        """Hold ``route`` (from ``from_step`` on) for ``owner``; a parked route also holds its end forever.

        Args:
            owner: the drone id (one holding per owner).
            route: its route.
            from_step: hold only entries at or after this step (None: all).
            parked: the drone stays in its last cell for good (it does not land there).
        """
        entries = [(s.step, s.cell) for s in route.steps if from_step is None or s.step >= from_step]
        held = [(step, near) for step, cell in entries for near in neighbourhood(cell, self.radius)]
        swaps = [(a[0], a[1], b[1]) for a, b in zip(entries, entries[1:], strict=False) if a[1] != b[1]]
        forever: list[tuple[Cell, int]] = []
        if parked:
            end = route.end
            forever = [(near, end.step) for near in neighbourhood(end.cell, self.radius)]
        self._hold_cells(owner, held, swaps, forever)

    def add_traffic(self, owner: str, traffic: Traffic, world: World, last_step: int) -> None:
        """Hold the predicted track of ``traffic`` with its buffer, up to ``last_step`` or until it leaves."""
        held: list[tuple[int, Cell]] = []
        for step in range(traffic.from_step, min(traffic.to_step, last_step + 1)):
            cell = traffic.cell_at(step)
            if cell is None or not world.in_bounds(cell):
                break
            held.extend((step, near) for near in neighbourhood(cell, TRAFFIC_BUFFER))
        self._hold_cells(owner, held, [], [])

    def add_forever(self, owner: str, cell: Cell, from_step: int) -> None:
        """Hold ``cell`` (with the separation radius) for ``owner`` from ``from_step`` on, for good.

        Revised prioritized planning holds the start of every drone not placed yet this way, so nobody flies
        through a drone still waiting to leave (planner.fleet.priorities.place).
        """
        self._hold_cells(owner, [], [], [(near, from_step) for near in neighbourhood(cell, self.radius)])

    def remove(self, owner: str) -> None:
        """Release everything ``owner`` holds (nothing if it holds nothing)."""
        found = self._owned.pop(owner, None)
        if found is None:
            return
        held, swaps, forever = found
        counts = self._cell_count
        for key in held:
            n = counts[key] - 1
            if n:
                counts[key] = n
            else:
                del counts[key]
                self.cells[key[0]].discard(key[1])
        for swap in swaps:
            n = self._swap_count[swap] - 1
            if n:
                self._swap_count[swap] = n
            else:
                del self._swap_count[swap]
                self.swaps.discard(swap)
        for cell in forever:
            holders = self._forever_by[cell]
            del holders[owner]
            if holders:
                self.forever[cell] = min(holders.values())
            else:
                del self._forever_by[cell]
                del self.forever[cell]

    @contextmanager
    def excused(self, cell: Cell, step: int) -> Iterator[None]:
        """Treat ``cell`` as free at ``step`` alone for a while (a drone already there cannot undo that).

        Replanning starts from a drone's present; when a change (traffic, a deviation) puts that present
        inside someone's hold, the search must still start there and leave, not give up at the start.
        """
        held = self.cells.get(step)
        removed = held is not None and cell in held
        if removed:
            held.discard(cell)  # type: ignore[union-attr]
        forever = self.forever.get(cell)
        if forever is not None and forever <= step:
            self.forever[cell] = step + 1
        try:
            yield
        finally:
            # Restore from the counts: the holder may have released the cell meanwhile.
            if self._cell_count.get((step, cell), 0) > 0:
                self.cells[step].add(cell)
            holders = self._forever_by.get(cell)
            if holders:
                self.forever[cell] = min(holders.values())
            elif cell in self.forever and forever is not None and forever <= step:
                del self.forever[cell]

    def owners(self) -> Iterable[str]:
        """Everyone holding something (drones and traffic tracks)."""
        return self._owned.keys()

    def holds(self, owner: str) -> bool:
        """Whether ``owner`` holds anything."""
        return owner in self._owned

    # --- checking --------------------------------------------------------------------------------------

    def first_conflict(
        self, route: Route, *, from_step: int | None = None, parked: bool = False
    ) -> int | None:
        """The first step at which ``route`` breaks the table, or None when it fits.

        Others are held with the separation radius, so a point check of the route's own cells enforces the
        separation in both directions. A parked route must also find its last cell free for good: nobody
        passes there later and nobody else parks there.

        Args:
            route: the candidate route (not held by this table).
            from_step: check only entries at or after this step (the part that is still to be flown).
            parked: the route's end is held forever.
        """
        steps = route.steps
        previous = None
        for entry in steps:
            if from_step is not None and entry.step < from_step:
                continue
            if not self.is_free(entry.cell, entry.step):
                return entry.step
            if previous is not None and (previous.step, entry.cell, previous.cell) in self.swaps:
                return entry.step
            previous = entry
        if parked:
            end = steps[-1]
            if end.cell in self.forever:
                return max(end.step, self.forever[end.cell])
            for step, held in self.cells.items():
                if step > end.step and end.cell in held:
                    return step
        return None

    def traffic_only(self) -> Reservations:
        """A plain table of the traffic holds alone (what the validator checks routes against)."""
        table = Reservations()
        for owner, (held, _, _) in self._owned.items():
            if owner.startswith(TRAFFIC_PREFIX):
                for step, cell in held:
                    table.hold(cell, step)
        return table


def traffic_owner(traffic: Traffic) -> str:
    """The owner name of a traffic track's holds (one per ident, transponder and start step)."""
    return f"{TRAFFIC_PREFIX}{traffic.ident}:{traffic.icao}:{traffic.from_step}"


def hold_traffic(table: FleetTable, world: World, traffic: Sequence[Traffic], last_step: int) -> None:
    """Hold every traffic track (duplicates, same ident and start, are held once)."""
    for item in traffic:
        owner = traffic_owner(item)
        if not table.holds(owner):  # a re-announced track is not a new aircraft
            table.add_traffic(owner, item, world, last_step)
