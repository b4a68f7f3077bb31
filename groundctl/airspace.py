"""What the ground station knows of the airspace: the world as learned, turned into planner.replan.replanner changes.

Pure: the controller feeds reports in (announced events at their known step, WIND, ADS-B, obstacle holds)
and takes the resulting changes out once per step, applies them through the fleet replanner, and hands the
replanner's new world back with ``adopt``.

Decisions (docs/flight.md):
- Announced events become changes at their known step (``step - notice_steps``); unannounced ones are never
  read from the mission file: only telemetry reveals them.
- Wind: a WIND report at a drone's cell that differs from the believed wind there is learned for that cell
  and assumed for its neighbours within WIND_INFER_RADIUS at the same altitude (measured cells win), for the
  rest of the believed epoch (until the next believed change); later epochs are kept as they were.
- Traffic: each ADS-B aircraft becomes a straight-line ``Traffic`` predicted ``traffic_horizon_steps``
  ahead, from its reported velocity (or, when the report has none, from consecutive reports); a new change
  is issued only when a report leaves the current prediction.
- Obstacle holds ("Obstacle at x,y,z: holding") close that cell for good from the step reported.
"""

from __future__ import annotations

import re
from collections.abc import Iterator
from dataclasses import dataclass, field
from typing import TYPE_CHECKING

import numpy as np

from groundctl.fleet_state import AirspaceView
from planner.missionfile.model import Event, Mission, Traffic
from planner.replan.changes import Change, ClosureChange, GoalChange, TrafficChange, WindChange
from planner.world.grid import Closure, World
from planner.world.types import Cell, Wind
from planner.world.wind import WindEpoch, WindSchedule

if TYPE_CHECKING:
    from _collections_abc import dict_items, dict_keys, dict_values

PendingChange = tuple[str, Change, str]
"""A change waiting for the next replan job: (kind, the planner.replan.replanner change, why, for the event log)."""

OBSTACLE_TEXT = re.compile(r"^Obstacle at (\d{1,4}),(\d{1,4}),(\d{1,4}): holding$")
"""The emulator's STATUSTEXT when a vehicle refuses a move into a blocked cell and holds (docs/emulator.md),
its whole text: a text that merely contains it is not an obstacle report."""
OBSTACLES_PER_STEP_PER_DRONE = 1
"""A drone refuses at most one move a step, so it reports at most one obstacle a step: more new obstacle cells
in one step than drones are not believed (a flood of spoofed STATUSTEXTs cannot close the airspace)."""
TRAFFIC_MARGIN_CELLS = 10
"""ADS-B traffic farther than this outside the grid is ignored (garbage or far away: it cannot reach the
fleet within the traffic horizon it is predicted over before newer reports come)."""

WIND_INFER_RADIUS = 0
"""A WIND report that contradicts the belief may be assumed to hold this far around (Chebyshev, horizontally).
0: only the measured cell: with 2, the planner exploits inferred tailwinds that are not there and drones
deviate more, not less; the deviation check is the better teacher (docs/flight.md)."""
WIND_INFER_RADIUS_UP = 0
"""... and this far up and down (wind varies with altitude band)."""


def event_change(event: Event) -> Change | None:
    """The replanning change an announced mission event stands for (None for a malformed one)."""
    if event.kind == "wind" and event.wind is not None:
        epoch = event.wind if event.wind.from_step == event.step else WindEpoch(event.step, event.wind.field)
        return WindChange(epoch)
    if event.kind == "storm":
        return ClosureChange(Closure(event.step, event.to_step, event.cells, "storm"))
    if event.kind == "obstacle":
        return ClosureChange(Closure(event.step, None, event.cells, "obstacle"))
    if event.kind == "traffic" and event.traffic is not None:
        return TrafficChange(event.traffic)
    if event.kind == "goal" and event.drone is not None and event.goal is not None:
        return GoalChange(event.drone, event.goal)
    return None


