"""A recorded flight as the live UI sees one: FleetSnapshots and EventRecords at any step, from the records.

No flight logic: every state comes from the files (groundctl.records), and the playback clock is pure
(time is an argument), so the terminal replay and its tests drive the same object.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from groundctl.fleet_state import AirspaceView, DroneView, EventRecord, FleetSnapshot
from groundctl.records import DroneRecord, FlightRecord
from planner.world.types import Cell

FUEL_HISTORY_STEPS = 60
"""Fuel readings the detail panel's sparkline gets (one a step, the newest last)."""
SPEEDS = (0.25, 0.5, 1.0, 2.0, 4.0, 8.0, 16.0, 32.0)
"""Playback speeds offered by [ and ] (mission steps per wall second)."""
_END_STATES = {"arrival": "landed", "parked": "parked", "failed": "failed"}


@dataclass
class PlaybackClock:
    """Where the replay is (a fractional mission step), how fast it moves, whether it is paused."""

    position: float
    first: float
    last: float
    speed: float = 1.0
    """Mission steps per wall second."""
    paused: bool = False

    def advance(self, elapsed_s: float) -> None:
        """Move on by ``elapsed_s`` wall seconds at the current speed (not while paused; stops at the end)."""
        if not self.paused:
            self.seek(self.position + elapsed_s * self.speed)

    def seek(self, step: float) -> None:
        self.position = min(max(step, self.first), self.last)

    @property
    def step(self) -> int:
        return math.floor(self.position)

    @property
    def at_end(self) -> bool:
        return self.position >= self.last

    def faster(self) -> None:
        self.speed = next((s for s in SPEEDS if s > self.speed), self.speed)

    def slower(self) -> None:
        self.speed = next((s for s in reversed(SPEEDS) if s < self.speed), self.speed)


def _event_record(raw: dict[str, object]) -> EventRecord:
    step = raw.get("step", 0)
    data = raw.get("data")
    return EventRecord(int(step) if isinstance(step, (int, float)) else 0, str(raw.get("kind", "")),
                       None if raw.get("drone") is None else str(raw.get("drone")), str(raw.get("message", "")),
                       dict(data) if isinstance(data, dict) else {})


def _nearest_cell(xyz: tuple[float, float, float]) -> Cell:
    return Cell(int(round(xyz[0])), int(round(xyz[1])), int(round(xyz[2])))


