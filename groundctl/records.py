"""A recorded flight read back from its output folder: mission, report, events, and the tlog's tracks and uploads.

Everything here comes from the files `groundctl fly` writes (docs/outputs.md), never from the controller:
``mission.yaml`` (the mission flown, copied there by ``fly``), ``report.json``, ``events.jsonl``,
``referee.json`` (with the emulator) and ``flight.tlog`` (every MAVLink packet, read with pymavlink).
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from groundctl.tlog_reader import read_tlog
from planner.errors import MissionError
from planner.grid import Frame
from planner.mission import load_mission
from planner.mission_model import Mission
from planner.types import Cell

MISSION_COPY = "mission.yaml"
"""The mission file as flown, beside the other records (written by ``save_mission_copy``)."""
GCS_SYSIDS = frozenset({255})
"""The ground station's own system id on every link (groundctl.link): its packets are commands, not telemetry."""
MAV_CMD_NAV_LAND = 21
MAV_CMD_DO_SET_MODE = 176
COPTER_MODE_AUTO = 3
MAV_FRAME_GLOBAL = 0
_TLOG_TYPES = ("GLOBAL_POSITION_INT", "BATTERY_STATUS", "MISSION_COUNT", "MISSION_ITEM_INT", "PARAM_SET",
               "COMMAND_LONG", "ADSB_VEHICLE")


class RecordError(ValueError):
    """An output folder that cannot be read as a flight (a missing or malformed record)."""


@dataclass(frozen=True)
class Upload:
    """One route the ground station sent to a vehicle, complete (every item was sent)."""

    step: float
    """Mission step when the upload began."""
    cells: tuple[Cell, ...]
    """The route's cells from its route step 0 (item 1, the take-off) on; home and the LAND are left out."""
    start_step: int
    """The mission step of route step 0 (item k + 1 is the cell at ``start_step + k``)."""

    def cell_at(self, step: int) -> Cell | None:
        """The route's cell at a mission step (None outside the route)."""
        k = step - self.start_step
        return self.cells[k] if 0 <= k < len(self.cells) else None


@dataclass
class DroneRecord:
    """One drone as flown: its track and fuel by mission step, its uploads, its marked events."""

    id: str
    sysid: int
    start: Cell
    goal: Cell
    start_step: int
    status: str
    """The report's final status (arrived, parked, landed, lost, failed, ...)."""
    end_step: int | None
    track_step: np.ndarray = field(default_factory=lambda: np.zeros(0))
    """Mission step (fractional) of each position sample."""
    track_xyz: np.ndarray = field(default_factory=lambda: np.zeros((0, 3)))
    """Position in cell units (cell centres at whole numbers): x east, y north, z up."""
    fuel_step: np.ndarray = field(default_factory=lambda: np.zeros(0))
    fuel: np.ndarray = field(default_factory=lambda: np.zeros(0))
    uploads: list[Upload] = field(default_factory=list)
    refuel_steps: list[int] = field(default_factory=list)
    replan_steps: list[int] = field(default_factory=list)

    @property
    def planned(self) -> tuple[Cell, ...]:
        """The first route uploaded (the initial plan)."""
        return self.uploads[0].cells if self.uploads else ()

    def upload_at(self, step: float) -> Upload | None:
        """The newest upload begun by ``step`` (the first one before launch)."""
        current = self.uploads[0] if self.uploads else None
        for upload in self.uploads:
            if upload.step <= step:
                current = upload
        return current

    def position_at(self, step: float) -> tuple[float, float, float] | None:
        """The last position sample at or before ``step`` (None before the first)."""
        i = int(np.searchsorted(self.track_step, step, side="right")) - 1
        if i < 0:
            return None
        x, y, z = self.track_xyz[i]
        return float(x), float(y), float(z)

    def fuel_at(self, step: float) -> float | None:
        i = int(np.searchsorted(self.fuel_step, step, side="right")) - 1
        return None if i < 0 else float(self.fuel[i])


@dataclass(frozen=True)
class TrafficTrack:
    """An ADS-B aircraft as the vehicles reported it."""

    ident: str
    steps: tuple[float, ...]
    xyz: tuple[tuple[float, float, float], ...]


@dataclass(frozen=True)
class ClosureSpan:
    """Cells closed for a span of mission steps (a storm, or an obstacle that appeared: to_step None)."""

    kind: str
    from_step: int
    to_step: int | None
    cells: frozenset[Cell]

    def active(self, step: int) -> bool:
        return self.from_step <= step and (self.to_step is None or step < self.to_step)


@dataclass
class FlightRecord:
    """Everything an output folder says about one flight."""

    out_dir: Path
    mission: Mission
    report: dict[str, Any]
    events: list[dict[str, Any]]
    referee: dict[str, Any] | None
    drones: list[DroneRecord]
    traffic: list[TrafficTrack]
    closures: list[ClosureSpan]
    final_step: int
    t0_source: str
    """How mission steps were told from the tlog: ``SIM_T0`` (the emulator's clock) or ``AUTO`` (wall clock)."""

    @property
    def name(self) -> str:
        return str(self.report.get("mission") or self.mission.name)

    def closed_at(self, step: int) -> frozenset[Cell]:
        cells: set[Cell] = set()
        for span in self.closures:
            if span.active(step):
                cells |= span.cells
        return frozenset(cells)


