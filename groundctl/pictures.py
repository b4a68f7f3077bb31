"""Pictures of a recorded flight (matplotlib, no display): 3D and top-view trajectories, fuel, altitude, events."""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import numpy as np
from matplotlib import rc_context
from matplotlib.axes import Axes
from matplotlib.colors import to_rgba
from matplotlib.figure import Figure
from matplotlib.lines import Line2D

from groundctl.records import DroneRecord, FlightRecord

PICTURES = ("trajectories-3d", "top-view", "fuel", "altitude", "timeline")
"""The pictures `groundctl report` draws, by file stem; each is written as .png and .svg."""
FORMATS = ("png", "svg")
LEGEND_MAX_DRONES = 12
"""Beyond this many drones a per-drone legend hides the plot: the colours stay, the legend goes."""
DPI = 100
Rgba = tuple[float, float, float, float]
TIMELINE_KINDS = {
    "plan": ("#1f77b4", "o"), "upload": ("#9ecae1", "|"), "replan": ("#ff7f0e", "D"),
    "deviation": ("#d62728", "x"), "conflict": ("#e377c2", "*"), "refuel": ("#2ca02c", "^"),
    "safety": ("#8c564b", "s"), "arrival": ("#17becf", "v"), "parked": ("#bcbd22", "P"),
    "link-lost": ("#7f7f7f", "X"), "link-restored": ("#c7c7c7", "X"), "airspace": ("#9467bd", "d"),
    "failed": ("#000000", "X"), "operator": ("#aec7e8", "p"),
}
"""Event kinds drawn on the timeline: colour and marker (the others, e.g. info, are left out)."""


def drone_colours(count: int) -> list[Rgba]:
    """One distinct colour per drone: tab10 for a few, an evenly spread hue wheel for a fleet."""
    if count <= 10:
        return [to_rgba(f"C{i}") for i in range(count)]
    from matplotlib import colormaps

    wheel = colormaps["hsv"]
    return [wheel(i / count) for i in range(count)]


def _flown(drone: DroneRecord) -> np.ndarray:
    return drone.track_xyz


def _planned(drone: DroneRecord) -> np.ndarray:
    return np.array(drone.planned, dtype=float).reshape(-1, 3)


def _obstacle_cells(flight: FlightRecord) -> np.ndarray:
    return np.argwhere(flight.mission.world.blocked)


def _closure_cells(flight: FlightRecord) -> np.ndarray:
    cells = sorted({c for span in flight.closures for c in span.cells})
    return np.array(cells, dtype=float).reshape(-1, 3)


def _pads(flight: FlightRecord) -> tuple[np.ndarray, np.ndarray]:
    world = flight.mission.world
    return (np.array(sorted(world.stations), dtype=float).reshape(-1, 3),
            np.array(sorted(world.safe_zones), dtype=float).reshape(-1, 3))


def _legend(ax: Axes, flight: FlightRecord, colours: Sequence[Rgba], *, extra: Sequence[Line2D] = ()) -> None:
    handles = list(extra)
    if len(flight.drones) <= LEGEND_MAX_DRONES:
        handles += [Line2D([], [], color=colours[i], lw=2, label=d.id) for i, d in enumerate(flight.drones)]
    if handles:
        ax.legend(handles=handles, loc="upper left", bbox_to_anchor=(1.01, 1.0), fontsize=8, frameon=False)


def _style_lines() -> list[Line2D]:
    return [Line2D([], [], color="0.3", lw=1.2, ls="--", label="planned"),
            Line2D([], [], color="0.3", lw=2.0, label="flown"),
            Line2D([], [], color="0.5", marker="s", ls="", alpha=0.4, label="obstacle"),
            Line2D([], [], color="#2ca02c", marker="^", ls="", label="station"),
            Line2D([], [], color="#1f77b4", marker="p", ls="", label="safe pad"),
            Line2D([], [], color="#e377c2", marker="s", ls="", alpha=0.5, label="storm / new obstacle"),
            Line2D([], [], color="k", marker="*", ls="", label="goal")]


