"""The airspace map as a raster of two-character cells: pure, built from a FleetSnapshot."""

from __future__ import annotations

from collections.abc import Iterable
from dataclasses import dataclass

import numpy as np

from groundctl.fleet_state import AirspaceView, DroneView, FleetSnapshot
from groundctl.tui.format import drone_glyph, wind_arrow
from planner.world.types import Cell

VIEWS = ("slice", "top", "front", "side")
"""slice: top-down at one altitude; top: projection along z; front: along y (x across, z up); side: along x
(y across, z up)."""

VIEW_AXES: dict[str, tuple[int, int, int]] = {
    "slice": (0, 1, 2), "top": (0, 1, 2), "front": (0, 2, 1), "side": (1, 2, 0),
}
"""(across, up, depth) axes of each view: ``across`` runs left to right on screen, ``up`` bottom to top."""

AXIS_NAMES = ("x", "y", "z")
CELL_CHARS = 2
"""Each grid cell is two terminal columns wide, so cells look roughly square."""

_SHADES = (" ·", "░░", "▒▒", "▓▓", "██")

STYLE_FREE = "grey35"
STYLE_OBSTACLE = "grey50"
STYLE_CLOSED = "bold magenta"
STYLE_STATION = "bold black on green"
STYLE_SAFE = "bold black on blue"
STYLE_TURBULENCE = "yellow"
STYLE_TRAFFIC = "bold bright_red"
STYLE_WIND = "cyan"
STYLE_ROUTE = "bold bright_cyan"
STYLE_GOAL = "bold bright_yellow"
STYLE_DRONE = "bold bright_white on dark_green"
STYLE_DRONE_OTHER_LEVEL = "bright_white on grey23"
STYLE_DRONE_LOST = "bold bright_white on red"
STYLE_SELECTED = "bold black on bright_yellow"

LEGEND = "██ obstacle  S station  P safe pad  ▒▒ storm/closed  ~~ turbulence  ✈ traffic  ◎ goal  ·· route"


@dataclass(frozen=True)
class MapRaster:
    """Rows (top row first) of (two-character text, Rich style) cells."""

    rows: tuple[tuple[tuple[str, str], ...], ...]
    width_cells: int
    height_cells: int


def view_shape(view: str, size: tuple[int, int, int]) -> tuple[int, int]:
    """(columns, rows) in grid cells of a view."""
    across, up, _ = VIEW_AXES[view]
    return size[across], size[up]


def view_title(view: str, altitude: int, size: tuple[int, int, int]) -> str:
    """The map's border title: what is shown and which way the axes point."""
    across, up, depth = VIEW_AXES[view]
    axes = f"{AXIS_NAMES[across]}→ {AXIS_NAMES[up]}↑"
    if view == "slice":
        return f"slice z={altitude}/{size[2] - 1} · {axes}"
    return f"{view} projection along {AXIS_NAMES[depth]} · {axes}"


def screen_to_cell(view: str, size: tuple[int, int, int], column: int, row: int) -> tuple[int, int] | None:
    """A character offset inside the map to the (across, up) grid coordinates under it (None: off the map)."""
    cols, rows = view_shape(view, size)
    u, r = column // CELL_CHARS, row
    if not (0 <= u < cols and 0 <= r < rows):
        return None
    return u, rows - 1 - r


def drone_at(snapshot: FleetSnapshot, view: str, altitude: int, u: int, v: int) -> str | None:
    """The drone drawn at (across, up) in a view: in a slice the one at that altitude, else the nearest one
    along the depth axis (closest to the slice altitude)."""
    across, up, depth = VIEW_AXES[view]
    best: tuple[int, str] | None = None
    for drone in snapshot.drones:
        if drone.cell is None or drone.cell[across] != u or drone.cell[up] != v:
            continue
        distance = abs(drone.cell[2] - altitude) if depth == 2 else 0
        if best is None or distance < best[0]:
            best = (distance, drone.id)
    return None if best is None else best[1]


class _ObstacleCache:
    """The static obstacle grid rarely changes: keep the array and its projections between frames."""

    def __init__(self) -> None:
        self._key: frozenset[Cell] | None = None
        self._size: tuple[int, int, int] = (0, 0, 0)
        self._grid = np.zeros((0, 0, 0), dtype=bool)

    def grid(self, airspace: AirspaceView) -> np.ndarray:
        same = self._key is airspace.obstacles or self._key == airspace.obstacles
        if not same or self._size != airspace.size:
            grid = np.zeros(airspace.size, dtype=bool)
            if airspace.obstacles:
                index = np.array(list(airspace.obstacles), dtype=np.int64)
                grid[index[:, 0], index[:, 1], index[:, 2]] = True
            self._grid, self._key, self._size = grid, airspace.obstacles, airspace.size
        return self._grid


