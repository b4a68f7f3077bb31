"""EventLog: the flight's events (replans with reasons, conflicts, deviations, refuels, arrivals, links).

Not a RichLog: RichLog grows its virtual size with every line, and each change of virtual size asks for a
full layout of the screen (measured: about 60 ms a frame with 100 drones, see docs/tui.md). This log
keeps a bounded list of pre-rendered lines and only repaints itself.
"""

from __future__ import annotations

from collections import deque
from collections.abc import Iterable

from rich.segment import Segment
from rich.style import Style
from textual import events
from textual.binding import Binding
from textual.reactive import reactive
from textual.strip import Strip
from textual.widget import Widget

from groundctl.fleet_state import EventRecord
from groundctl.tui.format import event_style, fmt_event

MAX_LINES = 2000
"""Older lines are dropped from the screen; events.jsonl keeps them all."""


class EventLog(Widget, can_focus=True):
    """The newest events at the bottom; Up/Down/PgUp/PgDn (or the wheel) look back, End follows again."""

    BINDINGS = [
        Binding("up", "back(1)", "Older", show=False),
        Binding("down", "back(-1)", "Newer", show=False),
        Binding("pageup", "page(1)", "Page up", show=False),
        Binding("pagedown", "page(-1)", "Page down", show=False),
        Binding("end", "follow", "Follow", show=False),
    ]

    back: reactive[int] = reactive(0)
    """How many lines the view is scrolled back from the newest (0: follow new events)."""

    def __init__(self, *, name: str | None = None, id: str | None = None, classes: str | None = None) -> None:
        super().__init__(name=name, id=id, classes=classes)
        self._lines: deque[Strip] = deque(maxlen=MAX_LINES)
        self._styles: dict[str, Style] = {}
        self.count = 0
        """Events written so far (tests and the benchmark read it)."""
        self.kinds: dict[str, int] = {}
        """How many events of each kind were written."""

    def add(self, events_in: Iterable[EventRecord]) -> None:
        """Append events, each on one coloured line."""
        for event in events_in:
            spec = event_style(event.kind)
            style = self._styles.get(spec)
            if style is None:
                style = self._styles[spec] = Style.parse(spec) if spec else Style()
            text = fmt_event(event)
            self._lines.append(Strip([Segment(text, style)], len(text)))
            self.count += 1
            self.kinds[event.kind] = self.kinds.get(event.kind, 0) + 1
            if self.back:
                # Looking back: keep the same lines in view while new ones arrive below.
                self.set_reactive(EventLog.back, min(self.back + 1, len(self._lines) - 1))
        self.refresh()

    def clear(self) -> None:
        """Forget every line (a replay seeking back shows the log as it was then)."""
        self._lines.clear()
        self.count = 0
        self.kinds = {}
        self.set_reactive(EventLog.back, 0)
        self.refresh()

    def note(self, message: str, kind: str = "operator", step: int = 0) -> None:
        """Log something the UI itself did (operator commands and their results)."""
        self.add([EventRecord(step=step, kind=kind, drone=None, message=message)])

    def lines_text(self) -> list[str]:
        """The plain text of every line kept (for tests)."""
        return ["".join(segment.text for segment in strip) for strip in self._lines]

    def validate_back(self, back: int) -> int:
        return max(0, min(back, max(0, len(self._lines) - self.size.height)))

    def watch_back(self) -> None:
        self.refresh()

    def action_back(self, lines: int) -> None:
        self.back += lines

    def action_page(self, direction: int) -> None:
        self.back += direction * max(1, self.size.height - 1)

    def action_follow(self) -> None:
        self.back = 0

    def on_mouse_scroll_up(self, event: events.MouseScrollUp) -> None:
        event.stop()
        self.back += 3

    def on_mouse_scroll_down(self, event: events.MouseScrollDown) -> None:
        event.stop()
        self.back -= 3

    def render_line(self, y: int) -> Strip:
        width, height = self.size
        base = self.rich_style
        # Filled from the top; once full, the last screen line shows the newest line not scrolled past.
        end = len(self._lines) - self.back
        index = max(0, end - height) + y
        if index >= end:
            return Strip.blank(width, base)
        return self._lines[index].crop_extend(0, width, base).apply_style(base)
