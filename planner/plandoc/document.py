"""The plan document (``groundctl-plan/1``): a self-contained JSON world with routes (docs/plan-format.md)."""

from __future__ import annotations

import json
import os
import tempfile
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, cast, get_args

import numpy as np

from planner.fleet.table import TRAFFIC_BUFFER
from planner.missionfile.model import DroneSpec, Mission, Traffic
from planner.world.errors import MissionError
from planner.world.grid import Closure, Frame, FuelParams, World
from planner.world.route import Route, RouteResult, RouteStep
from planner.world.types import WAIT, Action, Cell, Objective
from planner.world.wind import WindEpoch, WindSchedule, field_from_cells

FORMAT = "groundctl-plan/1"
OBJECTIVES: tuple[str, ...] = get_args(Objective)


def _cell(cell: Sequence[int] | np.ndarray) -> list[int]:
    return [int(cell[0]), int(cell[1]), int(cell[2])]


def _cells(cells: object) -> list[list[int]]:
    return sorted(_cell(c) for c in cells)  # type: ignore[attr-defined]


def world_document(world: World) -> dict[str, Any]:
    """The ``world`` part of a plan document."""
    frame = world.frame
    alpha = world.alpha
    turbulent = np.argwhere(alpha != 1.0)
    wind = []
    for epoch in world.wind.epochs:
        nonzero = np.argwhere(epoch.field.any(axis=3))
        wind.append(
            {
                "from_step": epoch.from_step,
                "cells": [[*map(int, c), *map(int, epoch.field[tuple(c)])] for c in nonzero],
            }
        )
    return {
        "size": list(world.size),
        "frame": {
            "origin_lat_deg": frame.origin_lat_deg,
            "origin_lon_deg": frame.origin_lon_deg,
            "origin_alt_m": frame.origin_alt_m,
            "cell_m": frame.cell_m,
            "cell_up_m": frame.cell_up_m,
        },
        "blocked": [_cell(c) for c in np.argwhere(world.blocked)],
        "stations": _cells(world.stations),
        "safe_zones": _cells(world.safe_zones),
        "turbulence": [[*_cell(c), float(alpha[tuple(c)])] for c in turbulent],  # type: ignore[index]
        "closures": [
            {"from_step": c.from_step, "to_step": c.to_step, "kind": c.kind, "cells": _cells(c.cells)}
            for c in world.closures
        ],
        "wind": wind,
        "fuel": {"capacity": world.fuel.capacity, "refuel": world.fuel.refuel},
        "separation": world.separation,
    }


def _action(action: Action | None) -> object:
    return "wait" if action == WAIT else list(action)  # type: ignore[arg-type]


def route_document(route: Route) -> list[dict[str, Any]]:
    """A route as the list of step entries (the first one has no action)."""
    entries: list[dict[str, Any]] = []
    for index, step in enumerate(route.steps):
        entry: dict[str, Any] = {"step": step.step, "cell": _cell(step.cell), "fuel": step.fuel}
        if index:
            entry.update(action=_action(step.action), wind=list(step.wind or (0, 0, 0)), burn=step.burn)
        entries.append(entry)
    return entries


def plan_document(
    mission_or_world: Mission | World,
    drones: Sequence[DroneSpec],
    results: Sequence[RouteResult | Route | None],
    *,
    objective: Objective | None = None,
    horizon: int | None = None,
    traffic: Sequence[Traffic] = (),
) -> dict[str, Any]:
    """Build the plan document of ``drones`` and their results (same order).

    Args:
        mission_or_world: the mission (its world is used) or the world the routes were planned in.
        drones: the drones.
        results: per drone a RouteResult, a bare Route, or None (infeasible, no reason known).
        objective: what the routes minimise; None: the mission's ``run.objective``.
        horizon: steps each route had from its first entry to arrive; None: the mission's ``run.horizon``.
        traffic: the aircraft the routes were planned to keep clear of (each with its buffer).

    Returns:
        A JSON-ready dict in the ``groundctl-plan/1`` format.

    Raises:
        ValueError: results and drones differ in number, or a bare World without objective and horizon.
    """
    if isinstance(mission_or_world, Mission):
        world = mission_or_world.world
        objective = mission_or_world.options.objective if objective is None else objective
        horizon = mission_or_world.options.horizon if horizon is None else horizon
    else:
        world = mission_or_world
    if objective is None or horizon is None:
        raise ValueError("a plan document needs the objective and horizon the routes were planned with")
    if len(drones) != len(results):
        raise ValueError(f"{len(drones)} drones but {len(results)} results")
    entries = []
    for drone, result in zip(drones, results, strict=True):
        route = result.route if isinstance(result, RouteResult) else result
        reason = None
        if isinstance(result, RouteResult) and result.infeasible is not None:
            reason = result.infeasible.reason + (
                f": {result.infeasible.detail}" if result.infeasible.detail else ""
            )
        elif route is None:
            reason = "no route"
        entries.append(
            {
                "id": drone.id,
                "start": _cell(drone.start),
                "goal": _cell(drone.goal),
                "start_step": drone.start_step,
                "status": "planned" if route is not None else "infeasible",
                "reason": reason,
                "parked": False,
                "route": route_document(route) if route is not None else [],
            }
        )
    return {
        "format": FORMAT,
        "planning": {"objective": objective, "horizon": horizon, "traffic_buffer": TRAFFIC_BUFFER},
        "world": world_document(world),
        "traffic": [traffic_document(t) for t in traffic],
        "drones": entries,
    }


