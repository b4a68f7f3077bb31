"""A stand-in for FleetController: a seeded toy fleet that flies straight lines and records operator commands.

It has the controller's API (run, snapshot, add_listener and the OperatorCommands) and nothing of its
physics: it exists so the UI can be tested without sockets, fast and deterministically.
"""

from __future__ import annotations

import asyncio
import functools
import random
from collections.abc import Callable
from dataclasses import dataclass, field, replace

from groundctl.fleet_state import AirspaceView, DroneView, EventRecord, FleetSnapshot
from planner.world.types import Cell


@dataclass(frozen=True)
class FakeReport:
    exit_code: int
    steps: int


@dataclass
class _Drone:
    id: str
    cell: Cell
    goal: Cell
    fuel: float
    state: str = "flying"
    replans: int = 0
    link_up: bool = True
    fuel_history: list[float] = field(default_factory=list)


def _sign(v: int) -> int:
    return (v > 0) - (v < 0)


@functools.lru_cache(maxsize=65536)
def straight_route(start: Cell, goal: Cell) -> tuple[Cell, ...]:
    """Cells after ``start`` up to ``goal``, one diagonal-first step at a time."""
    cells: list[Cell] = []
    cell = start
    while cell != goal:
        cell = Cell(*(c + _sign(g - c) for c, g in zip(cell, goal, strict=True)))
        cells.append(cell)
    return tuple(cells)


