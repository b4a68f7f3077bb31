"""The tlog part of a flight's records: tracks, fuel, uploads and traffic by mission step (groundctl.records)."""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from groundctl.flight_record import DroneRecord, TrafficTrack, Upload
from groundctl.tlog_reader import read_tlog
from planner.missionfile.model import Mission
from planner.world.grid import Frame
from planner.world.types import Cell

GCS_SYSIDS = frozenset({255})
"""The ground station's own system id on every link (groundctl.link): its packets are commands, not telemetry."""
MAV_CMD_NAV_LAND = 21
MAV_CMD_DO_SET_MODE = 176
COPTER_MODE_AUTO = 3
MAV_FRAME_GLOBAL = 0
TLOG_TYPES = ("GLOBAL_POSITION_INT", "BATTERY_STATUS", "MISSION_COUNT", "MISSION_ITEM_INT", "PARAM_SET",
               "COMMAND_LONG", "ADSB_VEHICLE")


def _cell_units(frame: Frame, lat_deg: float, lon_deg: float, alt_m: float) -> tuple[float, float, float]:
    east, north, up = frame.geo_to_local_m(lat_deg, lon_deg, alt_m)
    return east / frame.cell_m - 0.5, north / frame.cell_m - 0.5, up / frame.cell_up_m - 0.5


@dataclass
class _PendingUpload:
    wall_s: float
    count: int
    items: dict[int, Any] = field(default_factory=dict)


