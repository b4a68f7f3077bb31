"""Cross-widget messages of the terminal UI (dataclasses; the high-rate ones coalesce)."""

from __future__ import annotations

from dataclasses import dataclass

from textual.message import Message

from groundctl.fleet_state import EventRecord, FleetSnapshot


@dataclass
class SnapshotArrived(Message, bubble=False):
    """A newer picture of the fleet: posted by the app to the main screen at most at its refresh rate."""

    snapshot: FleetSnapshot

    def can_replace(self, message: Message) -> bool:
        # Only the newest snapshot matters: an older one still queued is dropped unrendered, so a slow frame
        # never builds a backlog of telemetry behind it.
        return isinstance(message, SnapshotArrived)


@dataclass
class EventsArrived(Message, bubble=False):
    """Event-log lines received since the last refresh (never coalesced: every event is shown)."""

    events: tuple[EventRecord, ...]


@dataclass
class DroneSelected(Message):
    """The operator picked a drone (table row or map click)."""

    drone_id: str

    def can_replace(self, message: Message) -> bool:
        # A burst of cursor moves selects only the last drone.
        return isinstance(message, DroneSelected)