class LazyWindMap(dict[Cell, Wind]):
    """The non-zero wind of one epoch as a dict, filled on first use.

    A seeded 30^3 field has wind in most cells: building the dict costs ~100 ms, which the loop must not pay
    every epoch for a front end (the headless one) that never looks at it.
    """

    def __init__(self, schedule: WindSchedule, index: int) -> None:
        super().__init__()
        self._schedule: WindSchedule | None = schedule
        self._index = index

    def _fill(self) -> None:
        schedule, self._schedule = self._schedule, None
        if schedule is None or self._index < 0:
            return
        field_now = schedule.epochs[self._index].field
        mask = field_now.any(axis=3)
        super().update(zip(map(Cell._make, np.argwhere(mask).tolist()), map(tuple, field_now[mask].tolist()),
                           strict=True))

    def __getitem__(self, key: Cell) -> Wind:
        self._fill()
        return super().__getitem__(key)

    def __iter__(self) -> Iterator[Cell]:
        self._fill()
        return super().__iter__()

    def __len__(self) -> int:
        self._fill()
        return super().__len__()

    def __contains__(self, key: object) -> bool:
        self._fill()
        return super().__contains__(key)

    def __eq__(self, other: object) -> bool:
        self._fill()
        return super().__eq__(other)

    __hash__ = None

    def __repr__(self) -> str:
        self._fill()
        return super().__repr__()

    def get(self, key: Cell, default: Wind | None = None) -> Wind | None:  # type: ignore[override]
        self._fill()
        return super().get(key, default)

    def keys(self) -> dict_keys[Cell, Wind]:
        self._fill()
        return super().keys()

    def values(self) -> dict_values[Cell, Wind]:
        self._fill()
        return super().values()

    def items(self) -> dict_items[Cell, Wind]:
        self._fill()
        return super().items()

    def copy(self) -> dict[Cell, Wind]:
        self._fill()
        return dict(super().items())


@dataclass
class AircraftSightings:
    """One ADS-B aircraft as seen: its reports by step and the prediction last issued."""

    icao: int
    ident: str
    reports: dict[int, Cell] = field(default_factory=dict)
    velocity: Wind | None = None
    predicted: Traffic | None = None


