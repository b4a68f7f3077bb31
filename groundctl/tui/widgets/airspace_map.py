"""AirspaceMap: the grid seen as a slice or a projection, with pads, storms, traffic and the fleet."""

from __future__ import annotations

import time
from collections import deque

from rich.segment import Segment
from rich.style import Style
from textual import events
from textual.geometry import Size
from textual.reactive import reactive
from textual.scroll_view import ScrollView
from textual.strip import Strip

from groundctl.fleet_state import FleetSnapshot
from groundctl.tui.messages import DroneSelected
from groundctl.tui.widgets.map_raster import (
    CELL_CHARS,
    LEGEND,
    VIEWS,
    MapRaster,
    drone_at,
    rasterize,
    screen_to_cell,
    view_shape,
    view_title,
)


class AirspaceMap(ScrollView):
    """A Line-API map: one Strip per grid row, rebuilt only when the snapshot or a view setting changes."""

    DEFAULT_CSS = """
    AirspaceMap {
        scrollbar-size: 1 1;
    }
    """

    altitude: reactive[int] = reactive(0)
    """The z of the slice (and the level drones are judged "in" for the projections)."""
    view: reactive[str] = reactive("slice")
    """One of map_raster.VIEWS."""
    show_wind: reactive[bool] = reactive(False)
    """Draw wind arrows on free cells of the slice."""
    selected: reactive[str | None] = reactive(None)
    """Id of the highlighted drone, whose route and goal are drawn."""

    def __init__(self, *, name: str | None = None, id: str | None = None, classes: str | None = None) -> None:
        super().__init__(name=name, id=id, classes=classes)
        self._snapshot: FleetSnapshot | None = None
        self._strips: list[Strip] | None = None
        self._styles: dict[str, Style] = {}
        self.rendered_key: tuple[int, str, bool, str | None, int] | None = None
        """(altitude, view, show_wind, selected, step) of the last strips drawn: lets a benchmark see
        when a key press has reached the screen."""
        self._served: tuple[int, str, bool, str | None] | None = None
        self.render_log: deque[tuple[tuple[int, str, bool, str | None], float]] = deque(maxlen=64)
        """(altitude, view, show_wind, selected) and time.perf_counter() of each frame in which the compositor
        first drew lines for new settings: the latency benchmark finds the frame that reflects a key here."""
        self._rows: tuple[tuple[tuple[str, str], ...], ...] = ()

    # --- data in -------------------------------------------------------------------------------------------

    def show(self, snapshot: FleetSnapshot) -> None:
        """Draw a newer snapshot (called at the app's refresh rate, never per telemetry message)."""
        first = self._snapshot is None or self._snapshot.airspace.size != snapshot.airspace.size
        self._snapshot = snapshot
        if first:
            self.altitude = min(self.altitude, snapshot.airspace.size[2] - 1)
            self._resize()
            self._invalidate()
            return
        if self._strips is None:
            self.refresh()
            return
        # Same view, newer data: repaint only the rows that changed (a few drones move per slice), which
        # keeps the compositor's work per frame small with 100 drones.
        old_rows = self._rows
        strips = self._build()
        for y, row in enumerate(self._rows):
            if y >= len(old_rows) or old_rows[y] != row:
                self.refresh_line(y)
        self._strips = strips

    @property
    def snapshot(self) -> FleetSnapshot | None:
        return self._snapshot

    @property
    def max_altitude(self) -> int:
        return 0 if self._snapshot is None else self._snapshot.airspace.size[2] - 1

    # --- watchers ------------------------------------------------------------------------------------------

    def validate_altitude(self, altitude: int) -> int:
        return max(0, min(self.max_altitude, altitude))

    def validate_view(self, view: str) -> str:
        if view not in VIEWS:
            raise ValueError(f"unknown map view {view!r}")
        return view

    def watch_altitude(self) -> None:
        self._invalidate()

    def watch_view(self) -> None:
        self._resize()
        self._invalidate()

    def watch_show_wind(self) -> None:
        self._invalidate()

    def watch_selected(self) -> None:
        self._invalidate()

    # --- drawing -------------------------------------------------------------------------------------------

    def _invalidate(self) -> None:
        self._strips = None
        if self._snapshot is not None:
            title = view_title(self.view, self.altitude, self._snapshot.airspace.size)
            # Setting a border title repaints the border: only when it really changed.
            if self.border_title != title:
                self.border_title = title
            if self.border_subtitle != LEGEND:
                self.border_subtitle = LEGEND
        self.refresh()

    def _resize(self) -> None:
        if self._snapshot is None:
            return
        cols, rows = view_shape(self.view, self._snapshot.airspace.size)
        self.virtual_size = Size(cols * CELL_CHARS, rows)

    def _style(self, spec: str) -> Style:
        style = self._styles.get(spec)
        if style is None:
            style = self._styles[spec] = Style.parse(spec) if spec else Style()
        return style

    def _build(self) -> list[Strip]:
        if self._snapshot is None:
            return []
        raster: MapRaster = rasterize(self._snapshot, self.view, self.altitude, self.selected, self.show_wind)
        self._rows = raster.rows
        strips: list[Strip] = []
        for row in raster.rows:
            segments: list[Segment] = []
            run_text, run_style = "", ""
            # Merge neighbouring cells of one style into one segment: fewer segments, cheaper compositing.
            for text, spec in row:
                if spec == run_style:
                    run_text += text
                    continue
                if run_text:
                    segments.append(Segment(run_text, self._style(run_style)))
                run_text, run_style = text, spec
            if run_text:
                segments.append(Segment(run_text, self._style(run_style)))
            strips.append(Strip(segments, raster.width_cells * CELL_CHARS))
        self.rendered_key = (self.altitude, self.view, self.show_wind, self.selected, self._snapshot.step)
        return strips

    def render_line(self, y: int) -> Strip:
        if self._strips is None:
            self._strips = self._build()
        if self.rendered_key is not None and self.rendered_key[:4] != self._served:
            self._served = self.rendered_key[:4]
            self.render_log.append((self._served, time.perf_counter()))
        scroll_x, scroll_y = self.scroll_offset
        width = self.scrollable_content_region.width
        row = scroll_y + y
        base = self.rich_style
        if row >= len(self._strips):
            return Strip.blank(width, base)
        return self._strips[row].crop_extend(scroll_x, scroll_x + width, base).apply_style(base)

    # --- mouse ---------------------------------------------------------------------------------------------

    def on_click(self, event: events.Click) -> None:
        if self._snapshot is None:
            return
        offset = event.get_content_offset(self)
        if offset is None:
            return
        scroll_x, scroll_y = self.scroll_offset
        size = self._snapshot.airspace.size
        where = screen_to_cell(self.view, size, offset.x + scroll_x, offset.y + scroll_y)
        if where is None:
            return
        drone_id = drone_at(self._snapshot, self.view, self.altitude, *where)
        if drone_id is not None:
            self.post_message(DroneSelected(drone_id))
