"""What the fleet replanner takes and gives: the change types, their effect on the world, the result."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field

from planner.fleet.plan import FleetPlan
from planner.missionfile.model import Traffic
from planner.world.grid import Closure, World
from planner.world.route import Infeasible, RouteStep
from planner.world.types import Cell
from planner.world.wind import WindEpoch


@dataclass(frozen=True)
class WindChange:
    """A new wind epoch (a forecast or a measured field) replacing the schedule from its from_step on."""

    epoch: WindEpoch


@dataclass(frozen=True)
class ClosureChange:
    """Cells closed (storm, obstacle) for a span of steps."""

    closure: Closure


@dataclass(frozen=True)
class TrafficChange:
    """A predicted straight traffic track (blocked with a one-cell buffer)."""

    traffic: Traffic


@dataclass(frozen=True)
class GoalChange:
    """``drone`` is reassigned to ``goal``."""

    drone: str
    goal: Cell


@dataclass(frozen=True)
class StateChange:
    """``drone`` will be AT ``cell`` with ``fuel`` at ``step`` (off its route): replan it from there.

    ``flown``: where it flies until then, whatever the replan does (its vehicle keeps its old mission until
    a new one is on board), ``step``'s entry last. The replanner holds it in the reservation table (nobody is
    routed through it) and replans every other drone whose route meets it, from before the meeting (reason
    "conflict"). It is the vehicle's own flight, not a planned one: it may hover off a pad, and it is not
    validated as a route. Empty: nothing is known of the way there (only the state is held).
    """

    drone: str
    cell: Cell
    fuel: float
    step: int
    flown: tuple[RouteStep, ...] = ()


@dataclass(frozen=True)
class ReplanAll:
    """Replan every drone still flying (an operator's request)."""


Change = WindChange | ClosureChange | TrafficChange | GoalChange | StateChange | ReplanAll


@dataclass(frozen=True)
class ReplanResult:
    """What one ``apply`` did."""

    plan: FleetPlan
    """The whole new fleet plan (unaffected routes unchanged)."""
    world: World
    """The world with the change applied."""
    replanned: dict[str, str]
    """Drone id -> reason: wind, closure, traffic, goal, deviation, conflict, replan, retry."""
    parked: dict[str, Cell]
    """Drones newly sent to a pad."""
    failed: dict[str, Infeasible]
    """Drones that could not even be parked (their route is dropped from the plan, or kept if still valid)."""
    elapsed_ms: float
    notes: tuple[str, ...] = ()
    """Facts of the present the replan could not undo (a drone already inside a new traffic buffer)."""
    repaired: tuple[str, ...] = ()
    """Replanned drones whose new route rejoins their old one (planner.replan.repair: within REPAIR_SLACK of
    the optimum, proven), found without a search to the goal."""
    rescued: tuple[str, ...] = ()
    """Replanned drones whose search found no route and whose old route was rejoined instead (no bound on
    its cost; the alternative was a pad or no route)."""
    search_ms: float = 0.0
    """Of elapsed_ms, the wall time spent inside searches (plan_route, parking included): the rest is the
    fleet layer's own (detection, table updates, validation)."""


@dataclass
class ChangeSet:
    """``changes`` sorted by kind, with the world they make (wind and closures applied in order)."""

    world: World
    closures: list[Closure] = field(default_factory=list)
    wind_from: int | None = None
    """The earliest step a new wind epoch applies from (None: no wind change)."""
    traffic: list[Traffic] = field(default_factory=list)
    goals: dict[str, Cell] = field(default_factory=dict)
    states: dict[str, StateChange] = field(default_factory=dict)
    everyone: bool = False
    """A ReplanAll was among the changes."""


def read_changes(world: World, changes: Sequence[Change]) -> ChangeSet:
    """Sort ``changes`` by kind and apply the ones that change the world to ``world``.

    Raises:
        ValueError: an object that is not one of the change types.
    """
    found = ChangeSet(world)
    for change in changes:
        if isinstance(change, WindChange):
            found.world = found.world.with_wind(found.world.wind.with_epoch(change.epoch))
            start = change.epoch.from_step
            found.wind_from = start if found.wind_from is None else min(found.wind_from, start)
        elif isinstance(change, ClosureChange):
            found.world = found.world.with_closure(change.closure)
            found.closures.append(change.closure)
        elif isinstance(change, TrafficChange):
            found.traffic.append(change.traffic)
        elif isinstance(change, GoalChange):
            found.goals[change.drone] = change.goal
        elif isinstance(change, StateChange):
            found.states[change.drone] = change
        elif isinstance(change, ReplanAll):
            found.everyone = True
        else:
            raise ValueError(f"unknown change {change!r}")
    return found