class FakeController:
    """Flies ``drones`` drones one cell per step (``step_interval_s=None``: only on ``advance()``)."""

    def __init__(self, drones: int = 5, *, size: tuple[int, int, int] = (30, 30, 30), seed: int = 0,
                 step_interval_s: float | None = 0.02, capacity: float = 20.0, name: str = "fake-fleet",
                 endless: bool = False) -> None:
        rng = random.Random(seed)
        self.size = size
        self.name = name
        self.capacity = capacity
        self.step_interval_s = step_interval_s
        self.endless = endless
        """Drones turn back at their goals instead of landing (a flight that lasts, for benchmarks)."""
        self._starts: dict[str, Cell] = {}
        nx, ny, nz = size

        def random_cell() -> Cell:
            return Cell(rng.randrange(nx), rng.randrange(ny), rng.randrange(nz))

        self.obstacles = frozenset(random_cell() for _ in range(nx * ny * nz // 20))
        self.stations = frozenset(Cell(x, y, 0) for x, y in ((3, 3), (nx - 4, ny // 2), (nx // 2, ny - 4)))
        self.safe_zones = frozenset(Cell(x, y, 0) for x, y in ((1, ny - 2), (nx - 2, 1)))
        self.storm = frozenset(Cell(x, y, z) for x in range(10, 14) for y in range(12, 15) for z in range(nz))
        self.turbulence = frozenset(Cell(x, y, z) for x in range(20, 24) for y in range(20, 23)
                                    for z in range(nz))
        self.wind = {Cell(x, y, z): (1, 0, 0) for x in range(nx) for y in range(0, ny, 3) for z in range(nz)
                     if (x + z) % 4 == 0}
        reserved = self.obstacles | self.storm | self.stations | self.safe_zones
        self._drones: list[_Drone] = []
        used: set[Cell] = set()
        while len(self._drones) < drones:
            start, goal = random_cell(), random_cell()
            if start in reserved or goal in reserved or start in used or goal in used or start == goal:
                continue
            used |= {start, goal}
            self._starts[f"d{len(self._drones) + 1}"] = start
            self._drones.append(_Drone(id=f"d{len(self._drones) + 1}", cell=start, goal=goal, fuel=capacity,
                                       fuel_history=[capacity]))
        self.step = 0
        self.paused = False
        self.commands: list[tuple[object, ...]] = []
        """Every operator command received, in order: ("pause",), ("reassign_goal", id, cell), ..."""
        self.events: list[EventRecord] = []
        self._listeners: list[tuple[Callable[[EventRecord], None],
                                    Callable[[FleetSnapshot], None] | None]] = []
        self._shutdown: bool | None = None
        self.snapshots_published = 0

    # --- the controller API --------------------------------------------------------------------------------

    def add_listener(self, on_event: Callable[[EventRecord], None],
                     on_snapshot: Callable[[FleetSnapshot], None] | None = None) -> None:
        self._listeners.append((on_event, on_snapshot))

    async def run(self) -> FakeReport:
        self._emit("plan", None, f"planned {len(self._drones)} drones")
        while self._shutdown is None and not self.finished:
            if self.step_interval_s is None:
                await asyncio.sleep(0.01)
                continue
            await asyncio.sleep(self.step_interval_s)
            if not self.paused:
                self.advance()
        arrived = all(d.state == "landed" for d in self._drones)
        return FakeReport(exit_code=0 if arrived and self._shutdown is None else 1, steps=self.step)

    @property
    def finished(self) -> bool:
        return all(d.state in ("landed", "parked") for d in self._drones)

    def snapshot(self) -> FleetSnapshot:
        views = []
        for d in self._drones:
            route = () if d.state == "landed" else straight_route(d.cell, d.goal)
            views.append(DroneView(
                id=d.id, state="holding" if self.paused and d.state == "flying" else d.state,
                cell=None if d.state == "landed" else d.cell, goal=d.goal, fuel=d.fuel,
                fuel_capacity=self.capacity, next_waypoint=route[0] if route else None,
                eta_steps=len(route) if d.state != "landed" else None, replans=d.replans, link_up=d.link_up,
                route=route, fuel_history=tuple(d.fuel_history[-60:]),
                last_telemetry=f"step {self.step} pos {d.cell} fuel {d.fuel:.1f}"))
        airspace = AirspaceView(
            size=self.size, obstacles=self.obstacles, stations=self.stations, safe_zones=self.safe_zones,
            closed=self.storm, turbulence=self.turbulence,
            traffic=(("N123AB", Cell(min(self.step, self.size[0] - 1), 25, 10)),), wind=self.wind)
        up = sum(d.link_up for d in self._drones)
        return FleetSnapshot(mission=self.name, step=self.step, mission_time_s=float(self.step),
                             wind_epoch=self.step // 5,
                             links_up=up, links_total=len(self._drones), paused=self.paused,
                             finished=self.finished, drones=tuple(views), airspace=airspace)

    def pause(self) -> None:
        self.commands.append(("pause",))
        self.paused = True

    def resume(self) -> None:
        self.commands.append(("resume",))
        self.paused = False

    def replan_all(self) -> None:
        self.commands.append(("replan_all",))
        for d in self._drones:
            if d.state == "flying":
                d.replans += 1
                self._emit("replan", d.id, "operator asked to replan all")
        self._publish()

    def reassign_goal(self, drone_id: str, goal: Cell) -> str | None:
        self.commands.append(("reassign_goal", drone_id, goal))
        drone = next((d for d in self._drones if d.id == drone_id), None)
        if drone is None:
            return f"unknown drone {drone_id}"
        if not all(0 <= c < s for c, s in zip(goal, self.size, strict=True)):
            return "outside the grid"
        if goal in self.obstacles:
            return "obstacle"
        drone.goal = Cell(*goal)
        drone.replans += 1
        self._emit("replan", drone_id, f"goal reassigned to {goal} by the operator")
        self._publish()
        return None

    def land(self, drone_id: str) -> None:
        self.commands.append(("land", drone_id))
        for d in self._drones:
            if d.id == drone_id and d.state == "flying":
                d.state = "landing"
        self._publish()

    def shutdown(self, land_all: bool) -> None:
        self.commands.append(("shutdown", land_all))
        self._shutdown = land_all
        if land_all:
            for d in self._drones:
                if d.state != "landed":
                    d.state = "landed"

    # --- the toy flight ------------------------------------------------------------------------------------

    def advance(self, steps: int = 1) -> None:
        """Fly every drone one cell along its straight route, ``steps`` times."""
        for _ in range(steps):
            self.step += 1
            for d in self._drones:
                if d.state == "landing":
                    d.state = "landed"
                    self._emit("arrival", d.id, "landed on operator command")
                    continue
                if d.state != "flying":
                    continue
                route = straight_route(d.cell, d.goal)
                d.cell = route[0]
                d.fuel -= 1.0
                if d.fuel < 5:
                    d.fuel = self.capacity
                    self._emit("refuel", d.id, "refuelled")
                d.fuel_history.append(d.fuel)
                if d.cell == d.goal and self.endless:
                    d.goal, self._starts[d.id] = self._starts[d.id], d.goal
                elif d.cell == d.goal:
                    d.state = "landed"
                    self._emit("arrival", d.id, f"arrived at {d.goal}")
            self._publish()
            self._publish()  # the real controller may publish more than once per step; the app must coalesce

    def set_link(self, drone_id: str, up: bool) -> None:
        for d in self._drones:
            if d.id == drone_id:
                d.link_up = up
                kind = "link-restored" if up else "link-lost"
                self._emit(kind, drone_id, "link " + ("up" if up else "lost"))
        self._publish()

    def drone(self, drone_id: str) -> _Drone:
        return next(d for d in self._drones if d.id == drone_id)

    def _emit(self, kind: str, drone: str | None, message: str) -> None:
        event = EventRecord(step=self.step, kind=kind, drone=drone, message=message)
        self.events.append(event)
        for on_event, _ in self._listeners:
            on_event(event)

    def _publish(self) -> None:
        snapshot = self.snapshot()
        self.snapshots_published += 1
        for _, on_snapshot in self._listeners:
            if on_snapshot is not None:
                on_snapshot(snapshot)


def with_drone(snapshot: FleetSnapshot, drone_id: str, **changes: object) -> FleetSnapshot:
    """A copy of a snapshot with one drone's view changed (for widget tests)."""
    drones = tuple(replace(d, **changes) if d.id == drone_id else d for d in snapshot.drones)  # type: ignore[arg-type]
    return replace(snapshot, drones=drones)
