"""EventLog: the flight's events (replans with reasons, conflicts, deviations, refuels, arrivals, links)."""

from __future__ import annotations

from collections.abc import Iterable

from rich.text import Text
from textual.widgets import RichLog

from groundctl.fleet_state import EventRecord
from groundctl.tui.format import event_style, fmt_event

MAX_LINES = 2000
"""Older lines scroll away; events.jsonl keeps them all."""


class EventLog(RichLog):
    """A scrolling log, newest line at the bottom."""

    def __init__(self, *, name: str | None = None, id: str | None = None, classes: str | None = None) -> None:
        super().__init__(name=name, id=id, classes=classes, max_lines=MAX_LINES, wrap=False, markup=False,
                         auto_scroll=True)
        self.count = 0
        """Events written so far (tests and the benchmark read it)."""
        self.kinds: dict[str, int] = {}
        """How many events of each kind were written."""

    def add(self, events: Iterable[EventRecord]) -> None:
        """Append events, each on one coloured line."""
        for event in events:
            self.write(Text(fmt_event(event), style=event_style(event.kind)))
            self.count += 1
            self.kinds[event.kind] = self.kinds.get(event.kind, 0) + 1

    def note(self, message: str, kind: str = "operator", step: int = 0) -> None:
        """Log something the UI itself did (operator commands and their results)."""
        self.add([EventRecord(step=step, kind=kind, drone=None, message=message)])