def traffic_document(traffic: Traffic) -> dict[str, Any]:
    """One aircraft's predicted track: in ``start + k * velocity`` at step ``from_step + k``, to ``to_step``."""
    return {
        "ident": traffic.ident,
        "icao": traffic.icao,
        "start": _cell(traffic.start),
        "velocity": [int(v) for v in traffic.velocity],
        "from_step": traffic.from_step,
        "to_step": traffic.to_step,
    }


def _dumps(value: Any, indent: int = 0) -> str:
    """JSON with one line per route step and per list of cells: readable, yet small."""
    pad = " " * indent
    if isinstance(value, dict) and any(isinstance(v, (dict, list)) and _nested(v) for v in value.values()):
        items = [f"{pad}  {json.dumps(k)}: {_dumps(v, indent + 2).lstrip()}" for k, v in value.items()]
        return pad + "{\n" + ",\n".join(items) + "\n" + pad + "}"
    if isinstance(value, list) and value and all(isinstance(v, dict) for v in value):
        return pad + "[\n" + ",\n".join(_dumps(v, indent + 2) for v in value) + "\n" + pad + "]"
    return pad + json.dumps(value, separators=(", ", ": "), allow_nan=False)


def _nested(value: Any) -> bool:
    if isinstance(value, dict):
        return any(isinstance(v, (dict, list)) for v in value.values())
    return any(isinstance(v, dict) for v in value)


def write_plan_document(path: str | Path, doc: dict[str, Any]) -> None:
    """Write ``doc`` to ``path`` atomically: a temp file in the same directory, fsync, rename."""
    target = Path(path)
    text = _dumps(doc) + "\n"
    handle, temp = tempfile.mkstemp(prefix=f".{target.name}.", suffix=".tmp", dir=target.parent or Path("."))
    try:
        with os.fdopen(handle, "w", encoding="utf-8") as stream:
            stream.write(text)
            stream.flush()
            os.fsync(stream.fileno())
        os.chmod(temp, 0o644)  # mkstemp makes it private; a plan is an ordinary document
        os.replace(temp, target)
    except BaseException:
        Path(temp).unlink(missing_ok=True)
        raise


def _bad(path: str, field: str, message: str) -> MissionError:
    return MissionError(path, 0, 0, field, message)


def world_from_document(data: dict[str, Any], path: str = "<plan>") -> World:
    """Rebuild the World of a plan document's ``world`` part."""
    try:
        size = tuple(int(v) for v in data["size"])
        blocked = np.zeros(size, dtype=bool)
        for cell in data["blocked"]:
            blocked[tuple(cell)] = True
        alpha = np.ones(size, dtype=np.float64)
        for x, y, z, value in data.get("turbulence", []):
            alpha[x, y, z] = float(value)
        epochs = tuple(
            WindEpoch(int(e["from_step"]), field_from_cells(size, e["cells"]))  # type: ignore[arg-type]
            for e in data.get("wind", [])
        )
        closures = tuple(
            Closure(
                int(c["from_step"]),
                None if c["to_step"] is None else int(c["to_step"]),
                frozenset(Cell(*v) for v in c["cells"]),
                c.get("kind", "storm"),
            )
            for c in data.get("closures", [])
        )
        return World(
            size=size,  # type: ignore[arg-type]
            blocked=blocked,
            stations=frozenset(Cell(*c) for c in data.get("stations", [])),
            safe_zones=frozenset(Cell(*c) for c in data.get("safe_zones", [])),
            alpha=alpha,
            closures=closures,
            wind=WindSchedule(size, epochs),  # type: ignore[arg-type]
            fuel=FuelParams(**data["fuel"]),
            frame=Frame(**data["frame"]),
            separation=int(data.get("separation", 0)),
        )
    except (KeyError, TypeError, ValueError, IndexError) as exc:
        raise _bad(path, "world", f"malformed world: {exc!r}") from None


