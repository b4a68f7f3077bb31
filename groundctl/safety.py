"""Safety rules for a route that meets a closure before a replan has fixed it (pure: no I/O, no clock).

The flight controller (groundctl.guard) asks, every step and for every drone, whether the route on the
vehicle puts it into a closed cell (an announced storm, a reported obstacle) at a step when it is closed, and
if so where it can still hold safely before that. A cell is safe to hold in when no closure covers it from
the step of the hold for HOLD_SAFE_STEPS steps: a hold lasts until a new route is confirmed, which may take a
while, and a drone holding in a cell that closes over it crashes.
"""

from __future__ import annotations

from dataclasses import dataclass

from planner.world.grid import Closure, World
from planner.world.route import Route
from planner.world.types import WAIT, Cell

HOLD_SAFE_STEPS = 40
"""A hold cell must stay open this many steps from the start of the hold (the wait for a route)."""


@dataclass(frozen=True)
class ClosureThreat:
    """The route on the vehicle enters a closed cell at ``danger_step``.

    ``hold_step``/``hold_cell``: the last step before that (not before now) at which the route's cell stays
    open for HOLD_SAFE_STEPS, where the drone can hold until an avoiding route is confirmed; None when there
    is none (it is inside an area about to close: it must leave, or land).
    """

    danger_step: int
    danger_cell: Cell
    kind: str
    """What closes it (storm, obstacle, traffic)."""
    hold_step: int | None
    hold_cell: Cell | None

    def describe(self) -> str:
        where = f"{self.kind} at {tuple(self.danger_cell)} from step {self.danger_step}"
        if self.hold_cell is None:
            return f"inside an area about to close ({where})"
        return f"its route enters a {where}"


def live_closures(world: World, step: int) -> list[Closure]:
    """The closures active at ``step`` or later (the only ones a route flown from ``step`` can meet)."""
    return [c for c in world.closures if c.to_step is None or c.to_step > step]


def _closure_at(closures: list[Closure], cell: Cell, step: int) -> Closure | None:
    for closure in closures:
        if closure.active(step) and cell in closure.cells:
            return closure
    return None


def hold_safe(closures: list[Closure], cell: Cell, step: int, horizon_steps: int = HOLD_SAFE_STEPS) -> bool:
    """Whether ``cell`` stays open from ``step`` through ``step + horizon_steps`` (a safe place to hold)."""
    last = step + horizon_steps
    for closure in closures:
        if cell in closure.cells and closure.from_step <= last and (closure.to_step is None
                                                                    or closure.to_step > step):
            return False
    return True


def closure_threat(world: World, route: Route, now_step: int, horizon_steps: int = HOLD_SAFE_STEPS,
                   window_steps: int = 0) -> ClosureThreat | None:
    """The first closure the drone meets flying ``route`` from ``now_step`` on, and where to hold before it.

    A step is dangerous when the route's cell at that step is closed then (it would be inside while it is
    closed: the cell closes over it or it flies in), or when the move into it steers into a cell closed then
    (an autopilot that does not know the closure flies into it; the emulator's refuses and holds off-plan).

    Args:
        world: the world as the ground station knows it (every closure learnt, applied or not).
        route: the route on the vehicle.
        now_step: the current mission step.
        horizon_steps: how long a hold cell must stay open.
        window_steps: a hold sent for step j takes effect somewhere in the ``window_steps`` steps before it
            (the command's latency): the hold step is the last one whose cell and the cells of that many steps
            before it are all safe to hold in (else, the last safe one).

    Returns:
        The threat, or None when the route stays clear of every closure (or no closure lies ahead).
    """
    closures = live_closures(world, now_step)
    if not closures:
        return None
    first = route.start.step
    begin = max(0, now_step - first)
    hold: tuple[int, Cell] | None = None
    loose: tuple[int, Cell] | None = None  # the last safe cell, whatever its neighbours in time
    run = 0  # consecutive safe steps so far
    steps = route.steps
    for index in range(begin, len(steps)):
        entry = steps[index]
        closed = _closure_at(closures, entry.cell, entry.step)
        if closed is None and index > 0 and entry.step > now_step and entry.action not in (None, WAIT):
            prev = steps[index - 1].cell
            move = entry.action
            intended = Cell(prev[0] + move[0], prev[1] + move[1], prev[2] + move[2])
            closed = _closure_at(closures, intended, entry.step)
            if closed is not None:
                return ClosureThreat(entry.step, intended, closed.kind, *(hold or loose or (None, None)))
        if closed is not None:
            found = hold or loose
            if found is None:
                return ClosureThreat(entry.step, entry.cell, closed.kind, None, None)
            return ClosureThreat(entry.step, entry.cell, closed.kind, found[0], found[1])
        if hold_safe(closures, entry.cell, entry.step, horizon_steps):
            run += 1
            loose = (entry.step, entry.cell)
            if run > window_steps or entry.step - window_steps <= now_step:
                hold = loose
        else:
            run = 0
    return None