_OBSTACLES = _ObstacleCache()


def _project(cells: Iterable[Cell], view: str, altitude: int) -> set[tuple[int, int]]:
    across, up, _ = VIEW_AXES[view]
    if view == "slice":
        return {(c[across], c[up]) for c in cells if c[2] == altitude}
    return {(c[across], c[up]) for c in cells}


def _drone_style(drone: DroneView, selected: str | None, in_level: bool) -> str:
    if drone.id == selected:
        return STYLE_SELECTED
    if not drone.link_up:
        return STYLE_DRONE_LOST
    return STYLE_DRONE if in_level else STYLE_DRONE_OTHER_LEVEL


def rasterize(snapshot: FleetSnapshot, view: str, altitude: int, selected: str | None,
              show_wind: bool) -> MapRaster:
    """Draw the snapshot's airspace and fleet in one view.

    Args:
        snapshot: What to draw.
        view: One of VIEWS.
        altitude: The slice's z (slice view), also the level drones are judged "in" and wind is drawn at.
        selected: The selected drone's id: highlighted, with its remaining route and goal.
        show_wind: Draw wind arrows on free cells (slice and top views, at ``altitude``).

    Returns:
        The raster, top row first.

    Raises:
        ValueError: Unknown view.
    """
    if view not in VIEW_AXES:
        raise ValueError(f"unknown map view {view!r}; one of {', '.join(VIEWS)}")
    airspace = snapshot.airspace
    size = airspace.size
    across, up, depth = VIEW_AXES[view]
    cols, rows = view_shape(view, size)
    obstacles = _OBSTACLES.grid(airspace)
    # Painted bottom layer first; later layers win, so the order below is the drawing priority.
    canvas: list[list[tuple[str, str]]] = [[(" ·", STYLE_FREE)] * cols for _ in range(rows)]

    def paint(points: Iterable[tuple[int, int]], text: str, style: str) -> None:
        for u, v in points:
            if 0 <= u < cols and 0 <= v < rows:
                canvas[rows - 1 - v][u] = (text, style)

    if show_wind and view in ("slice", "top"):
        for cell, wind in airspace.wind.items():
            if cell[2] == altitude:
                paint([(cell[0], cell[1])], wind_arrow(wind) + " ", STYLE_WIND)
    if view == "slice":
        level = obstacles[:, :, altitude] if 0 <= altitude < size[2] else np.zeros(size[:2], dtype=bool)
        paint(zip(*np.nonzero(level), strict=True), "██", STYLE_OBSTACLE)
    else:
        # A projection shades each line of sight by the share of it that is blocked.
        share = obstacles.mean(axis=depth)
        plane = share if across < up else share.T
        for u, v in zip(*np.nonzero(plane), strict=True):
            shade = _SHADES[min(len(_SHADES) - 1, 1 + int(plane[u, v] * (len(_SHADES) - 1)))]
            paint([(int(u), int(v))], shade, STYLE_OBSTACLE)
    paint(_project(airspace.turbulence, view, altitude), "~~", STYLE_TURBULENCE)
    paint(_project(airspace.safe_zones, view, altitude), "P ", STYLE_SAFE)
    paint(_project(airspace.stations, view, altitude), "S ", STYLE_STATION)
    paint(_project(airspace.closed, view, altitude), "▒▒", STYLE_CLOSED)
    chosen = next((d for d in snapshot.drones if d.id == selected), None)
    if chosen is not None:
        paint(_project(chosen.route, view, altitude), "··", STYLE_ROUTE)
        paint(_project([chosen.goal], view, altitude), "◎ ", STYLE_GOAL)
    paint(_project((cell for _, cell in airspace.traffic), view, altitude), "✈ ", STYLE_TRAFFIC)
    # Drones nearest the slice altitude are drawn last so they win a shared line of sight.
    flying = [(d, d.cell) for d in snapshot.drones if d.cell is not None and d.state != "landed"]
    flying.sort(key=lambda pair: (pair[0].id == selected, -abs(pair[1][2] - altitude)))
    for drone, cell in flying:
        in_level = cell[2] == altitude
        if view == "slice" and not in_level and drone.id != selected:
            continue
        paint([(cell[across], cell[up])], drone_glyph(drone.id), _drone_style(drone, selected, in_level))
    return MapRaster(rows=tuple(tuple(r) for r in canvas), width_cells=cols, height_cells=rows)
