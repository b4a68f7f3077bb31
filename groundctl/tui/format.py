"""Formatting helpers for the terminal UI: pure module functions, tested without an app."""

from __future__ import annotations

import re
from collections.abc import Sequence

from groundctl.fleet_state import EventRecord
from groundctl.printable import printable
from planner.world.types import Cell

NONE_TEXT = "—"
"""What a cell of the table shows when a value is unknown."""

SPARK_CHARS = "▁▂▃▄▅▆▇█"
GAUGE_FULL = "█"
GAUGE_PARTIAL = " ▏▎▍▌▋▊▉"
GAUGE_EMPTY = "░"

STATE_STYLES: dict[str, str] = {
    "connecting": "dim",
    "ready": "cyan",
    "uploading": "cyan",
    "takeoff": "bright_cyan",
    "flying": "green",
    "holding": "yellow",
    "landing": "bright_blue",
    "landed": "blue",
    "parked": "magenta",
    "lost": "bold red",
    "failed": "bold red",
}
"""Colour of each drone state (fleet_state.DRONE_STATES) in the table and detail panel."""

EVENT_STYLES: dict[str, str] = {
    "plan": "cyan",
    "upload": "dim cyan",
    "replan": "bold yellow",
    "conflict": "bold red",
    "deviation": "yellow",
    "refuel": "green",
    "arrival": "bold green",
    "link-lost": "bold red",
    "link-restored": "green",
    "parked": "magenta",
    "operator": "bold bright_white",
    "error": "bold red",
}
"""Colour of each event kind in the event log; unknown kinds are shown plain."""

# One arrow per horizontal wind direction (wx east, wy north); pure vertical wind gets its own marks,
# as on a chart: a dot for up-draught (out of the page), a cross for down-draught.
_ARROWS: dict[tuple[int, int], str] = {
    (1, 0): "→", (-1, 0): "←", (0, 1): "↑", (0, -1): "↓",
    (1, 1): "↗", (-1, 1): "↖", (1, -1): "↘", (-1, -1): "↙",
}

_CELL_RE = re.compile(r"^\s*\(?\s*(-?\d+)\s*[,\s]\s*(-?\d+)\s*[,\s]\s*(-?\d+)\s*\)?\s*$")


def fmt_cell(cell: Sequence[int] | None) -> str:
    """A cell as ``x,y,z`` (or a dash when unknown)."""
    if cell is None:
        return NONE_TEXT
    return f"{cell[0]},{cell[1]},{cell[2]}"


def parse_cell(text: str, size: tuple[int, int, int]) -> Cell:
    """Parse an operator-typed cell (``x,y,z``, ``x y z`` or ``(x, y, z)``) and check it lies in the grid.

    Args:
        text: What the operator typed.
        size: The grid size (X, Y, Z).

    Returns:
        The cell.

    Raises:
        ValueError: With a one-line reason fit to show in the dialog.
    """
    match = _CELL_RE.match(text)
    if match is None:
        raise ValueError(f"not a cell: {text.strip()!r} (type x,y,z)")
    cell = Cell(int(match.group(1)), int(match.group(2)), int(match.group(3)))
    for axis, value, limit in zip("xyz", cell, size, strict=True):
        if not 0 <= value < limit:
            raise ValueError(f"{axis}={value} is outside the grid (0..{limit - 1})")
    return cell


def fmt_mission_time(seconds: float) -> str:
    """Mission time as ``HH:MM:SS.s`` (``MM:SS.s`` under an hour)."""
    seconds = max(0.0, seconds)
    whole = int(seconds)
    tenths = int((seconds - whole) * 10)
    hours, rest = divmod(whole, 3600)
    minutes, secs = divmod(rest, 60)
    if hours:
        return f"{hours:d}:{minutes:02d}:{secs:02d}.{tenths:d}"
    return f"{minutes:02d}:{secs:02d}.{tenths:d}"


def fmt_eta(steps: int | None) -> str:
    """Steps to arrival, or a dash."""
    return NONE_TEXT if steps is None else str(steps)


def fmt_fuel(fuel: float | None) -> str:
    """Fuel units with one decimal, or a dash."""
    return NONE_TEXT if fuel is None else f"{fuel:.1f}"


