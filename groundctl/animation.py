"""A short animation of a recorded flight from above (GIF through Pillow, or MP4 when ffmpeg is installed)."""

from __future__ import annotations

import shutil
from pathlib import Path

import numpy as np
from matplotlib.animation import FFMpegWriter, FuncAnimation, PillowWriter
from matplotlib.artist import Artist
from matplotlib.figure import Figure

from groundctl.pictures import drone_colours
from groundctl.records import DroneRecord, FlightRecord

TRAIL_STEPS = 12.0
"""How much of each drone's past the animation draws behind it (mission steps)."""


def frame_steps(flight: FlightRecord, frames: int) -> np.ndarray:
    """The mission step shown in each frame: the whole flight, from step 0 to the last landing, evenly."""
    last = max([flight.final_step, *(float(d.track_step[-1]) for d in flight.drones if len(d.track_step))])
    return np.linspace(0.0, last, max(frames, 2))


def _position(drone: DroneRecord, step: float) -> np.ndarray | None:
    """Where the drone is at a fractional step (linear between samples), None outside its flight."""
    steps = drone.track_step
    if not len(steps) or step < steps[0] or step > steps[-1]:
        return None
    return np.array([np.interp(step, steps, drone.track_xyz[:, k]) for k in range(3)])


def write_animation(flight: FlightRecord, path: str | Path, *, fps: int = 10, duration_s: float = 8.0,
                    dpi: int = 80) -> int:
    """Write the animation; returns the number of frames.

    Args:
        flight: the recorded flight.
        path: a ``.gif`` (Pillow) or ``.mp4`` (ffmpeg) file.
        fps: frames per second.
        duration_s: playing time; the flight is spread over ``fps * duration_s`` frames.
        dpi: resolution (the figure is 7 x 6 inches).

    Raises:
        RuntimeError: an MP4 was asked for and ffmpeg is not installed.
    """
    target = Path(path)
    if target.suffix == ".mp4" and shutil.which("ffmpeg") is None:
        raise RuntimeError("ffmpeg is not installed: write a .gif instead")
    frames = max(int(round(fps * duration_s)), 2)
    steps = frame_steps(flight, frames)
    world = flight.mission.world
    nx, ny, nz = world.size
    fig = Figure(figsize=(7.0, 6.0), dpi=dpi)
    ax = fig.add_subplot()
    ax.imshow(world.blocked.sum(axis=2).T / max(nz, 1), origin="lower", cmap="Greys", vmin=0, vmax=1, alpha=0.5,
              extent=(-0.5, nx - 0.5, -0.5, ny - 0.5), interpolation="nearest")
    for cells, marker, pad_colour in ((world.stations, "^", "#2ca02c"), (world.safe_zones, "p", "#1f77b4")):
        if cells:
            xy = np.array(sorted(cells), dtype=float)
            ax.scatter(xy[:, 0], xy[:, 1], marker=marker, s=60, c=pad_colour, zorder=3)
    colours = drone_colours(len(flight.drones))
    for colour, drone in zip(colours, flight.drones, strict=True):
        ax.plot([drone.goal[0]], [drone.goal[1]], marker="*", ms=8, color=colour, mec="k", mew=0.4, alpha=0.7)
    closed = ax.scatter([], [], marker="s", s=40, c="#e377c2", alpha=0.6, linewidths=0)
    traffic = ax.scatter([], [], marker=">", s=50, c="#d62728", zorder=5)
    trails = [ax.plot([], [], lw=1.5, color=c)[0] for c in colours]
    heads = ax.scatter(np.zeros(len(flight.drones)), np.zeros(len(flight.drones)), s=30, c=colours,
                       edgecolors="k", linewidths=0.5, zorder=6)
    title = ax.set_title("")
    ax.set_xlim(-0.5, nx - 0.5)
    ax.set_ylim(-0.5, ny - 0.5)
    ax.set_aspect("equal")
    ax.set_xlabel("x (east, cells)")
    ax.set_ylabel("y (north, cells)")
    fig.subplots_adjust(left=0.1, right=0.97, top=0.93, bottom=0.09)

    def draw(index: int) -> list[Artist]:
        step = float(steps[index])
        cells = flight.closed_at(int(np.floor(step)))
        closed.set_offsets(np.array([(c[0], c[1]) for c in cells], dtype=float).reshape(-1, 2))
        offsets = np.full((len(flight.drones), 2), np.nan)
        for i, drone in enumerate(flight.drones):
            now = _position(drone, step)
            if now is None:
                trails[i].set_data([], [])
                continue
            offsets[i] = now[:2]
            keep = (drone.track_step >= step - TRAIL_STEPS) & (drone.track_step <= step)
            trails[i].set_data(np.append(drone.track_xyz[keep, 0], now[0]), np.append(drone.track_xyz[keep, 1], now[1]))
        heads.set_offsets(offsets)
        aircraft = []
        for track in flight.traffic:
            if track.steps and track.steps[0] <= step <= track.steps[-1]:
                xyz = np.array(track.xyz)
                aircraft.append([np.interp(step, track.steps, xyz[:, 0]), np.interp(step, track.steps, xyz[:, 1])])
        traffic.set_offsets(np.array(aircraft, dtype=float).reshape(-1, 2))
        flying = int(np.sum(~np.isnan(offsets[:, 0])))
        title.set_text(f"{flight.name}: step {step:5.1f}, {flying} in the air")
        return [closed, traffic, heads, title, *trails]

    animation = FuncAnimation(fig, draw, frames=frames, interval=1000.0 / fps, blit=False, repeat=False)
    writer = FFMpegWriter(fps=fps) if target.suffix == ".mp4" else PillowWriter(fps=fps)
    target.parent.mkdir(parents=True, exist_ok=True)
    animation.save(str(target), writer=writer, dpi=dpi)
    return frames


__all__ = ["frame_steps", "write_animation"]
