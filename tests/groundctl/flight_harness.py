"""The flight core with no shell: a fake clock, fake links, and every action it returns recorded.

The rules are driven by feeding state and calling the core's event handlers (a step, a telemetry message, an
outcome); what comes out is the list of actions the shell would carry out, written as effects (``hold d1``,
``land d1``, ``resume d1``, ``upload d1``, ``rescue d1``, ``wake in 1 s``), the replans asked (a drone's
``deviation``) and the event-log lines. Nothing waits: a test runs in milliseconds.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from groundctl.core_state import CoreState
from groundctl.deviation import GridDeviation
from groundctl.drone_life import Phase
from groundctl.fleet_state import EventRecord
from groundctl.flight_actions import Action, Hold, Land, Rearm, Rescue, Resume, SetModes, UploadRoute, WakeReplanner
from groundctl.flight_core import FlightCore
from groundctl.telemetry import VehicleTelemetry
from groundctl.tracking import DroneTrack
from groundctl.vehicle_runtime import DroneRuntime
from planner.missionfile.model import DroneSpec, Mission, RunOptions
from planner.world.grid import Closure, FuelParams, World
from planner.world.route import Route, RouteStep
from planner.world.types import Cell

SIZE = (12, 6, 3)


@dataclass
class FakeTime:
    """The ground station's monotonic clock, moved by hand."""

    now_s: float = 100.0

    def __call__(self) -> float:
        return self.now_s


@dataclass
class StepClock:
    """A mission clock standing at ``at`` (a `groundctl.missionclock.MissionClock`)."""

    at: int = 0

    def observe(self, time_boot_ms: int) -> None:
        return None

    def known(self) -> bool:
        return True

    def time_s(self) -> float:
        return float(self.at)

    def step(self) -> int:
        return self.at

    def step_of(self, time_boot_ms: int | None) -> int:
        return self.at


@dataclass
class Flight:
    """The core under test and what it asked for."""

    core: FlightCore
    clock: StepClock
    time: FakeTime
    effects: list[str] = field(default_factory=list)
    events: list[EventRecord] = field(default_factory=list)

    @property
    def state(self) -> CoreState:
        return self.core.state

    def drone(self, drone_id: str) -> DroneRuntime:
        return self.core.state.drones[drone_id]

    def run(self, actions: list[Action]) -> None:
        """Record what the shell would do: event-log lines in ``events``, everything else in ``effects``."""
        for action in actions:
            if isinstance(action, EventRecord):
                self.events.append(action)
            elif isinstance(action, WakeReplanner):
                if action.after_s > 0:
                    self.effects.append(f"wake in {action.after_s:g} s")
            elif isinstance(action, SetModes):
                self.effects.append(f"{action.what} {' '.join(action.drones)}")
            else:
                verb = {Hold: "hold", Resume: "resume", Land: "land", UploadRoute: "upload", Rearm: "re-arm",
                        Rescue: "rescue"}[type(action)]
                self.effects.append(f"{verb} {action.drone}")

    def step(self, step: int) -> None:
        """Mission step ``step`` begins: the core's tick (drones, airspace, safety rules)."""
        self.clock.at = step
        self.run(self.core.tick(step))

    def kinds(self, drone_id: str | None = None) -> list[str]:
        return [e.kind for e in self.events if drone_id is None or e.drone == drone_id]

    def replan_asked(self, drone_id: str) -> RouteStep | None:
        drone = self.drone(drone_id)
        return drone.deviation if not drone.deviation_sent else None


@dataclass
class FakeLink:
    """What the controller reads of a `groundctl.link.VehicleLink`; a test turns ``is_up`` off and on."""

    name: str
    is_up: bool = True
    last_error: str | None = None

    @property
    def state(self) -> str:
        return "up" if self.is_up else "lost"


def straight(start_step: int, cells: list[tuple[int, int, int]], fuel: float = 40.0) -> Route:
    """A route through ``cells``, one per step, burning one unit a step."""
    return Route(tuple(RouteStep(start_step + i, Cell(*c), fuel - i, None if i == 0 else (1, 0, 0), (0, 0, 0),
                                 0.0 if i == 0 else 1.0) for i, c in enumerate(cells)))


def world(closures: tuple[Closure, ...] = (), stations: frozenset[Cell] = frozenset()) -> World:
    return World(size=SIZE, blocked=np.zeros(SIZE, dtype=bool), closures=closures, stations=stations,
                 fuel=FuelParams(capacity=40.0))


def flight(routes: dict[str, Route], the_world: World | None = None, *, command_ms: float = 100.0,
           replanner: bool = True) -> Flight:
    """Drones flying ``routes`` (state FLYING, route confirmed on board, link up) in ``the_world``.

    ``command_ms``: the measured mode-command round trip (at 1 step/s, 100 ms is a tenth of a step).
    ``replanner``: a replanner process serves the flight (answering, no job running), with a last plan.
    """
    w = the_world or world()
    specs = tuple(DroneSpec(d, r.start.cell, r.end.cell) for d, r in routes.items())
    mission = Mission("<test>", "rules", w, specs, (), RunOptions(step_s=1.0, rate=1.0))
    clock, fake_time = StepClock(), FakeTime()
    core = FlightCore(mission, rate=1.0, lead_steps=mission.options.lead_steps, clock=clock, wall=fake_time,
                      deviation=GridDeviation())
    result = Flight(core, clock, fake_time)
    core.state.command_latency_ms = [command_ms]
    core.state.has_replanner = replanner
    core.state.last_plan = object() if replanner else None  # type: ignore[assignment]
    for drone_id, route in routes.items():
        spec = next(s for s in specs if s.id == drone_id)
        link = FakeLink(f"fake:{drone_id}")
        drone = DroneRuntime(spec, link, VehicleTelemetry(fake_time), spec.goal, DroneTrack(drone_id))  # type: ignore[arg-type]
        for phase in (Phase.READY, Phase.UPLOADING, Phase.TAKEOFF, Phase.FLYING):
            drone.life.to(phase)
        drone.route = drone.flying = route
        drone.was_airborne = True
        core.state.drones[drone_id] = drone
    return result


def seen(f: Flight, drone_id: str, step: int, cell: tuple[int, int, int], fuel: float | None = None) -> None:
    """Telemetry saw ``drone_id`` at ``cell`` at ``step`` (and with ``fuel``), as the position handler records it."""
    drone = f.drone(drone_id)
    drone.track.record(step, Cell(*cell), fuel)
