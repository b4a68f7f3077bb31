"""FleetStatusTable: one row per drone; a row is re-rendered only when one of its cells changed.

Textual's DataTable drops its whole render cache on every ``update_cell``, so with 100 drones changing
every step it re-rendered every visible row each frame (measured: 61 ms a frame, up to 270 ms, on the
shared 2-core machine; see docs/tui.md). This Line-API table keeps one Strip per row instead.
"""

from __future__ import annotations

from rich.cells import set_cell_size
from rich.segment import Segment
from rich.style import Style
from textual import events
from textual.binding import Binding
from textual.geometry import Size
from textual.reactive import reactive
from textual.scroll_view import ScrollView
from textual.strip import Strip

from groundctl.fleet_state import DroneView, FleetSnapshot
from groundctl.printable import printable
from groundctl.tui.format import fmt_cell, fmt_eta, fmt_fuel, fuel_bar, fuel_style, link_text, state_style
from groundctl.tui.messages import DroneSelected

COLUMNS: tuple[tuple[str, str, int], ...] = (
    ("id", "id", 6),
    ("state", "state", 10),
    ("cell", "cell", 9),
    ("goal", "goal", 9),
    ("fuel", "fuel", 13),
    ("next", "next wp", 9),
    ("eta", "ETA", 4),
    ("replans", "rpl", 3),
    ("link", "link", 4),
)
"""(key, label, width) of each column."""

COLUMN_KEYS = tuple(key for key, _, _ in COLUMNS)
FUEL_BAR_CHARS = 8
GAP = " "

Part = tuple[str, str]
"""A run of text and its Rich style."""
RowParts = tuple[tuple[Part, ...], ...]
"""A row: for each column, its styled parts."""

STYLE_HEADER = "bold"
STYLE_CURSOR = "bold on #2f4f7f"
STYLE_ZEBRA = "on #1c1c1c"


def row_parts(drone: DroneView) -> RowParts:
    """The styled text of each column of one drone's row (compared between frames to find changes)."""
    bar = fuel_bar(drone.fuel, drone.fuel_capacity, FUEL_BAR_CHARS)
    fuel = ((bar, fuel_style(drone.fuel, drone.fuel_capacity)), (f" {fmt_fuel(drone.fuel):>4}", ""))
    return (
        ((printable(drone.id), "bold"),),
        ((drone.state, state_style(drone.state)),),
        ((fmt_cell(drone.cell), ""),),
        ((fmt_cell(drone.goal), ""),),
        fuel,
        ((fmt_cell(drone.next_waypoint), ""),),
        ((f"{fmt_eta(drone.eta_steps):>4}", ""),),
        ((f"{drone.replans:>3}", ""),),
        ((link_text(drone.link_up), "green" if drone.link_up else "bold red"),),
    )


def header_parts() -> RowParts:
    return tuple(((label, STYLE_HEADER),) for _, label, _ in COLUMNS)


