"""What the flight controller publishes and what it takes: the contract between the engine and its front ends.

The controller (groundctl.controller) owns the flight; the headless printer and the Textual app only read
``FleetSnapshot`` objects and call the ``OperatorCommands`` methods. Neither front end runs a loop of its own.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Protocol

from planner.world.types import Cell

DRONE_STATES = ("connecting", "ready", "uploading", "takeoff", "flying", "holding", "landing", "landed",
                "parked", "lost", "failed")
"""Lifecycle of one drone as the ground station sees it."""


@dataclass(frozen=True)
class DroneView:
    """One drone, as the ground station believes it to be at ``FleetSnapshot.step``."""

    id: str
    state: str
    """One of DRONE_STATES."""
    cell: Cell | None
    goal: Cell
    fuel: float | None
    fuel_capacity: float
    next_waypoint: Cell | None
    eta_steps: int | None
    """Steps until arrival by the current plan; None when unknown or landed."""
    replans: int
    link_up: bool
    route: tuple[Cell, ...] = ()
    """The remaining planned cells from the current step on."""
    fuel_history: tuple[float, ...] = ()
    last_telemetry: str = ""
    """A short human-readable summary of the last telemetry received."""


@dataclass(frozen=True)
class EventRecord:
    """One line of the event log (also written to events.jsonl)."""

    step: int
    kind: str
    """plan, upload, replan, conflict, deviation, refuel, arrival, link-lost, link-restored, parked, ..."""
    drone: str | None
    message: str
    data: dict[str, object] = field(default_factory=dict)


@dataclass(frozen=True)
class AirspaceView:
    """What the ground station knows of the airspace at the current step (for the map)."""

    size: tuple[int, int, int]
    obstacles: frozenset[Cell]
    stations: frozenset[Cell]
    safe_zones: frozenset[Cell]
    closed: frozenset[Cell]
    """Cells closed now (storms, new obstacles)."""
    turbulence: frozenset[Cell]
    traffic: tuple[tuple[str, Cell], ...]
    """(ident, cell) of each aircraft seen now."""
    wind: dict[Cell, tuple[int, int, int]]
    """Non-zero wind at the current step, as the ground station believes it."""


@dataclass(frozen=True)
class FleetSnapshot:
    """The whole picture at one step; cheap to make, safe to hand to another thread."""

    mission: str
    step: int
    mission_time_s: float
    wind_epoch: int
    links_up: int
    links_total: int
    paused: bool
    finished: bool
    drones: tuple[DroneView, ...]
    airspace: AirspaceView


class OperatorCommands(Protocol):
    """What a front end may ask of the controller (all return at once; effects show in later snapshots)."""

    def pause(self) -> None: ...
    def resume(self) -> None: ...
    def replan_all(self) -> None: ...
    def reassign_goal(self, drone_id: str, goal: Cell) -> str | None:
        """Returns None if accepted, else a one-line reason (outside the grid, obstacle, unknown drone)."""
    def land(self, drone_id: str) -> None: ...
    def shutdown(self, land_all: bool) -> None:
        """End the flight: land every drone, or leave them flying their uploaded missions."""