def _route_from(entries: list[dict[str, Any]]) -> Route:
    steps = []
    for entry in entries:
        action = entry.get("action")
        steps.append(
            RouteStep(
                int(entry["step"]),
                Cell(*entry["cell"]),
                float(entry["fuel"]),
                None if action is None else (WAIT if action == "wait" else tuple(action)),
                None if "wind" not in entry else tuple(entry["wind"]),
                float(entry.get("burn", 0.0)),
            )
        )
    return Route(tuple(steps))


@dataclass(frozen=True)
class PlanFile:
    """A plan document as read back (:func:`read_plan`)."""

    world: World
    drones: list[tuple[DroneSpec, Route | None]]
    """Per drone its spec and route (None when infeasible), in the document's order."""
    objective: Objective | None
    """What the routes minimise; None in a document written before the field existed."""
    horizon: int | None
    """Steps each route had from its first entry to arrive; None in a document written before the field."""
    parked: dict[str, Cell] = field(default_factory=dict)
    """Drones whose route ends on a pad instead of their goal, and the pad."""
    traffic: list[Traffic] = field(default_factory=list)
    """The aircraft the routes keep clear of (empty in a document written before the field existed)."""


def read_plan(path: str | Path) -> PlanFile:
    """Read a plan document back, with its planning parameters and parked drones.

    Documents without ``planning`` or ``parked`` (written before those fields) are read too.

    Raises:
        MissionError: the file is missing, not JSON, or not a ``groundctl-plan/1`` document.
    """
    name = str(path)
    try:
        data = json.loads(Path(path).read_text(encoding="utf-8"))
    except FileNotFoundError:
        raise _bad(name, "", "no such file") from None
    except (OSError, ValueError) as exc:
        raise _bad(name, "", f"not a JSON plan document: {exc}") from None
    if not isinstance(data, dict) or data.get("format") != FORMAT:
        raise _bad(name, "format", f"expected {FORMAT!r}")
    world = world_from_document(data.get("world", {}), name)
    drones: list[tuple[DroneSpec, Route | None]] = []
    parked: dict[str, Cell] = {}
    for index, entry in enumerate(data.get("drones", [])):
        try:
            spec = DroneSpec(
                str(entry["id"]), Cell(*entry["start"]), Cell(*entry["goal"]), int(entry.get("start_step", 0))
            )
            route = _route_from(entry["route"]) if entry.get("status") == "planned" else None
            if entry.get("parked"):
                parked[spec.id] = Cell(*entry["parked_at"])
        except (KeyError, TypeError, ValueError) as exc:
            raise _bad(name, f"drones[{index}]", f"malformed drone: {exc!r}") from None
        drones.append((spec, route))
    planning = data.get("planning") or {}
    objective = planning.get("objective")
    if objective not in (None, *OBJECTIVES):
        raise _bad(name, "planning.objective", f"expected one of {OBJECTIVES}, not {objective!r}")
    horizon = planning.get("horizon")
    if horizon is not None and (not isinstance(horizon, int) or isinstance(horizon, bool) or horizon < 0):
        raise _bad(name, "planning.horizon", f"expected a whole number of steps >= 0, not {horizon!r}")
    traffic: list[Traffic] = []
    for index, item in enumerate(data.get("traffic", [])):
        try:
            velocity = tuple(int(v) for v in item["velocity"])
            traffic.append(
                Traffic(str(item["ident"]), int(item["icao"]), Cell(*item["start"]), velocity,  # type: ignore[arg-type]
                        int(item["from_step"]), int(item["to_step"]))
            )
        except (KeyError, TypeError, ValueError) as exc:
            raise _bad(name, f"traffic[{index}]", f"malformed aircraft: {exc!r}") from None
    return PlanFile(world, drones, cast("Objective | None", objective), horizon, parked, traffic)


def read_plan_document(path: str | Path) -> tuple[World, list[tuple[DroneSpec, Route | None]]]:
    """Read a plan document back: the world and, per drone, its spec and route (None when infeasible).

    :func:`read_plan` gives the planning parameters and the parked drones as well.

    Raises:
        MissionError: the file is missing, not JSON, or not a ``groundctl-plan/1`` document.
    """
    plan = read_plan(path)
    return plan.world, plan.drones
