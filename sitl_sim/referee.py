"""The referee: collisions, near-misses, crashes, fuel-outs and arrivals counted from the truth alone.

The summary JSON (``--summary FILE``, default ``sitl_sim_summary.json``) is rewritten atomically whenever
something changed and at exit; its schema is in docs/emulator.md. Read it with :func:`read_summary`.
"""

from __future__ import annotations

import json
import os
import tempfile
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, TextIO

from planner.world.types import Cell

COUNT_KEYS = (
    "vertex_collisions",
    "swap_collisions",
    "near_misses",
    "obstacle_crashes",
    "traffic_conflicts",
    "traffic_collisions",
    "fuel_outs",
    "arrivals",
    "landed_elsewhere",
    "rejected_messages",
)
"""The counters of the summary's ``counts`` object (``collisions`` is vertex + swap + traffic)."""


@dataclass(frozen=True)
class Incident:
    """One thing the referee saw, at a mission step (None before launch), involving some vehicles."""

    step: int | None
    kind: str
    vehicles: tuple[str, ...]
    cell: Cell | None = None
    detail: str = ""

    def as_json(self) -> dict[str, Any]:
        return {
            "step": self.step,
            "kind": self.kind,
            "vehicles": list(self.vehicles),
            "cell": None if self.cell is None else list(self.cell),
            "detail": self.detail,
        }


@dataclass
class VehicleRecord:
    """The referee's view of one drone."""

    drone_id: str
    sysid: int
    cell: Cell
    fuel: float
    state: str = "ground"
    """ground, flying, arrived, landed (elsewhere) or crashed."""
    goal: Cell | None = None
    step: int | None = None
    """Mission step of the last state change."""


@dataclass(frozen=True, slots=True)
class Airborne:
    """A vehicle in the airspace at one step, as the engine hands it to the referee."""

    drone_id: str
    cell: Cell
    previous: Cell | None
    """Where it was at the previous step (None if it just took off)."""