def trajectories_3d(flight: FlightRecord) -> Figure:
    """Planned (dashed) and flown (solid) routes in 3D among obstacles, pads and storm zones."""
    fig = Figure(figsize=(9.0, 7.0), dpi=DPI)
    ax = fig.add_subplot(projection="3d")
    nx, ny, nz = flight.mission.world.size
    obstacles = _obstacle_cells(flight)
    if len(obstacles):
        # Rasterised: thousands of markers would make the SVG megabytes.
        ax.scatter(obstacles[:, 0], obstacles[:, 1], obstacles[:, 2], s=5, marker="s", c="0.5", alpha=0.12,
                   depthshade=False, rasterized=True, linewidths=0)
    closed = _closure_cells(flight)
    if len(closed):
        ax.scatter(closed[:, 0], closed[:, 1], closed[:, 2], s=10, marker="s", c="#e377c2", alpha=0.25,
                   depthshade=False, rasterized=True, linewidths=0)
    stations, safe = _pads(flight)
    if len(stations):
        ax.scatter(stations[:, 0], stations[:, 1], stations[:, 2], s=60, marker="^", c="#2ca02c", depthshade=False)
    if len(safe):
        ax.scatter(safe[:, 0], safe[:, 1], safe[:, 2], s=60, marker="p", c="#1f77b4", depthshade=False)
    colours = drone_colours(len(flight.drones))
    for colour, drone in zip(colours, flight.drones, strict=True):
        planned = _planned(drone)
        if len(planned):
            ax.plot(planned[:, 0], planned[:, 1], planned[:, 2], ls="--", lw=1.0, color=colour, alpha=0.8)
        flown = _flown(drone)
        if len(flown):
            ax.plot(flown[:, 0], flown[:, 1], flown[:, 2], lw=1.8, color=colour)
    # One scatter for all starts and one for all goals: a call per drone costs seconds for a fleet of 100.
    starts = np.array([d.start for d in flight.drones], dtype=float).reshape(-1, 3)
    goals = np.array([d.goal for d in flight.drones], dtype=float).reshape(-1, 3)
    ax.scatter(starts[:, 0], starts[:, 1], starts[:, 2], s=18, marker="o", c=colours, depthshade=False)
    ax.scatter(goals[:, 0], goals[:, 1], goals[:, 2], s=50, marker="*", c=colours, edgecolors="k", linewidths=0.4,
               depthshade=False)
    ax.set_xlim(-0.5, nx - 0.5)
    ax.set_ylim(-0.5, ny - 0.5)
    ax.set_zlim(-0.5, nz - 0.5)
    ax.set_xlabel("x (east, cells)")
    ax.set_ylabel("y (north, cells)")
    ax.set_zlabel("z (up, cells)")
    ax.set_title(f"{flight.name}: routes planned (dashed) and flown (solid)")
    _legend(ax, flight, colours, extra=_style_lines())
    fig.subplots_adjust(left=0.0, right=0.78, top=0.93, bottom=0.03)
    return fig