def fuel_fraction(fuel: float | None, capacity: float) -> float | None:
    """Fuel as a fraction of the tank, clipped to [0, 1]; None when unknown or with no tank."""
    if fuel is None or capacity <= 0:
        return None
    return min(1.0, max(0.0, fuel / capacity))


def fuel_bar(fuel: float | None, capacity: float, width: int) -> str:
    """A horizontal gauge ``width`` characters wide, with eighth-block resolution.

    Args:
        fuel: Fuel now (None: unknown, drawn as a dim empty bar).
        capacity: Tank capacity.
        width: Characters.

    Returns:
        Exactly ``width`` characters.
    """
    fraction = fuel_fraction(fuel, capacity)
    if width <= 0:
        return ""
    if fraction is None:
        return GAUGE_EMPTY * width
    eighths = round(fraction * width * 8)
    full, part = divmod(eighths, 8)
    bar = GAUGE_FULL * full
    if part and full < width:
        bar += GAUGE_PARTIAL[part]
    return bar + GAUGE_EMPTY * (width - len(bar))


def fuel_style(fuel: float | None, capacity: float) -> str:
    """Gauge colour: green when comfortable, yellow under half, red under a quarter (about one leg's burn)."""
    fraction = fuel_fraction(fuel, capacity)
    if fraction is None:
        return "dim"
    if fraction < 0.25:
        return "bold red"
    if fraction < 0.5:
        return "yellow"
    return "green"


def sparkline(values: Sequence[float], width: int, top: float | None = None) -> str:
    """The last ``width`` values as block characters scaled to [0, top] (top: the max of the values)."""
    if width <= 0 or not values:
        return ""
    tail = list(values)[-width:]
    ceiling = top if top is not None and top > 0 else max(max(tail), 1e-9)
    last = len(SPARK_CHARS) - 1
    return "".join(SPARK_CHARS[min(last, max(0, round(v / ceiling * last)))] for v in tail)


def wind_arrow(wind: Sequence[int]) -> str:
    """One glyph for a wind displacement: an arrow for its horizontal part, else ⊙ (up) / ⊗ (down) / space."""
    wx, wy, wz = wind[0], wind[1], wind[2]
    if (wx, wy) != (0, 0):
        return _ARROWS[(wx, wy)]
    if wz > 0:
        return "⊙"
    if wz < 0:
        return "⊗"
    return " "


def drone_glyph(drone_id: str) -> str:
    """Two characters that tell drones apart on the map: the id's last two characters (``d7`` → ``d7``,
    ``d42`` → ``42``)."""
    return drone_id[-2:].rjust(2)


def state_style(state: str) -> str:
    """Colour for a drone state."""
    return STATE_STYLES.get(state, "")


def link_text(link_up: bool) -> str:
    """The link column."""
    return "up" if link_up else "LOST"


def fmt_event(event: EventRecord) -> str:
    """One event-log line: step, kind, drone, message (control characters from the wire shown as escapes)."""
    who = event.drone if event.drone is not None else "fleet"
    return printable(f"[{event.step:>4}] {event.kind:<13} {who:<5} {event.message}")


def event_style(kind: str) -> str:
    """Colour for an event kind."""
    return EVENT_STYLES.get(kind, "")


def fmt_route(route: Sequence[Sequence[int]], limit: int) -> str:
    """A route as ``a → b ×3 → c … (+n)``: repeated cells (waits on a pad) collapse into ``×k``, and only the
    first ``limit`` distinct stops are shown, ``+n`` counting the steps left out."""
    if not route:
        return NONE_TEXT
    stops: list[tuple[Sequence[int], int]] = []
    for cell in route:
        if stops and tuple(stops[-1][0]) == tuple(cell):
            stops[-1] = (stops[-1][0], stops[-1][1] + 1)
        else:
            stops.append((cell, 1))
    shown = [fmt_cell(c) + (f" ×{n}" if n > 1 else "") for c, n in stops[:limit]]
    text = " → ".join(shown)
    hidden = sum(n for _, n in stops[limit:])
    if hidden:
        text += f" … (+{hidden})"
    return text