@dataclass
class Referee:
    """Counts incidents per step from the true positions; writes the summary and the JSON-lines log."""

    mission_name: str
    counts: dict[str, int] = field(default_factory=lambda: dict.fromkeys(COUNT_KEYS, 0))
    incidents: list[Incident] = field(default_factory=list)
    vehicles: dict[str, VehicleRecord] = field(default_factory=dict)
    log: TextIO | None = None
    dirty: bool = True
    """An incident, a state change or a count changed: the summary is rewritten after this step."""
    moved: bool = False
    """Only cells and fuel changed since the last write."""

    def record(self, incident: Incident, count_key: str | None = None) -> None:
        """Log an incident (and bump a counter)."""
        self.incidents.append(incident)
        if count_key is not None:
            self.counts[count_key] += 1
        self.dirty = True
        if self.log is not None:
            self.log.write(json.dumps({"type": "incident", **incident.as_json()}) + "\n")
            self.log.flush()

    def log_event(self, step: int | None, text: str) -> None:
        """An event of the true world (not an incident): only into the JSON-lines log."""
        if self.log is not None:
            self.log.write(json.dumps({"type": "event", "step": step, "detail": text}) + "\n")
            self.log.flush()

    def check_step(
        self, step: int | None, airborne: list[Airborne], traffic: list[tuple[str, Cell]]
    ) -> list[tuple[str, str]]:
        """Check one step after all vehicles moved.

        Args:
            step: the mission step (None before launch).
            airborne: every vehicle in the airspace now, with where it was a step ago.
            traffic: (ident, cell) of every traffic aircraft in the grid now.

        Returns:
            (drone_id, kind) of the vehicles that crash because of what was found (collisions).
        """
        crashes: list[tuple[str, str]] = []
        by_cell: dict[Cell, list[str]] = {}
        for a in airborne:
            by_cell.setdefault(a.cell, []).append(a.drone_id)
        for cell, ids in by_cell.items():
            if len(ids) > 1:
                self.record(Incident(step, "vertex_collision", tuple(sorted(ids)), cell), "vertex_collisions")
                crashes.extend((i, "collision") for i in ids)
        previous = {a.previous: a for a in airborne if a.previous is not None and a.previous != a.cell}
        for a in airborne:
            if a.previous is None or a.previous == a.cell:
                continue
            other = previous.get(a.cell)
            if other is not None and other.cell == a.previous and a.drone_id < other.drone_id:
                self.record(
                    Incident(step, "swap_collision", (a.drone_id, other.drone_id), a.cell), "swap_collisions"
                )
                crashes.extend(((a.drone_id, "collision"), (other.drone_id, "collision")))
        for a in airborne:
            x, y, z = a.cell
            for dx in (-1, 0, 1):
                for dy in (-1, 0, 1):
                    for dz in (-1, 0, 1):
                        if dx == dy == dz == 0:
                            continue
                        for other_id in by_cell.get((x + dx, y + dy, z + dz), ()):  # type: ignore[call-overload]
                            if a.drone_id < other_id:
                                self.record(
                                    Incident(step, "near_miss", (a.drone_id, other_id), a.cell), "near_misses"
                                )
        for ident, tcell in traffic:
            for a in airborne:
                d = max(abs(a.cell[0] - tcell[0]), abs(a.cell[1] - tcell[1]), abs(a.cell[2] - tcell[2]))
                if d == 0:
                    self.record(
                        Incident(step, "traffic_collision", (a.drone_id,), a.cell, ident),
                        "traffic_collisions",
                    )
                    crashes.append((a.drone_id, "traffic"))
                elif d == 1:
                    self.record(
                        Incident(step, "traffic_conflict", (a.drone_id,), a.cell, ident), "traffic_conflicts"
                    )
        return crashes

    def update_vehicle(
        self,
        drone_id: str,
        cell: Cell,
        fuel: float,
        state: str | None = None,
        step: int | None = None,
        goal: Cell | None = None,
    ) -> None:
        rec = self.vehicles[drone_id]
        if rec.cell != cell or rec.fuel != fuel:
            self.moved = True  # positions alone are refreshed at most once a wall second (engine)
        rec.cell, rec.fuel = cell, fuel
        if goal is not None and goal != rec.goal:
            rec.goal = goal
            self.dirty = True
        if state is not None and state != rec.state:
            rec.state, rec.step = state, step
            self.dirty = True

    def summary(self, extra: dict[str, Any]) -> dict[str, Any]:
        counts = dict(self.counts)
        counts["collisions"] = (
            counts["vertex_collisions"] + counts["swap_collisions"] + counts["traffic_collisions"]
        )
        return {
            "mission": self.mission_name,
            **extra,
            "counts": counts,
            "vehicles": {
                r.drone_id: {
                    "sysid": r.sysid,
                    "cell": list(r.cell),
                    "fuel": r.fuel,
                    "state": r.state,
                    "goal": None if r.goal is None else list(r.goal),
                    "step": r.step,
                }
                for r in self.vehicles.values()
            },
            "incidents": [i.as_json() for i in self.incidents],
        }

    def write_summary(self, path: Path, extra: dict[str, Any]) -> None:
        """Write the summary atomically (temp file in the same directory, then rename)."""
        write_json_atomic(path, self.summary(extra))
        self.dirty = False
        self.moved = False


def write_json_atomic(path: Path, data: dict[str, Any]) -> None:
    """Write ``data`` as JSON to ``path`` so a reader never sees a half-written file."""
    directory = path.parent if str(path.parent) else Path(".")
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=directory)
    try:
        os.fchmod(fd, 0o644)  # mkstemp makes it 0600; the summary is for anyone to read
        text = json.dumps(data, separators=(",", ":"))  # the C encoder: indent= would use the slow one
        with os.fdopen(fd, "w") as handle:
            handle.write(text)
        os.replace(tmp, path)
    except BaseException:
        if os.path.exists(tmp):
            os.unlink(tmp)
        raise


def read_summary(path: str | Path) -> dict[str, Any]:
    """Read the referee's summary JSON (see docs/emulator.md for its fields)."""
    with open(path) as handle:
        data: dict[str, Any] = json.load(handle)
    return data
