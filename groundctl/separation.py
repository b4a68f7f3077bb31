"""Measured separation of a real fleet: the closest two drones came, and the closest any came to an obstacle.

Pure. Fed positions in metres (east, north, up from the mission frame's origin) at vehicle mission time,
from two sources kept apart: the station's estimate (GLOBAL_POSITION_INT, the vehicle's EKF) and, for
SITL, the simulator's own true position (SIMSTATE), so that the judge of a flight is not the station's own
estimate. A pair is measured whenever one of the two reports, against the other's latest report if that
is at most ``MAX_AGE_S`` old, moved on by nothing (the age bounds the error: at 10 m/s closing speed, 0.2 s
is 2 m). Obstacles are the world's blocked cells as boxes: the distance to the nearest face.

The verdict of a real flight (docs/links.md, "Separation"): a pair closer than ``separation_limit_m`` of the
world fails it, judged on SIM_STATE where the simulator sent it, else on telemetry.
"""

from __future__ import annotations

import itertools
import math

import numpy as np

from groundctl.conformance import HORIZONTAL_TOLERANCE_M, VERTICAL_TOLERANCE_M
from planner.world.grid import World

MAX_AGE_S = 0.25
Vec = tuple[float, float, float]
CONTACT_M = 1.0
"""The least separation limit: two copters closer than this have as good as touched, whatever the plan."""


def separation_limit_m(world: World) -> float:
    """The closest two drones of this world may come in a real flight before it fails.

    At every step the plan puts two drones ``separation + 1`` cells apart along some axis; each drone may be
    off its trajectory by the conformance tolerance (4.0 m horizontally, 2.5 m vertically) without being
    called deviating, so two of them may close by twice it. The limit is the smaller of the two axes' planned
    distance minus that, and never below ``CONTACT_M``.
    """
    cells = world.separation + 1
    frame = world.frame
    horizontal_m = cells * frame.cell_m - 2 * HORIZONTAL_TOLERANCE_M
    vertical_m = cells * frame.cell_up_m - 2 * VERTICAL_TOLERANCE_M
    return round(max(CONTACT_M, min(horizontal_m, vertical_m)), 2)


def separation_problem(measured: object, drones: int) -> str:
    """Why a real flight's measured separation fails it, in one line ("" if it does not).

    Args:
        measured: ``SeparationMonitor.report()`` as report.json holds it (``real.separation``).
        drones: how many drones the fleet has (one drone has no pair to measure).
    """
    if not isinstance(measured, dict):
        return "no separation was measured for a real fleet"
    source = "simstate" if isinstance(measured.get("simstate"), dict) else "telemetry"
    figures = measured.get(source)
    if not isinstance(figures, dict) or not figures.get("samples"):
        return "no separation was measured for a real fleet (no position report)"
    pairs = figures.get("pairs_min_m")
    if not isinstance(pairs, dict) or (drones > 1 and not pairs):
        return f"no separation was measured for a real fleet of {drones} (no two {source} reports in time)"
    limit = measured.get("limit_m")
    if not isinstance(limit, (int, float)):
        return "no separation limit in the report"
    name, closest = min(pairs.items(), key=lambda item: float(item[1]), default=("", math.inf))
    if float(closest) < limit:
        label = "SIM_STATE" if source == "simstate" else "telemetry"
        return f"separation: {name} came {float(closest):.2f} m apart ({label}), below the {limit:g} m limit"
    return ""


class _Source:
    def __init__(self) -> None:
        self.latest: dict[str, tuple[float, Vec]] = {}
        self.pairs: dict[tuple[str, str], float] = {}
        self.obstacle: dict[str, float] = {}
        self.samples = 0


class SeparationMonitor:
    """Minimum distances over a flight, per pair of drones and per drone to the obstacles."""

    def __init__(self, world: World) -> None:
        self.world = world
        self._sources = {"telemetry": _Source(), "simstate": _Source()}
        frame = world.frame
        self._cell = (frame.cell_m, frame.cell_m, frame.cell_up_m)
        self._blocked = np.argwhere(world.blocked) if world.blocked.any() else np.zeros((0, 3), dtype=int)

    def estimate(self, drone: str, time_s: float, pos_m: Vec) -> None:
        self._add("telemetry", drone, time_s, pos_m)

    def truth(self, drone: str, time_s: float, pos_m: Vec) -> None:
        self._add("simstate", drone, time_s, pos_m)

    def _add(self, source: str, drone: str, time_s: float, pos_m: Vec) -> None:
        src = self._sources[source]
        src.latest[drone] = (time_s, pos_m)
        src.samples += 1
        for other, (t_other, p_other) in src.latest.items():
            if other == drone or abs(t_other - time_s) > MAX_AGE_S:
                continue
            key = (min(drone, other), max(drone, other))
            d = math.dist(pos_m, p_other)
            if d < src.pairs.get(key, math.inf):
                src.pairs[key] = d
        d_obs = self.obstacle_distance_m(pos_m)
        if d_obs < src.obstacle.get(drone, math.inf):
            src.obstacle[drone] = d_obs

    def obstacle_distance_m(self, pos_m: Vec) -> float:
        """Distance from a point to the nearest blocked cell's box (0 inside one; inf with no obstacles)."""
        if not len(self._blocked):
            return math.inf
        size = np.array(self._cell)
        lo = self._blocked * size
        hi = lo + size
        p = np.array(pos_m)
        gap = np.maximum(0.0, np.maximum(lo - p, p - hi))
        return float(np.sqrt((gap * gap).sum(axis=1)).min())

    def report(self) -> dict[str, object]:
        out: dict[str, object] = {"limit_m": separation_limit_m(self.world)}
        for name, src in self._sources.items():
            if not src.samples:
                continue
            drones = sorted(src.latest)
            pairs = {f"{a}-{b}": round(src.pairs[(a, b)], 2) for a, b in itertools.combinations(drones, 2)
                     if (a, b) in src.pairs}
            out[name] = {"pairs_min_m": pairs,
                         "min_pair_m": min(pairs.values()) if pairs else None,
                         "obstacle_min_m": {d: (round(v, 2) if math.isfinite(v) else None)
                                            for d, v in sorted(src.obstacle.items())},
                         "samples": src.samples}
        return out
