"""The true world: the mission's world with every event applied at its mission step."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

from planner.missionfile.model import DroneSpec, Event, Mission, Traffic
from planner.world.grid import Closure, World
from planner.world.types import Cell
from planner.world.wind import WindEpoch


def event_summary(event: Event) -> str:
    """A short human text for an event (fits the 50 characters of a STATUSTEXT with its prefix)."""
    if event.kind == "storm":
        until = "" if event.to_step is None else f"-{event.to_step}"
        return f"storm step {event.step}{until} {len(event.cells)} cells"
    if event.kind == "obstacle":
        return f"obstacle step {event.step} {len(event.cells)} cells"
    if event.kind == "wind":
        return f"wind step {event.step}"
    if event.kind == "traffic" and event.traffic is not None:
        return f"traffic {event.traffic.ident} step {event.step}"
    if event.kind == "goal" and event.goal is not None:
        g = event.goal
        return f"goal {event.drone} {g[0]},{g[1]},{g[2]} step {event.step}"
    return f"{event.kind} step {event.step}"


@dataclass(frozen=True)
class TrafficPosition:
    """Where a traffic aircraft is at one mission step."""

    traffic: Traffic
    cell: Cell


class TrueWorld:
    """The world as it really is, indexed by mission step (negative steps: before launch, nothing happened).

    Storms and new obstacles become closures of one World, wind events become epochs of its schedule, so
    the planner's transition function sees the truth simply by being asked at the right step.
    """

    def __init__(self, mission: Mission) -> None:
        world = mission.world
        for event in sorted(mission.events, key=lambda e: e.step):
            if event.kind == "storm" and event.cells:
                world = world.with_closure(
                    Closure(event.step, event.to_step, frozenset(event.cells), "storm")
                )
            elif event.kind == "obstacle" and event.cells:
                world = world.with_closure(Closure(event.step, None, frozenset(event.cells), "obstacle"))
            elif event.kind == "wind" and event.wind is not None:
                # The event's step is authoritative: the field is in force from T0 + event.step.
                world = world.with_wind(world.wind.with_epoch(WindEpoch(event.step, event.wind.field)))
        self.world: World = world
        self.mission = mission
        self.events: tuple[Event, ...] = tuple(sorted(mission.events, key=lambda e: e.step))
        self.traffic: tuple[Traffic, ...] = tuple(
            e.traffic for e in self.events if e.kind == "traffic" and e.traffic is not None
        )
        self._goal_events: dict[str, list[Event]] = {}
        for event in self.events:
            if event.kind == "goal" and event.drone is not None and event.goal is not None:
                self._goal_events.setdefault(event.drone, []).append(event)

    def goal_of(self, drone: DroneSpec, step: int) -> Cell:
        """The drone's goal in force at mission ``step`` (goal events reassign it)."""
        goal = drone.goal
        for event in self._goal_events.get(drone.id, ()):
            if event.step <= step and event.goal is not None:
                goal = Cell(*event.goal)
        return goal

    def traffic_at(self, step: int) -> list[TrafficPosition]:
        """The traffic aircraft inside the grid at mission ``step``."""
        result = []
        for traffic in self.traffic:
            cell = traffic.cell_at(step)
            if cell is not None and self.world.in_bounds(cell):
                result.append(TrafficPosition(traffic, cell))
        return result

    def events_at(self, step: int, *, known: bool = False) -> Sequence[Event]:
        """Events that take effect at ``step`` (or, with ``known``, announced events learnt at ``step``)."""
        if known:
            return [e for e in self.events if e.announced and e.known_step == step]
        return [e for e in self.events if e.step == step]