def top_view(flight: FlightRecord) -> Figure:
    """The same from above: obstacle columns shaded by how much of each is blocked."""
    fig = Figure(figsize=(8.5, 7.0), dpi=DPI)
    ax = fig.add_subplot()
    world = flight.mission.world
    nx, ny, nz = world.size
    share = world.blocked.sum(axis=2).T / max(nz, 1)
    ax.imshow(share, origin="lower", cmap="Greys", vmin=0.0, vmax=1.0, alpha=0.55,
              extent=(-0.5, nx - 0.5, -0.5, ny - 0.5), interpolation="nearest")
    closed = _closure_cells(flight)
    if len(closed):
        ax.scatter(closed[:, 0], closed[:, 1], s=40, marker="s", c="#e377c2", alpha=0.25, linewidths=0)
    stations, safe = _pads(flight)
    if len(stations):
        ax.scatter(stations[:, 0], stations[:, 1], s=70, marker="^", c="#2ca02c", zorder=3)
    if len(safe):
        ax.scatter(safe[:, 0], safe[:, 1], s=70, marker="p", c="#1f77b4", zorder=3)
    colours = drone_colours(len(flight.drones))
    for colour, drone in zip(colours, flight.drones, strict=True):
        planned = _planned(drone)
        if len(planned):
            ax.plot(planned[:, 0], planned[:, 1], ls="--", lw=1.0, color=colour, alpha=0.8)
        flown = _flown(drone)
        if len(flown):
            ax.plot(flown[:, 0], flown[:, 1], lw=1.8, color=colour)
    starts = np.array([d.start for d in flight.drones], dtype=float).reshape(-1, 3)
    goals = np.array([d.goal for d in flight.drones], dtype=float).reshape(-1, 3)
    ax.scatter(starts[:, 0], starts[:, 1], s=16, marker="o", c=colours, zorder=4)
    ax.scatter(goals[:, 0], goals[:, 1], s=80, marker="*", c=colours, edgecolors="k", linewidths=0.4, zorder=4)
    for track in flight.traffic:
        xyz = np.array(track.xyz).reshape(-1, 3)
        ax.plot(xyz[:, 0], xyz[:, 1], color="#d62728", lw=1.0, ls=":", marker=">", ms=3)
    ax.set_xlim(-0.5, nx - 0.5)
    ax.set_ylim(-0.5, ny - 0.5)
    ax.set_aspect("equal")
    ax.set_xlabel("x (east, cells)")
    ax.set_ylabel("y (north, cells)")
    ax.set_title(f"{flight.name}: top view (obstacle shading: share of the column blocked)")
    extra = _style_lines()
    if flight.traffic:
        extra.append(Line2D([], [], color="#d62728", ls=":", marker=">", label="ADS-B traffic"))
    _legend(ax, flight, colours, extra=extra)
    fig.subplots_adjust(left=0.08, right=0.78, top=0.93, bottom=0.08)
    return fig


def _marks(ax: Axes, steps: Sequence[int], xs: np.ndarray, ys: np.ndarray, colour: Rgba, marker: str,
           size: float) -> None:
    if not steps or not len(xs):
        return
    values = np.interp(np.asarray(steps, dtype=float), xs, ys)
    ax.scatter(steps, values, marker=marker, s=size, color=colour, edgecolors="k", linewidths=0.5, zorder=4)


def fuel_over_time(flight: FlightRecord) -> Figure:
    """Fuel by mission step per drone (BATTERY_STATUS), refuels (^) and replans (x) marked."""
    fig = Figure(figsize=(9.0, 4.8), dpi=DPI)
    ax = fig.add_subplot()
    colours = drone_colours(len(flight.drones))
    for colour, drone in zip(colours, flight.drones, strict=True):
        if not len(drone.fuel):
            continue
        ax.step(drone.fuel_step, drone.fuel, where="post", color=colour, lw=1.4)
        _marks(ax, drone.refuel_steps, drone.fuel_step, drone.fuel, colour, "^", 60)
        _marks(ax, drone.replan_steps, drone.fuel_step, drone.fuel, colour, "X", 50)
    ax.axhline(flight.mission.world.fuel.capacity, color="0.6", lw=0.8, ls=":")
    ax.set_xlabel("mission step")
    ax.set_ylabel("fuel (units)")
    ax.set_ylim(bottom=0)
    ax.set_xlim(left=-0.5)
    ax.grid(alpha=0.3)
    ax.set_title(f"{flight.name}: fuel over time (^ refuel, X replan; dotted: capacity)")
    extra = [Line2D([], [], marker="^", ls="", color="0.4", mec="k", label="refuel"),
             Line2D([], [], marker="X", ls="", color="0.4", mec="k", label="replan")]
    _legend(ax, flight, colours, extra=extra)
    fig.subplots_adjust(left=0.08, right=0.84, top=0.9, bottom=0.12)
    return fig


