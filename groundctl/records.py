"""A recorded flight read back from its output folder: mission, report, events, and the tlog's tracks and uploads.

Everything here comes from the files `groundctl fly` writes (docs/outputs.md), never from the controller:
``mission.yaml`` (the mission flown, copied there by ``fly``), ``report.json``, ``events.jsonl``,
``referee.json`` (with the emulator) and ``flight.tlog`` (every MAVLink packet, read with pymavlink).
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

from groundctl.flight_record import ClosureSpan, DroneRecord, FlightRecord, RecordError, TrafficTrack, Upload
from groundctl.records_tlog import read_tlog_into
from planner.missionfile.loader import load_mission
from planner.missionfile.model import Mission
from planner.world.errors import MissionError
from planner.world.types import Cell

MISSION_COPY = "mission.yaml"
"""The mission file as flown, beside the other records (written by ``save_mission_copy``)."""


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
        t0_source, traffic = read_tlog_into(tlog, mission, drones)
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


__all__ = ["MISSION_COPY", "ClosureSpan", "DroneRecord", "FlightRecord", "MissionError", "RecordError",
           "TrafficTrack", "Upload", "load_flight", "save_mission_copy"]