class Airspace:
    """The world as the ground station believes it, and the changes still to be applied to the plan."""

    def __init__(self, mission: Mission, *, traffic_horizon_steps: int = 40) -> None:
        self.mission = mission
        self.world: World = mission.world
        """The believed world (the replanner's, handed back with ``adopt``)."""
        self.traffic_horizon_steps = traffic_horizon_steps
        self._announced = sorted((e for e in mission.events if e.announced), key=lambda e: (e.known_step, e.line))
        self._next_event = 0
        self._pending: list[PendingChange] = []
        self._learned_wind: dict[int, dict[Cell, Wind]] = {}
        """Epoch start step (-1 before the first) -> cells learned from WIND reports for that epoch."""
        self._inferred_wind: dict[int, dict[Cell, Wind]] = {}
        """Cells near a measured one, assumed to share its wind (fields are spatially coherent)."""
        self._wind_news: list[tuple[Cell, Wind, Wind]] = []
        self._wind_step: int | None = None
        self.obstacles_reported: set[Cell] = set()
        self._obstacles_at: dict[int, int] = {}
        """Step -> new obstacle cells believed at that step (capped by OBSTACLES_PER_STEP_PER_DRONE)."""
        self.reports_refused = 0
        """Obstacle and traffic reports not believed (malformed, out of range, over the per-step cap)."""
        self.tracks: dict[int, AircraftSightings] = {}
        self._static = (frozenset(Cell(*map(int, c)) for c in np.argwhere(self.world.blocked)),
                        frozenset(Cell(*map(int, c)) for c in np.argwhere(self.world.alpha > 1.0)))  # type: ignore[operator]
        self._wind_view: tuple[int, int, LazyWindMap] | None = None
        """False when there is no replanner to take changes (planner.replan.replanner missing): reports are still
        recorded, no change is queued."""

    def preview(self, changes: list[Change]) -> World:
        """The believed world with the wind and closure changes of ``changes`` applied (not adopted)."""
        world = self.world
        for change in changes:
            if isinstance(change, WindChange):
                world = world.with_wind(world.wind.with_epoch(change.epoch))
            elif isinstance(change, ClosureChange):
                world = world.with_closure(change.closure)
        return world

    def adopt(self, world: World) -> None:
        """Take the replanner's world (all changes applied so far) as the new belief."""
        self.world = world

    # --- reports in ------------------------------------------------------------------------------------

    def events_due(self, step: int) -> list[Event]:
        """Queue the announced events known by ``step``; returns them (for the event log)."""
        due: list[Event] = []
        while self._next_event < len(self._announced) and self._announced[self._next_event].known_step <= step:
            event = self._announced[self._next_event]
            self._next_event += 1
            change = event_change(event)
            if change is not None:
                reason = "goal" if event.kind == "goal" else event.kind
                self._pending.append((reason, change, f"announced {event.kind} at step {event.step}"))
                due.append(event)
        return due

    def report_wind(self, cell: Cell, step: int, wind: Wind) -> bool:
        """A drone at ``cell`` measured ``wind`` at ``step``; True when it contradicts the belief (news)."""
        if not self.world.in_bounds(cell):
            return False
        believed = self.world.wind_at(cell, step)
        if tuple(believed) == tuple(wind):
            return False
        schedule = self.world.wind
        index = schedule.epoch_index(step)
        epoch_start = schedule.epochs[index].from_step if index >= 0 else -1
        learned = self._learned_wind.setdefault(epoch_start, {})
        value = (int(wind[0]), int(wind[1]), int(wind[2]))
        if learned.get(cell) == value:
            return False
        learned[cell] = value
        inferred = self._inferred_wind.setdefault(epoch_start, {})
        r, rz = WIND_INFER_RADIUS, WIND_INFER_RADIUS_UP
        for dx in range(-r, r + 1):
            for dy in range(-r, r + 1):
                for dz in range(-rz, rz + 1):
                    near = Cell(cell[0] + dx, cell[1] + dy, cell[2] + dz)
                    if self.world.in_bounds(near) and near not in learned:
                        inferred[near] = value
        self._wind_news.append((cell, value, (int(believed[0]), int(believed[1]), int(believed[2]))))
        self._wind_step = step if self._wind_step is None else min(self._wind_step, step)
        return True

    def _wind_changes(self) -> list[PendingChange]:
        """The learned cells as one new epoch from the earliest report, plus the believed later epochs.

        ``WindSchedule.with_epoch`` drops every later epoch, so they are handed back unchanged after it.
        """
        if self._wind_step is None:
            self._wind_step = None
            return []
        step, self._wind_step = self._wind_step, None
        news, self._wind_news = self._wind_news, []
        schedule = self.world.wind
        index = schedule.epoch_index(step)
        epoch_start = schedule.epochs[index].from_step if index >= 0 else -1
        field_now = (schedule.epochs[index].field.copy() if index >= 0
                     else np.zeros((*self.world.size, 3), dtype=np.int8))
        for table in (self._inferred_wind.get(epoch_start, {}), self._learned_wind.get(epoch_start, {})):
            for cell, value in table.items():  # measured cells override the inferred ones
                field_now[cell] = value
        text = "; ".join(f"wind {w} at {tuple(c)}, believed {b}" for c, w, b in news[:3])
        if len(news) > 3:
            text += f" (+{len(news) - 3} more)"
        changes: list[PendingChange] = [("wind", WindChange(WindEpoch(step, field_now)), text)]
        changes += [("wind", WindChange(later), "") for later in schedule.epochs[index + 1:]
                    if later.from_step > step]
        return changes

    def report_obstacle(self, text: str, step: int) -> Cell | None:
        """Parse an obstacle STATUSTEXT; queue a closure of that cell; returns the cell if it is news."""
        match = OBSTACLE_TEXT.match(text)
        if match is None:
            return None
        cell = Cell(int(match.group(1)), int(match.group(2)), int(match.group(3)))
        if cell in self.obstacles_reported or not self.world.in_bounds(cell) or not self.world.is_open(cell, step):
            return None
        if self._obstacles_at.get(step, 0) >= OBSTACLES_PER_STEP_PER_DRONE * max(1, len(self.mission.drones)):
            self.reports_refused += 1
            return None
        self._obstacles_at[step] = self._obstacles_at.get(step, 0) + 1
        self.obstacles_reported.add(cell)
        closure = Closure(step, None, frozenset({cell}), "obstacle")
        self._pending.append(("obstacle", ClosureChange(closure), f"obstacle reported at {tuple(cell)}"))
        return cell

    def report_traffic(self, icao: int, ident: str, cell: Cell, step: int, velocity: Wind | None) -> Traffic | None:
        """An ADS-B report of aircraft ``icao`` in ``cell`` at ``step``; returns a new prediction if issued."""
        margin = TRAFFIC_MARGIN_CELLS
        if not all(-margin <= c < n + margin for c, n in zip(cell, self.world.size, strict=True)) \
                or not 0 <= icao <= 0xFFFFFF:
            self.reports_refused += 1
            return None
        track = self.tracks.get(icao)
        if track is None:
            track = self.tracks[icao] = AircraftSightings(icao, ident or f"{icao:06X}")
        if step in track.reports:
            return None  # the same broadcast heard on another vehicle's link
        track.reports[step] = cell
        if velocity is None and len(track.reports) >= 2:
            steps = sorted(track.reports)
            a, b = steps[-2], steps[-1]
            ca, cb = track.reports[a], track.reports[b]
            velocity = tuple(max(-1, min(1, round((q - p) / (b - a)))) for p, q in zip(ca, cb, strict=True))  # type: ignore[assignment]
        if velocity is None:
            return None
        predicted = track.predicted
        if predicted is not None and tuple(predicted.velocity) == tuple(velocity) \
                and predicted.cell_at(step) == cell:
            return None
        track.velocity = velocity
        track.predicted = Traffic(track.ident, icao, cell, velocity, step, step + self.traffic_horizon_steps)
        self._pending.append(("traffic", TrafficChange(track.predicted),
                              f"traffic {track.ident} at {tuple(cell)} moving {tuple(velocity)}"))
        return track.predicted

    # --- changes out -----------------------------------------------------------------------------------

    def take_changes(self) -> list[PendingChange]:
        """The queued (reason, change, description) triples, oldest first; the queue is emptied."""
        pending, self._pending = self._wind_changes() + self._pending, []
        return pending

    def take_obstacles(self) -> list[PendingChange]:
        """The queued obstacle reports only (taken off the queue); the rest waits for the step's take_changes."""
        taken = [p for p in self._pending if p[0] == "obstacle"]
        self._pending = [p for p in self._pending if p[0] != "obstacle"]
        return taken

    # --- view ------------------------------------------------------------------------------------------

    def predicted_traffic(self) -> list[Traffic]:
        """Every tracked aircraft's predicted straight track (the newest report of each)."""
        return [t.predicted for t in self.tracks.values() if t.predicted is not None]

    def traffic_at(self, step: int) -> tuple[tuple[str, Cell], ...]:
        """Each tracked aircraft's predicted cell at ``step`` (inside the grid)."""
        seen = []
        for track in self.tracks.values():
            if track.predicted is None:
                continue
            cell = track.predicted.cell_at(step)
            if cell is not None and self.world.in_bounds(cell):
                seen.append((track.ident, cell))
        return tuple(seen)

    def view(self, step: int) -> AirspaceView:
        """The AirspaceView for the front ends (the wind map is cached per epoch: it can be the whole grid)."""
        world = self.world
        closed = frozenset(c for closure in world.closures if closure.active(step) for c in closure.cells)
        index = world.wind.epoch_index(step)
        if self._wind_view is None or self._wind_view[:2] != (index, id(world.wind)):
            self._wind_view = (index, id(world.wind), LazyWindMap(world.wind, index))
        return AirspaceView(world.size, self._static[0], world.stations, world.safe_zones, closed,
                            self._static[1], self.traffic_at(step), self._wind_view[2])