def altitude_over_time(flight: FlightRecord) -> Figure:
    """Altitude above the frame's origin by mission step per drone."""
    fig = Figure(figsize=(9.0, 4.8), dpi=DPI)
    ax = fig.add_subplot()
    frame = flight.mission.world.frame
    colours = drone_colours(len(flight.drones))
    for colour, drone in zip(colours, flight.drones, strict=True):
        if not len(drone.track_step):
            continue
        alt_m = (drone.track_xyz[:, 2] + 0.5) * frame.cell_up_m
        ax.plot(drone.track_step, alt_m, color=colour, lw=1.4)
    ax.set_xlabel("mission step")
    ax.set_ylabel("altitude above the grid floor (m)")
    ax.set_xlim(left=-0.5)
    ax.grid(alpha=0.3)
    ax.set_title(f"{flight.name}: altitude over time")
    _legend(ax, flight, colours)
    fig.subplots_adjust(left=0.08, right=0.84, top=0.9, bottom=0.12)
    return fig


def event_timeline(flight: FlightRecord) -> Figure:
    """Every event of events.jsonl by step, one row per drone plus one for the fleet."""
    rows = ["fleet", *(d.id for d in flight.drones)]
    index = {name: i for i, name in enumerate(rows)}
    height = min(2.0 + 0.28 * len(rows), 30.0)
    fig = Figure(figsize=(9.0, height), dpi=DPI)
    ax = fig.add_subplot()
    seen: dict[str, tuple[str, str]] = {}
    points: dict[str, tuple[list[float], list[float]]] = {}
    for event in flight.events:
        kind = str(event.get("kind"))
        if kind not in TIMELINE_KINDS:
            continue
        row = index.get(str(event.get("drone")), 0)
        xs, ys = points.setdefault(kind, ([], []))
        xs.append(float(event.get("step", 0)))
        ys.append(float(row))
        seen[kind] = TIMELINE_KINDS[kind]
    for kind, (xs, ys) in points.items():
        colour, marker = TIMELINE_KINDS[kind]
        ax.scatter(xs, ys, c=colour, marker=marker, s=45, label=kind, linewidths=1.0,
                   edgecolors="k" if marker not in "|x" else None)
    ax.set_yticks(range(len(rows)))
    ax.set_yticklabels(rows if len(rows) <= 40 else [r if i % 5 == 0 else "" for i, r in enumerate(rows)],
                       fontsize=8)
    ax.set_ylim(len(rows) - 0.5, -0.5)
    ax.set_xlabel("mission step (-1: before launch)")
    ax.grid(axis="x", alpha=0.3)
    ax.set_title(f"{flight.name}: events")
    if seen:
        ax.legend(loc="upper left", bbox_to_anchor=(1.01, 1.0), fontsize=8, frameon=False)
    fig.subplots_adjust(left=0.1, right=0.84, top=1 - 0.6 / height, bottom=0.7 / height)
    return fig


DRAWERS = {"trajectories-3d": trajectories_3d, "top-view": top_view, "fuel": fuel_over_time,
           "altitude": altitude_over_time, "timeline": event_timeline}


def write_pictures(flight: FlightRecord, directory: str | Path, formats: Sequence[str] = FORMATS,
                   dpi: float = DPI) -> list[Path]:
    """Draw every picture of PICTURES into ``directory`` in each format; returns the files written."""
    out = Path(directory)
    out.mkdir(parents=True, exist_ok=True)
    written = []
    # A fixed salt for the SVG element ids: else they are random and the same flight draws new files.
    with rc_context({"svg.hashsalt": "groundctl"}):
        for stem in PICTURES:
            fig = DRAWERS[stem](flight)
            for fmt in formats:
                path = out / f"{stem}.{fmt}"
                fig.savefig(path, format=fmt, dpi=dpi, metadata=_metadata(fmt))
                written.append(path)
    return written


def _metadata(fmt: str) -> dict[str, str | None]:
    # No creation date: the same flight gives byte-identical pictures (reviewable diffs of docs images).
    if fmt == "svg":
        return {"Date": None}
    if fmt == "png":
        return {"Software": None}
    return {}


__all__ = ["DRAWERS", "FORMATS", "PICTURES", "drone_colours", "write_pictures"]