class FleetStatusTable(ScrollView, can_focus=True):
    """The fleet at a glance. Up/Down/PgUp/PgDn/Home/End or a click move the cursor, which selects a drone."""

    DEFAULT_CSS = """
    FleetStatusTable {
        scrollbar-size: 1 1;
    }
    """

    BINDINGS = [
        Binding("up", "cursor(-1)", "Up", show=False),
        Binding("down", "cursor(1)", "Down", show=False),
        Binding("pageup", "page(-1)", "Page up", show=False),
        Binding("pagedown", "page(1)", "Page down", show=False),
        Binding("home", "cursor(-100000)", "First", show=False),
        Binding("end", "cursor(100000)", "Last", show=False),
    ]

    cursor_row: reactive[int] = reactive(0)
    """Index of the highlighted row (the selected drone)."""

    def __init__(self, *, name: str | None = None, id: str | None = None, classes: str | None = None) -> None:
        super().__init__(name=name, id=id, classes=classes)
        self._ids: list[str] = []
        self._index: dict[str, int] = {}
        self._parts: dict[str, RowParts] = {}
        self._strips: dict[tuple[str, bool], Strip] = {}
        self._styles: dict[str, Style] = {}
        self._header: Strip | None = None
        self.rows_rendered = 0
        """Row strips built so far (a changed row costs one; an unchanged one costs nothing)."""

    @property
    def row_count(self) -> int:
        return len(self._ids)

    @property
    def width_chars(self) -> int:
        return sum(width for _, _, width in COLUMNS) + len(GAP) * len(COLUMNS)

    # --- data in -------------------------------------------------------------------------------------------

    def show(self, snapshot: FleetSnapshot) -> int:
        """Bring the rows up to date with a snapshot.

        Returns:
            How many rows changed (a new row counts as changed).
        """
        changed = 0
        added = False
        for drone in snapshot.drones:
            parts = row_parts(drone)
            if self._parts.get(drone.id) == parts:
                continue
            changed += 1
            if drone.id not in self._index:
                self._index[drone.id] = len(self._ids)
                self._ids.append(drone.id)
                added = True
            self._parts[drone.id] = parts
            self._strips.pop((drone.id, False), None)
            self._strips.pop((drone.id, True), None)
            if not added:
                self.refresh_line(self._index[drone.id] + 1)
        if added:
            self.virtual_size = Size(self.width_chars, len(self._ids) + 1)
            self.refresh()
        return changed

    def cell_text(self, drone_id: str, column: str) -> str:
        """The plain text shown in one cell (for tests)."""
        return "".join(text for text, _ in self._parts[drone_id][COLUMN_KEYS.index(column)])

    def select_drone(self, drone_id: str) -> None:
        """Move the cursor to a drone's row (no DroneSelected is posted: the caller already knows)."""
        row = self._index.get(drone_id)
        if row is not None and row != self.cursor_row:
            self.set_reactive(FleetStatusTable.cursor_row, row)
            self._cursor_moved()

    # --- cursor --------------------------------------------------------------------------------------------

    def validate_cursor_row(self, row: int) -> int:
        return max(0, min(len(self._ids) - 1, row))

    def watch_cursor_row(self, old: int, new: int) -> None:
        self._cursor_moved(old)
        if 0 <= new < len(self._ids):
            self.post_message(DroneSelected(self._ids[new]))

    def _cursor_moved(self, old: int | None = None) -> None:
        if old is not None:
            self.refresh_line(old + 1)
        self.refresh_line(self.cursor_row + 1)
        # Keep the cursor's row in view below the fixed header line.
        visible = max(1, self.scrollable_content_region.height - 1)
        if self.cursor_row < self.scroll_y:
            self.scroll_to(y=self.cursor_row, animate=False)
        elif self.cursor_row >= self.scroll_y + visible:
            self.scroll_to(y=self.cursor_row - visible + 1, animate=False)

    def action_cursor(self, delta: int) -> None:
        self.cursor_row = self.cursor_row + delta

    def action_page(self, direction: int) -> None:
        self.cursor_row = self.cursor_row + direction * max(1, self.scrollable_content_region.height - 2)

    def on_click(self, event: events.Click) -> None:
        offset = event.get_content_offset(self)
        if offset is None or offset.y == 0:
            return
        row = int(self.scroll_y) + offset.y - 1
        if 0 <= row < len(self._ids):
            self.cursor_row = row

    # --- drawing -------------------------------------------------------------------------------------------

    def _style(self, spec: str) -> Style:
        style = self._styles.get(spec)
        if style is None:
            style = self._styles[spec] = Style.parse(spec) if spec else Style()
        return style

    def _render_parts(self, parts: RowParts, row_style: str) -> Strip:
        base = self._style(row_style)
        segments: list[Segment] = []
        for (_, _, width), column in zip(COLUMNS, parts, strict=True):
            used = 0
            for text, spec in column:
                text = set_cell_size(text, max(0, width - used)) if used + len(text) > width else text
                segments.append(Segment(text, base + self._style(spec)))
                used += len(text)
            segments.append(Segment(" " * (width - used) + GAP, base))
        return Strip(segments, self.width_chars)

    def _row_strip(self, row: int) -> Strip:
        drone_id = self._ids[row]
        cursor = row == self.cursor_row
        key = (drone_id, cursor)
        strip = self._strips.get(key)
        if strip is None:
            style = STYLE_CURSOR if cursor else (STYLE_ZEBRA if row % 2 else "")
            strip = self._strips[key] = self._render_parts(self._parts[drone_id], style)
            self.rows_rendered += 1
        return strip

    def render_line(self, y: int) -> Strip:
        scroll_x, scroll_y = self.scroll_offset
        width = self.scrollable_content_region.width
        base = self.rich_style
        if y == 0:
            if self._header is None:
                self._header = self._render_parts(header_parts(), "")
            strip = self._header
        else:
            row = scroll_y + y - 1
            if row >= len(self._ids):
                return Strip.blank(width, base)
            strip = self._row_strip(row)
        return strip.crop_extend(scroll_x, scroll_x + width, base).apply_style(base)