def read_tlog_into(path: Path, mission: Mission, drones: list[DroneRecord]) -> tuple[str, list[TrafficTrack]]:
    """Fill every drone's track, fuel and uploads from the tlog; returns how steps were told and the traffic."""
    frame = mission.world.frame
    step_s = mission.options.step_s
    capacity = mission.world.fuel.capacity
    by_sysid = {d.sysid: d for d in drones}
    tracks: dict[int, list[tuple[float, float, float, float]]] = {s: [] for s in by_sysid}
    fuel: dict[int, list[tuple[float, float]]] = {s: [] for s in by_sysid}
    last_boot_s: dict[int, float] = {}
    pending: dict[int, _PendingUpload] = {}
    uploads: list[tuple[int, float, list[Any]]] = []
    clock_pairs: list[tuple[float, float]] = []
    boot_offset_s: dict[int, float] = {}
    adsb: dict[str, dict[int, tuple[float, float, float, float]]] = {}
    sim_t0: float | None = None
    auto_wall_s: float | None = None
    for record in read_tlog(path, TLOG_TYPES):
        msg = record.message
        kind = msg.get_type()
        src = msg.get_srcSystem()
        if src in GCS_SYSIDS:
            target = getattr(msg, "target_system", None)
            if kind == "PARAM_SET" and msg.param_id == "SIM_T0" and sim_t0 is None:
                sim_t0 = float(msg.param_value)
            elif kind == "COMMAND_LONG" and msg.command == MAV_CMD_DO_SET_MODE and int(msg.param2) == \
                    COPTER_MODE_AUTO and auto_wall_s is None:
                auto_wall_s = record.wall_s
            elif kind == "MISSION_COUNT" and target in by_sysid and getattr(msg, "mission_type", 0) == 0:
                pending[target] = _PendingUpload(record.wall_s, int(msg.count))
            elif kind == "MISSION_ITEM_INT" and target in pending and getattr(msg, "mission_type", 0) == 0:
                job = pending[target]
                job.items[int(msg.seq)] = msg
                if len(job.items) == job.count:
                    uploads.append((target, job.wall_s, [job.items[i] for i in range(job.count)]))
                    del pending[target]
            continue
        if src not in by_sysid:
            continue
        if kind == "GLOBAL_POSITION_INT":
            boot_s = msg.time_boot_ms / 1000.0
            last_boot_s[src] = boot_s
            tracks[src].append((boot_s, *_cell_units(frame, msg.lat / 1e7, msg.lon / 1e7, msg.alt / 1000.0)))
            clock_pairs.append((record.wall_s, boot_s))
            boot_offset_s.setdefault(src, record.wall_s - boot_s)
        elif kind == "BATTERY_STATUS" and src in last_boot_s:
            if msg.current_consumed >= 0:
                level = capacity - msg.current_consumed / 100.0
            elif msg.battery_remaining >= 0:
                level = capacity * msg.battery_remaining / 100.0
            else:
                continue
            fuel[src].append((last_boot_s[src], level))
        elif kind == "ADSB_VEHICLE":
            ident = str(msg.callsign).strip() or f"{msg.ICAO_address:06X}"
            adsb.setdefault(ident, {})[int(round(record.wall_s * 10))] = (
                record.wall_s, *_cell_units(frame, msg.lat / 1e7, msg.lon / 1e7, msg.altitude / 1000.0))

    # Mission step of a vehicle clock reading: the emulator's time_boot_ms is its sim time (step * step_s),
    # and mission step 0 is emulator step SIM_T0. A real endpoint's clock is its own: mission step 0 is then
    # the first AUTO command by the ground clock (docs/flight.md, Time), told through the log stamps.
    if sim_t0 is not None:
        source = "SIM_T0"

        def boot_to_step(boot_s: float, src: int) -> float:
            return boot_s / step_s - float(sim_t0)

        wall_pairs = np.array(clock_pairs) if clock_pairs else np.zeros((0, 2))
        rate = _emulator_rate(wall_pairs) if len(wall_pairs) >= 2 else 1.0

        def wall_to_step(wall_s: float) -> float:
            if len(wall_pairs) < 2:
                return 0.0
            i = int(np.clip(np.searchsorted(wall_pairs[:, 0], wall_s), 1, len(wall_pairs) - 1))
            # The nearest vehicle stamp before (or just after) the log stamp, moved on by the elapsed wall time
            # at the emulator's rate (the pair's own ratio is noisy over short spans).
            w, b = wall_pairs[i - 1]
            return boot_to_step(float(b), 0) + (wall_s - float(w)) * rate
    else:
        source = "AUTO" if auto_wall_s is not None else "none"
        anchor = auto_wall_s if auto_wall_s is not None else (clock_pairs[0][0] if clock_pairs else 0.0)

        def wall_to_step(wall_s: float) -> float:
            return (wall_s - anchor) / step_s

        def boot_to_step(boot_s: float, src: int) -> float:
            # Each real vehicle's time_boot_ms has its own zero: tie it to the log stamps by its first report.
            return wall_to_step(boot_s + boot_offset_s.get(src, 0.0))

    for sysid, drone in by_sysid.items():
        rows = tracks[sysid]
        if rows:
            array = np.array(rows)
            steps = np.array([boot_to_step(b, sysid) for b in array[:, 0]])
            keep = _in_flight(steps, drone)
            drone.track_step, drone.track_xyz = steps[keep], array[keep, 1:4]
        if fuel[sysid]:
            array = np.array(fuel[sysid])
            steps = np.array([boot_to_step(b, sysid) for b in array[:, 0]])
            keep = _in_flight(steps, drone)
            drone.fuel_step, drone.fuel = steps[keep], array[keep, 1]
    for sysid, wall_s, items in uploads:
        drone = by_sysid[sysid]
        cells = _route_cells(frame, items)
        if cells:
            drone.uploads.append(Upload(wall_to_step(wall_s), cells, drone.start_step))
    traffic = []
    for ident, samples in adsb.items():
        rows_sorted = [samples[k] for k in sorted(samples)]
        traffic.append(TrafficTrack(ident, tuple(wall_to_step(r[0]) for r in rows_sorted),
                                    tuple((r[1], r[2], r[3]) for r in rows_sorted)))
    return source, traffic


def _emulator_rate(wall_pairs: np.ndarray) -> float:
    """Vehicle clock seconds per log second over the whole log (the emulator's speed-up)."""
    span_wall = float(wall_pairs[-1, 0] - wall_pairs[0, 0])
    if span_wall <= 0:
        return 1.0
    return float(wall_pairs[-1, 1] - wall_pairs[0, 1]) / span_wall


def _in_flight(steps: np.ndarray, drone: DroneRecord) -> np.ndarray:
    """Samples from the drone's start step to its landing (a parked vehicle keeps reporting its pad)."""
    end = drone.end_step if drone.end_step is not None else math.inf
    return (steps >= drone.start_step - 0.5) & (steps <= end + 1.0)


def _route_cells(frame: Frame, items: list[Any]) -> tuple[Cell, ...]:
    """Route cells from a mission as groundctl.mission_client.route_to_items lays it out (home, take-off, ..., LAND)."""
    if len(items) < 3 or items[0].frame != MAV_FRAME_GLOBAL:
        return ()
    home_alt_m = float(items[0].z)
    cells = []
    for item in items[1:]:
        if item.command == MAV_CMD_NAV_LAND:
            break
        cells.append(frame.geo_to_cell(item.x / 1e7, item.y / 1e7, home_alt_m + float(item.z)))
    return tuple(cells)

