"""The fleet's priority rule and the restart orders tried when a drone cannot be placed (docs/fleet.md)."""

from __future__ import annotations

import random
from collections.abc import Mapping, Sequence

from planner.route import Route

SLACK_BUCKET = 1.0
"""Fuel slack is compared in whole units: differences below a unit are noise, route length decides then."""


def fuel_slack(route: Route) -> float:
    """The least fuel on board anywhere along ``route``: how close the drone comes to running dry."""
    return min(step.fuel for step in route.steps)


def priority_key(drone: str, independent: Route | None) -> tuple[int, float, int, str]:
    """Sort key of the priority rule: smaller keys are planned first.

    The rule, in order: drones with an independent route before those without (those are infeasible
    anyway); least fuel slack first (a tight drone cannot afford the detour of yielding); then the longest
    independent optimum first (it crosses most of the airspace and has most to lose from a detour);
    then the drone id, so the order is deterministic.

    Args:
        drone: the drone id.
        independent: the drone's independent optimum (planned alone), or None.

    Returns:
        The sort key.
    """
    if independent is None:
        return (1, 0.0, 0, drone)
    slack = float(int(fuel_slack(independent) / SLACK_BUCKET))
    return (0, slack, -independent.length, drone)


def initial_order(independent: Mapping[str, Route | None]) -> list[str]:
    """All drones sorted by :func:`priority_key`."""
    return sorted(independent, key=lambda d: priority_key(d, independent[d]))


def restart_order(order: Sequence[str], failed: Sequence[str], attempt: int, rng: random.Random) -> list[str]:
    """The order for restart number ``attempt`` (1-based) after ``failed`` could not be placed.

    The first restart promotes the failed drones to the front and keeps everyone else's relative order
    (priority-based search's usual repair). Later restarts also shuffle the rest with the seeded ``rng``:
    if promotion alone did not help, the clash lies among the others.

    Args:
        order: the order of the pass that failed.
        failed: the drones that pass could not place, in that pass's order.
        attempt: 1 for the first restart, 2 for the second, ...
        rng: the seeded generator used for the shuffles.

    Returns:
        A permutation of ``order``.
    """
    promoted = list(dict.fromkeys(failed))
    rest = [d for d in order if d not in set(promoted)]
    if attempt > 1:
        rng.shuffle(rest)
    return promoted + rest
