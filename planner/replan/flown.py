"""A deviating drone's flight until its new route can be on board: held, and met by nobody (docs/fleet.md).

A StateChange names where a drone will be when its replan can take effect and how it flies until then (its
vehicle keeps its old mission meanwhile). That flight is a fact the replan cannot change, so the replanner
holds it for the drone under an owner of its own, replans every other drone whose route meets it, and
reports what meets it that nobody can move (another deviating drone's flight, traffic).
"""

from __future__ import annotations

from collections.abc import Iterator

from planner.fleet.table import FleetTable
from planner.replan.changes import StateChange
from planner.search.reservations import Reservations
from planner.world.route import Route
from planner.world.types import Cell

FLOWN_PREFIX = "flown:"


def flown_owner(drone: str) -> str:
    """The reservation owner of ``drone``'s flight until its replanning start."""
    return FLOWN_PREFIX + drone


def flown_rest(change: StateChange, now_step: int) -> Route | None:
    """The part of ``change``'s flight from ``now_step`` on (None: nothing of it is left)."""
    rest = tuple(s for s in change.flown if s.step >= now_step)
    return Route(rest) if rest else None


def meeting(
    flown: FleetTable, routes: dict[str, Route], parked: dict[str, Cell], states: dict[str, StateChange],
    now_step: int,
) -> Iterator[tuple[str, int]]:
    """(drone, first step) for every route, other than a deviating drone's, that meets a held flight after now."""
    if not any(flown.holds(flown_owner(d)) for d in states):
        return
    for drone, route in routes.items():
        if drone in states:
            continue
        step = flown.first_conflict(route, from_step=now_step + 1, parked=drone in parked)
        if step is not None:
            yield drone, step


def flown_facts(flown: FleetTable, states: dict[str, StateChange], traffic: Reservations, now_step: int
                ) -> list[str]:
    """What meets a held flight and cannot be replanned away: another deviating drone's flight, traffic."""
    facts: list[str] = []
    rests = {d: r for d, c in states.items() if flown.holds(flown_owner(d)) and (r := flown_rest(c, now_step))}
    for drone, mine in rests.items():
        others = FleetTable(flown.radius)
        for other, theirs in rests.items():
            if other != drone:
                others.add_route(other, theirs)
        step = others.first_conflict(mine, from_step=now_step + 1)
        if step is not None:
            facts.append(f"{drone}: its flight until step {mine.end.step} meets another deviating drone's at "
                         f"step {step}")
        for entry in mine.steps:
            if entry.step > now_step and not traffic.is_free(entry.cell, entry.step):
                facts.append(f"{drone}: its flight until step {mine.end.step} enters traffic's buffer at "
                             f"{tuple(entry.cell)} at step {entry.step}")
                break
    return facts