def save_mission_copy(mission_path: str | Path, out_dir: str | Path) -> Path:
    """Copy the mission file into the output folder, so the folder alone describes its flight."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    target = out / MISSION_COPY
    source = Path(mission_path)
    if source.resolve() != target.resolve():
        target.write_bytes(source.read_bytes())
    return target


def _read_json(path: Path) -> dict[str, Any]:
    try:
        data = json.loads(path.read_text(encoding="utf-8"))
    except FileNotFoundError:
        raise RecordError(f"{path}: no such file (is this a flight's output folder?)") from None
    except json.JSONDecodeError as exc:
        raise RecordError(f"{path}:{exc.lineno}:{exc.colno}: not valid JSON: {exc.msg}") from None
    if not isinstance(data, dict):
        raise RecordError(f"{path}:1:1: expected a JSON object")
    return data


def _read_events(path: Path) -> list[dict[str, Any]]:
    if not path.exists():
        return []
    events = []
    for number, line in enumerate(path.read_text(encoding="utf-8").splitlines(), start=1):
        if not line.strip():
            continue
        try:
            events.append(json.loads(line))
        except json.JSONDecodeError as exc:
            raise RecordError(f"{path}:{number}:{exc.colno}: not valid JSON: {exc.msg}") from None
    return events


def load_flight(out_dir: str | Path, mission_path: str | Path | None = None) -> FlightRecord:
    """Read a flight's output folder.

    Args:
        out_dir: the folder `groundctl fly --out` wrote.
        mission_path: the mission flown; default ``out_dir/mission.yaml`` (folders from before ``fly``
            copied it need this).

    Raises:
        RecordError: a record is missing or malformed (the message names the file).
        MissionError: the mission file does not load.
    """
    out = Path(out_dir)
    if not out.is_dir():
        raise RecordError(f"{out}: no such folder")
    mission_file = Path(mission_path) if mission_path is not None else out / MISSION_COPY
    if not mission_file.is_file():
        raise RecordError(f"{mission_file}: no such file (give the mission flown with --mission)")
    mission = load_mission(mission_file)
    report = _read_json(out / "report.json")
    events = _read_events(out / "events.jsonl")
    referee = _read_json(out / "referee.json") if (out / "referee.json").exists() else None
    drones = _drone_records(mission, report, referee)
    tlog = out / "flight.tlog"
    t0_source = "none"
    traffic: list[TrafficTrack] = []
    if tlog.exists():
        t0_source, traffic = _read_tlog_into(tlog, mission, drones)
    _mark_events(drones, events)
    final_step = int(report.get("final_step") or max((d.end_step or 0 for d in drones), default=0))
    return FlightRecord(out, mission, report, events, referee, drones, traffic, _closures(mission), final_step,
                        t0_source)


def _drone_records(mission: Mission, report: dict[str, Any], referee: dict[str, Any] | None) -> list[DroneRecord]:
    outcomes = {d.get("id"): d for d in report.get("drones", []) if isinstance(d, dict)}
    vehicles = (referee or {}).get("vehicles", {})
    drones = []
    for index, spec in enumerate(mission.drones):
        outcome = outcomes.get(spec.id, {})
        vehicle = vehicles.get(spec.id, {}) if isinstance(vehicles, dict) else {}
        # The emulator gives vehicle i system id i + 1 (docs/emulator.md); the referee says so when it ran.
        sysid = int(vehicle.get("sysid", index + 1))
        goal = outcome.get("goal") or spec.goal
        end = outcome.get("end_step")
        drones.append(DroneRecord(spec.id, sysid, spec.start, Cell(*goal), int(outcome.get("start_step",
                                  spec.start_step)), str(outcome.get("status", "unknown")),
                                  None if end is None else int(end)))
    return drones


def _closures(mission: Mission) -> list[ClosureSpan]:
    spans = [ClosureSpan(c.kind, c.from_step, c.to_step, c.cells) for c in mission.world.closures]
    for event in mission.events:
        if event.kind in ("storm", "obstacle") and event.cells:
            spans.append(ClosureSpan(event.kind, event.step, event.to_step if event.kind == "storm" else None,
                                     event.cells))
    return spans


def _mark_events(drones: list[DroneRecord], events: list[dict[str, Any]]) -> None:
    by_id = {d.id: d for d in drones}
    for event in events:
        drone = by_id.get(str(event.get("drone")))
        if drone is None:
            continue
        if event.get("kind") == "refuel":
            drone.refuel_steps.append(int(event["step"]))
        elif event.get("kind") == "replan":
            drone.replan_steps.append(int(event["step"]))


def _cell_units(frame: Frame, lat_deg: float, lon_deg: float, alt_m: float) -> tuple[float, float, float]:
    east, north, up = frame.geo_to_local_m(lat_deg, lon_deg, alt_m)
    return east / frame.cell_m - 0.5, north / frame.cell_m - 0.5, up / frame.cell_up_m - 0.5


@dataclass
class _PendingUpload:
    wall_s: float
    count: int
    items: dict[int, Any] = field(default_factory=dict)


def _read_tlog_into(path: Path, mission: Mission, drones: list[DroneRecord]) -> tuple[str, list[TrafficTrack]]:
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
    for record in read_tlog(path, _TLOG_TYPES):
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
    """Route cells from a mission as groundctl.mission.route_to_items lays it out (home, take-off, ..., LAND)."""
    if len(items) < 3 or items[0].frame != MAV_FRAME_GLOBAL:
        return ()
    home_alt_m = float(items[0].z)
    cells = []
    for item in items[1:]:
        if item.command == MAV_CMD_NAV_LAND:
            break
        cells.append(frame.geo_to_cell(item.x / 1e7, item.y / 1e7, home_alt_m + float(item.z)))
    return tuple(cells)


__all__ = ["ClosureSpan", "DroneRecord", "FlightRecord", "MissionError", "RecordError", "TrafficTrack", "Upload",
           "load_flight", "save_mission_copy"]
