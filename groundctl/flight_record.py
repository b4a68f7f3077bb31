"""The records of one flight as read back: drones with their tracks, fuel and uploads; traffic; closures."""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from planner.missionfile.model import Mission
from planner.world.types import Cell


class RecordError(ValueError):
    """An output folder that cannot be read as a flight (a missing or malformed record)."""


@dataclass(frozen=True)
class Upload:
    """One route the ground station sent to a vehicle, complete (every item was sent)."""

    step: float
    """Mission step when the upload began."""
    cells: tuple[Cell, ...]
    """The route's cells from its route step 0 (item 1, the take-off) on; home and the LAND are left out."""
    start_step: int
    """The mission step of route step 0 (item k + 1 is the cell at ``start_step + k``)."""

    def cell_at(self, step: int) -> Cell | None:
        """The route's cell at a mission step (None outside the route)."""
        k = step - self.start_step
        return self.cells[k] if 0 <= k < len(self.cells) else None


@dataclass
class DroneRecord:
    """One drone as flown: its track and fuel by mission step, its uploads, its marked events."""

    id: str
    sysid: int
    start: Cell
    goal: Cell
    start_step: int
    status: str
    """The report's final status (arrived, parked, landed, lost, failed, ...)."""
    end_step: int | None
    track_step: np.ndarray = field(default_factory=lambda: np.zeros(0))
    """Mission step (fractional) of each position sample."""
    track_xyz: np.ndarray = field(default_factory=lambda: np.zeros((0, 3)))
    """Position in cell units (cell centres at whole numbers): x east, y north, z up."""
    fuel_step: np.ndarray = field(default_factory=lambda: np.zeros(0))
    fuel: np.ndarray = field(default_factory=lambda: np.zeros(0))
    uploads: list[Upload] = field(default_factory=list)
    refuel_steps: list[int] = field(default_factory=list)
    replan_steps: list[int] = field(default_factory=list)

    @property
    def planned(self) -> tuple[Cell, ...]:
        """The first route uploaded (the initial plan)."""
        return self.uploads[0].cells if self.uploads else ()

    def upload_at(self, step: float) -> Upload | None:
        """The newest upload begun by ``step`` (the first one before launch)."""
        current = self.uploads[0] if self.uploads else None
        for upload in self.uploads:
            if upload.step <= step:
                current = upload
        return current

    def position_at(self, step: float) -> tuple[float, float, float] | None:
        """The last position sample at or before ``step`` (None before the first)."""
        i = int(np.searchsorted(self.track_step, step, side="right")) - 1
        if i < 0:
            return None
        x, y, z = self.track_xyz[i]
        return float(x), float(y), float(z)

    def fuel_at(self, step: float) -> float | None:
        i = int(np.searchsorted(self.fuel_step, step, side="right")) - 1
        return None if i < 0 else float(self.fuel[i])


@dataclass(frozen=True)
class TrafficTrack:
    """An ADS-B aircraft as the vehicles reported it."""

    ident: str
    steps: tuple[float, ...]
    xyz: tuple[tuple[float, float, float], ...]


@dataclass(frozen=True)
class ClosureSpan:
    """Cells closed for a span of mission steps (a storm, or an obstacle that appeared: to_step None)."""

    kind: str
    from_step: int
    to_step: int | None
    cells: frozenset[Cell]

    def active(self, step: int) -> bool:
        return self.from_step <= step and (self.to_step is None or step < self.to_step)


@dataclass
class FlightRecord:
    """Everything an output folder says about one flight."""

    out_dir: Path
    mission: Mission
    report: dict[str, Any]
    events: list[dict[str, Any]]
    referee: dict[str, Any] | None
    drones: list[DroneRecord]
    traffic: list[TrafficTrack]
    closures: list[ClosureSpan]
    final_step: int
    t0_source: str
    """How mission steps were told from the tlog: ``SIM_T0`` (the emulator's clock) or ``AUTO`` (wall clock)."""

    @property
    def name(self) -> str:
        return str(self.report.get("mission") or self.mission.name)

    def closed_at(self, step: int) -> frozenset[Cell]:
        cells: set[Cell] = set()
        for span in self.closures:
            if span.active(step):
                cells |= span.cells
        return frozenset(cells)
