"""Route queries and results: what the search takes and returns, and what plans are made of."""

from __future__ import annotations

from dataclasses import dataclass

from planner.world.types import Action, Cell, Objective, Wind

INFEASIBLE_REASONS = ("unreachable", "not-enough-fuel", "beyond-horizon", "blocked-by-traffic", "search-budget")
"""Why a query has no route: no path at all (ignoring fuel and time); a path exists but fuel runs out even
with refuelling; a route exists only past the horizon; only the reservations of other drones/traffic stop it;
the search stopped at its expansion budget (planner.search.astar.SEARCH_BUDGET) with neither a route nor a proof."""


@dataclass(frozen=True, slots=True)
class RouteStep:
    """The drone's state at ``step`` and the action that brought it there (None for the first entry)."""

    step: int
    cell: Cell
    fuel: float
    action: Action | None = None
    wind: Wind | None = None
    burn: float = 0.0


@dataclass(frozen=True)
class Route:
    """A timed route: one entry per step from the start step to the arrival step (inclusive)."""

    steps: tuple[RouteStep, ...]

    @property
    def start(self) -> RouteStep:
        return self.steps[0]

    @property
    def end(self) -> RouteStep:
        return self.steps[-1]

    @property
    def length(self) -> int:
        """Number of actions (moves and waits)."""
        return len(self.steps) - 1

    @property
    def fuel_burned(self) -> float:
        return sum(s.burn for s in self.steps)

    @property
    def refuels(self) -> int:
        """Steps on which the tank gained fuel (arrivals at and waits on stations)."""
        return sum(1 for prev, cur in zip(self.steps, self.steps[1:], strict=False)
                   if cur.fuel > prev.fuel - cur.burn + 1e-9)

    def cell_at(self, step: int) -> Cell | None:
        """Where the drone is at ``step``; None before its start or after it landed."""
        index = step - self.steps[0].step
        if 0 <= index < len(self.steps):
            return self.steps[index].cell
        return None


@dataclass(frozen=True)
class RouteQuery:
    """One drone's planning problem."""

    start: Cell
    goal: Cell
    start_step: int = 0
    fuel: float | None = None
    """Fuel at the start; None means a full tank."""
    horizon: int = 200
    """The route must arrive by step ``start_step + horizon``."""
    objective: Objective = "fuel"


@dataclass(frozen=True)
class Infeasible:
    """No route: ``reason`` is one of INFEASIBLE_REASONS, ``detail`` says more in words."""

    reason: str
    detail: str = ""


@dataclass(frozen=True)
class RouteResult:
    """The search's answer: exactly one of ``route`` and ``infeasible`` is set."""

    route: Route | None
    infeasible: Infeasible | None = None
    expansions: int = 0
    """Search nodes expanded (for benchmarks)."""

    @property
    def ok(self) -> bool:
        return self.route is not None
