"""The transition function: the one physics every consumer uses (search, validator, emulator, referee).

A move from step t to step t+1 (DESIGN section 2):
1. c' = c + u must be inside the grid and open at step t+1.
2. w = W(c') from the field in force at step t; c'' = clip(c' + w); c'' must be open at step t+1.
3. burn C = (1 + [dz != 0] + dw) * alpha(c''), dw = +1 against the wind (u.w < 0), -0.5 with it (u.w > 0).
4. infeasible if f - C < 0; else f' = f - C, and on a station f' = min(f' + R, F).
5. wait (pads only): c'' = c, no burn, no wind; on a station f' = min(f + R, F).
"""

from __future__ import annotations

from dataclasses import dataclass

from planner.grid import World
from planner.types import WAIT, Action, Cell, Move, Wind

FUEL_DIGITS = 9
"""Fuel is rounded to this many decimals after every operation, so equal fuel compares equal."""


def burn(move: Move, wind: Wind, alpha: float) -> float:
    """Fuel burned by ``move`` under ``wind`` landing in a cell with turbulence factor ``alpha``."""
    dot = move[0] * wind[0] + move[1] * wind[1] + move[2] * wind[2]
    against = 1.0 if dot < 0 else (-0.5 if dot > 0 else 0.0)
    return (1.0 + (1.0 if move[2] != 0 else 0.0) + against) * alpha


def clip(value: int, size: int) -> int:
    return 0 if value < 0 else (size - 1 if value >= size else value)


@dataclass(frozen=True, slots=True)
class Outcome:
    """Where an action from a cell ends and what it burns, independent of the fuel on board."""

    action: Action
    intended: Cell
    """c' = c + u (c itself for a wait)."""
    landing: Cell
    """c'' after the wind: the cell the drone occupies at the next step."""
    wind: Wind
    burn: float


def outcome(world: World, cell: Cell, action: Action, step: int) -> Outcome | str:
    """The outcome of ``action`` from ``cell`` at ``step``, or the reason it is illegal.

    Reasons: ``"wait-off-pad"``, ``"out-of-grid"``, ``"blocked"`` (c' not open), ``"blown-into-obstacle"``
    (c'' not open), ``"closed"`` (waiting in a cell that closes).
    """
    if action == WAIT:
        if not world.is_pad(cell):
            return "wait-off-pad"
        if not world.is_open(cell, step + 1):
            return "closed"
        return Outcome(WAIT, cell, cell, (0, 0, 0), 0.0)
    dx, dy, dz = action  # type: ignore[misc]
    intended = Cell(cell[0] + dx, cell[1] + dy, cell[2] + dz)
    if not world.in_bounds(intended):
        return "out-of-grid"
    if not world.is_open(intended, step + 1):
        return "blocked"
    wind = world.wind_at(intended, step)
    nx, ny, nz = world.size
    landing = Cell(clip(intended[0] + wind[0], nx), clip(intended[1] + wind[1], ny),
                   clip(intended[2] + wind[2], nz))
    if landing != intended and not world.is_open(landing, step + 1):
        return "blown-into-obstacle"
    return Outcome(action, intended, landing, wind, burn(action, wind, world.alpha_at(landing)))  # type: ignore[arg-type]


def fuel_after(world: World, fuel: float, result: Outcome) -> float | None:
    """Fuel on board after ``result``, or None when the burn would take the tank below zero."""
    left = round(fuel - result.burn, FUEL_DIGITS)
    if left < 0:
        return None
    if result.landing in world.stations:
        left = min(round(left + world.fuel.refuel, FUEL_DIGITS), world.fuel.capacity)
    return left


@dataclass(frozen=True, slots=True)
class Transition:
    """A legal step of one drone: ``outcome`` taken with ``fuel_before``, ending with ``fuel`` at ``step``."""

    outcome: Outcome
    fuel_before: float
    fuel: float
    step: int

    @property
    def cell(self) -> Cell:
        return self.outcome.landing


def transition(world: World, cell: Cell, fuel: float, step: int, action: Action) -> Transition | str:
    """Apply ``action`` to the state (cell, fuel, step); return the Transition or the reason it is illegal.

    Reasons are those of :func:`outcome` plus ``"out-of-fuel"``.
    """
    result = outcome(world, cell, action, step)
    if isinstance(result, str):
        return result
    left = fuel_after(world, fuel, result)
    if left is None:
        return "out-of-fuel"
    return Transition(result, fuel, left, step + 1)
