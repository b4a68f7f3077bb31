"""The operator commands and front-end hooks of the flight controller (a mixin of FleetController).

Implements groundctl.fleet_state.OperatorCommands; the state lives in groundctl.controller.FleetController.
"""

from __future__ import annotations

from collections.abc import Callable

from groundctl import commands
from groundctl import fleet_links as links
from groundctl.controller_host import ControllerMixin
from groundctl.drone_life import Phase
from groundctl.fleet_state import EventRecord, FleetSnapshot
from planner.replan.changes import GoalChange, ReplanAll
from planner.world.types import Cell


class OperatorMixin(ControllerMixin):
    """Listeners, snapshots and the operator's commands."""

    # --- front-end API ---------------------------------------------------------------------------------

    def add_listener(self, on_event: Callable[[EventRecord], None],
                     on_snapshot: Callable[[FleetSnapshot], None] | None = None) -> None:
        self._event_listeners.append(on_event)
        self.events.add_listener(on_event)
        if on_snapshot is not None:
            self._snapshot_listeners.append(on_snapshot)

    def snapshot(self) -> FleetSnapshot:
        from groundctl.vehicle_runtime import make_snapshot
        return make_snapshot(self)

    def pause(self) -> None:
        self.paused = True
        self._spawn(self._all(lambda d: links.set_mode(d, "LOITER")), "pause")
        self._emit("operator", None, "pause: every drone holds (LOITER)")

    def resume(self) -> None:
        # They held while paused and are behind their plans now: back in AUTO, the deviation check (paused
        # meanwhile) sees it at once and replans each from where it really is, with the usual prediction.
        self.paused = False
        # A drone the safety rules hold before a closure stays held: its own route from the hold resumes it.
        self._spawn(self._all(lambda d: links.set_mode(d, "AUTO") if d.state != "holding" else _noop()), "resume")
        self._emit("operator", None, "resume: AUTO again; drones are replanned from where they are")
        self.wake_replanner()

    def replan_all(self) -> None:
        if self.replanner is None:
            self._emit("error", None, "replan all: no replanner in this flight")
            return
        self._changes.append(("operator", ReplanAll(), "operator asked to replan all"))
        self.wake_replanner()

    def reassign_goal(self, drone_id: str, goal: Cell) -> str | None:
        drone = self.drones.get(drone_id)
        if drone is None:
            return f"unknown drone {drone_id!r}"
        if not self.world.in_bounds(goal):
            return f"goal {tuple(goal)} is outside the {'x'.join(map(str, self.world.size))} grid"
        if not self.airspace.world.is_open(Cell(*goal), max(self.step, 0)):
            return f"goal {tuple(goal)} is an obstacle or closed"
        if drone.ended:
            return f"{drone_id} has already {drone.state}"
        if self.replanner is None:
            return "no replanner in this flight"
        self._changes.append(("goal", GoalChange(drone_id, Cell(*goal)), f"operator: goal {tuple(goal)}"))
        self.wake_replanner()
        return None

    def land(self, drone_id: str) -> None:
        self.land_now(drone_id, "operator", "land now")

    def land_now(self, drone_id: str, kind: str, why: str) -> None:
        """Send LAND to one drone; ``kind`` and ``why`` are the event-log line (operator or a safety rule)."""
        drone = self.drones.get(drone_id)
        if drone is not None:
            self._spawn(commands.land(drone.link), f"land {drone_id}")
            if drone.life.airborne:
                drone.life.to(Phase.LANDING)
            self._emit(kind, drone_id, why)

    def shutdown(self, land_all: bool) -> None:
        self._land_all = land_all
        self._message = "shut down by the operator" + (" (landing every drone)" if land_all else "")
        self._stop.set()


async def _noop() -> None:
    return None