class ReplaySource:
    """Snapshots of a recorded flight by mission step."""

    def __init__(self, flight: FlightRecord) -> None:
        self.flight = flight
        world = flight.mission.world
        self.events = [_event_record(e) for e in flight.events]
        self.first_step = min([-1, *(e.step for e in self.events)])
        last_track = max((float(d.track_step[-1]) for d in flight.drones if len(d.track_step)), default=0.0)
        self.last_step = max(flight.final_step, math.ceil(last_track))
        self._obstacles = frozenset(Cell(*map(int, c)) for c in np.argwhere(world.blocked))
        alpha = world.alpha if world.alpha is not None else np.ones(world.size)
        self._turbulence = frozenset(Cell(*map(int, c)) for c in np.argwhere(alpha != 1.0))
        self._wind: dict[int, dict[Cell, tuple[int, int, int]]] = {}
        self._lost = self._link_spans()
        self._by_drone: dict[str, list[EventRecord]] = {}
        for event in self.events:
            if event.drone is not None:
                self._by_drone.setdefault(event.drone, []).append(event)

    def _link_spans(self) -> dict[str, list[tuple[int, float]]]:
        """(from step, to step) of every link loss per drone, from the link-lost / link-restored events."""
        spans: dict[str, list[tuple[int, float]]] = {}
        for event in self.events:
            if event.drone is None:
                continue
            if event.kind == "link-lost":
                spans.setdefault(event.drone, []).append((event.step, math.inf))
            elif event.kind == "link-restored" and spans.get(event.drone):
                start, _ = spans[event.drone][-1]
                spans[event.drone][-1] = (start, float(event.step))
        return spans

    def events_until(self, step: int) -> list[EventRecord]:
        """Every event of the flight up to and including ``step``, in log order."""
        return [e for e in self.events if e.step <= step]

    def _wind_at(self, step: int) -> dict[Cell, tuple[int, int, int]]:
        schedule = self.flight.mission.world.wind
        index = schedule.epoch_index(step)
        if index not in self._wind:
            wind: dict[Cell, tuple[int, int, int]] = {}
            if index >= 0:
                field = schedule.epochs[index].field
                for x, y, z in np.argwhere(np.any(field != 0, axis=3)):
                    wx, wy, wz = field[x, y, z]
                    wind[Cell(int(x), int(y), int(z))] = (int(wx), int(wy), int(wz))
            self._wind[index] = wind
        return self._wind[index]

    def _state(self, drone: DroneRecord, step: int, link_up: bool) -> str:
        state = "ready" if step < drone.start_step else "flying"
        for event in self._by_drone.get(drone.id, []):
            if event.step > step:
                continue
            if event.kind in _END_STATES:
                state = _END_STATES[event.kind]
            elif event.kind == "safety" and "LOITER" in event.message:
                state = "holding"
            elif event.kind == "safety" and "AUTO" in event.message:
                state = "flying"
        if state in ("flying", "holding") and not link_up:
            return "lost"
        if state == "flying" and len(drone.track_step) and step > drone.track_step[-1]:
            return "landed"
        return state

    def drone_view(self, drone: DroneRecord, step: int) -> DroneView:
        capacity = self.flight.mission.world.fuel.capacity
        link_up = not any(a <= step < b for a, b in self._lost.get(drone.id, []))
        state = self._state(drone, step, link_up)
        position = drone.position_at(step + 0.5)
        cell = _nearest_cell(position) if position is not None else (drone.start if step < drone.start_step else None)
        fuel = drone.fuel_at(step + 0.5)
        upload = drone.upload_at(step + 0.5)
        route: tuple[Cell, ...] = ()
        next_wp: Cell | None = None
        eta: int | None = None
        if upload is not None and state not in ("landed", "parked", "failed"):
            k = max(step - upload.start_step, 0)
            route = upload.cells[k:]
            next_wp = upload.cell_at(step + 1)
            eta = max(0, upload.start_step + len(upload.cells) - 1 - step)
        history = tuple(v for s in range(max(step - FUEL_HISTORY_STEPS, drone.start_step), step + 1)
                        if (v := drone.fuel_at(s + 0.5)) is not None)
        replans = sum(1 for s in drone.replan_steps if s <= step)
        text = f"recorded: cell {cell if cell is None else tuple(cell)}, fuel {'-' if fuel is None else f'{fuel:.1f}'}"
        return DroneView(drone.id, state, cell, drone.goal, fuel, capacity, next_wp, eta, replans, link_up, route,
                         history, text)

    def snapshot(self, step: int, *, paused: bool = False) -> FleetSnapshot:
        """The fleet and the airspace at mission step ``step``."""
        flight = self.flight
        world = flight.mission.world
        look = max(step, 0)
        drones = tuple(self.drone_view(d, step) for d in flight.drones)
        traffic = []
        for track in flight.traffic:
            if track.steps and track.steps[0] <= step + 0.5 <= track.steps[-1]:
                i = int(np.searchsorted(track.steps, step + 0.5, side="right")) - 1
                cell = _nearest_cell(track.xyz[max(i, 0)])
                if world.in_bounds(cell):
                    traffic.append((track.ident, cell))
        airspace = AirspaceView(world.size, self._obstacles, world.stations, world.safe_zones,
                                flight.closed_at(look), self._turbulence, tuple(traffic), self._wind_at(look))
        links_up = sum(1 for d in drones if d.link_up)
        return FleetSnapshot(flight.name, step, step * flight.mission.options.step_s,
                             world.wind.epoch_index(look), links_up, len(drones), paused, step >= self.last_step,
                             drones, airspace)


__all__ = ["SPEEDS", "PlaybackClock", "ReplaySource"]
