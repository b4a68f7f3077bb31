"""The mission loader: YAML text to a checked Mission (schema in docs/missions.md)."""

from __future__ import annotations

import os
import re
from pathlib import Path

import numpy as np
import yaml

import planner.missionfile.events as mission_events
import planner.missionfile.fleetgen as fleetgen
from planner.missionfile.model import ArdupilotSpec, BatteryMap, DroneSpec, Mission, RunOptions
from planner.missionfile.schema import At, Checker
from planner.world.errors import MissionError
from planner.world.grid import Frame, FuelParams, World
from planner.world.types import Cell

Size = tuple[int, int, int]

TOP_LEVEL = (
    "name",
    "description",
    "grid",
    "obstacles",
    "stations",
    "safe_zones",
    "storms",
    "turbulence",
    "wind",
    "fuel",
    "separation",
    "fleet",
    "events",
    "run",
    "ardupilot",
    "battery",
)
MAX_GRID_SIDE = 256
"""Larger grids are almost certainly a typo (and would not fit the search's memory anyway)."""
PLAN_BYTES_PER_CELL_EPOCH = 1700
"""Peak memory of a fleet plan per grid cell and wind epoch in force over the horizon, measured: a 64^3 grid
with 8 epochs peaked at 3.55 GB (`/usr/bin/time -f %M groundctl plan`), with 2 epochs at 1.17 GB."""
PLAN_BYTES_PER_CELL = 1450
"""The same measurement's part that does not grow with the wind epochs."""
MEMORY_BUDGET_FRACTION = 0.5
"""A mission whose estimated plan memory exceeds this share of the machine's memory is refused on load."""
RATE_RANGE = (0.01, 1000.0)
"""run.rate (emulator steps per wall second) the emulator and the ground station can keep, both ends."""
STEP_S_RANGE = (0.01, 3600.0)
MAX_MISSION_TIME_S = 30 * 86400.0
"""horizon x step_s stays within 30 days: MAVLink's millisecond clocks (uint32) wrap after 49.7."""
MAX_ORIGIN_ALT_M = (-500.0, 9000.0)
CELL_M_RANGE = (0.1, 1000.0)
MAX_EXTENT_M = 200_000.0
"""The grid spans at most 200 km a side (the flat-earth frame is only good at these sizes)."""
MAX_TOP_ALT_M = 20_000.0
MAX_FUEL = 100_000.0
MAX_HORIZON = 100_000


def safe_name(text: str) -> str:
    """``text`` as a mission name (a file stem may hold spaces or other characters a folder should not)."""
    name = re.sub(r"[^A-Za-z0-9_.-]", "_", text)[:64].lstrip(".-")
    return name or "mission"


def load_mission(path: str | Path) -> Mission:
    """Read and check a mission file.

    Args:
        path: the YAML file.

    Returns:
        The checked mission.

    Raises:
        MissionError: the file is missing, unreadable or malformed; the message names file, line, field.
    """
    name = str(path)
    try:
        text = Path(path).read_text(encoding="utf-8")
    except FileNotFoundError:
        raise MissionError(name, 0, 0, "", "no such file") from None
    except (OSError, UnicodeDecodeError) as exc:
        raise MissionError(name, 0, 0, "", f"cannot read: {exc}") from None
    return parse_mission(text, name)


def parse_mission(text: str, path: str) -> Mission:
    """Check mission YAML ``text`` (``path`` is only used in messages and ``Mission.path``).

    Raises:
        MissionError: the text is malformed.
    """
    check = Checker(path)
    root = check.compose(text)
    top = check.mapping(root, TOP_LEVEL, ("grid", "fleet"), extensions=True)
    name = check.mission_name(top["name"]) if "name" in top else safe_name(Path(path).stem)
    if "description" in top:
        check.string(top["description"])
    size, frame = _grid(check, top["grid"])
    _check_memory(check, top["grid"], size, 1)  # before anything of that size is allocated
    fuel = _fuel(check, top.get("fuel"))
    separation = check.choice_int(top["separation"], (0, 1)) if "separation" in top else 0
    options = _run(check, top.get("run"))

    obstacle_fields, blocked_cells = (
        mission_events.region(check, top["obstacles"], size, ("density", "seed"), required=False)
        if "obstacles" in top
        else ({}, frozenset())
    )
    blocked = np.zeros(size, dtype=bool)
    for cell in blocked_cells:
        blocked[cell] = True
    stations, station_gen = _pads(check, top.get("stations"), size, blocked)
    safe_zones, safe_gen = _pads(check, top.get("safe_zones"), size, blocked)
    closures = mission_events.storms(check, top.get("storms"), size)
    alpha = _turbulence(check, top.get("turbulence"), size)

    fleet = check.mapping(top["fleet"], ("drones", "generate"))
    if not fleet:
        raise check.error(top["fleet"], "needs drones: [...] and/or generate: {count: ...}")
    drones = _drones(check, fleet.get("drones"), size, blocked, closures, options.horizon)
    protected = {*stations, *safe_zones, *(d.start for d in drones), *(d.goal for d in drones)}

    if "density" in obstacle_fields:
        density = check.number(obstacle_fields["density"], minimum=0, maximum=0.9)
        seed = check.seed(obstacle_fields["seed"]) if "seed" in obstacle_fields else 0
        try:
            blocked = fleetgen.seeded_obstacles(blocked, density, seed, protected)
        except fleetgen.GenerationError as exc:
            raise check.error(obstacle_fields["density"], str(exc)) from None
    elif "seed" in obstacle_fields:
        raise check.error(obstacle_fields["seed"], "seed needs a density")
    stations = stations + _generate_pads(check, station_gen, blocked, protected)
    protected |= set(stations)
    safe_zones = safe_zones + _generate_pads(check, safe_gen, blocked, protected)
    protected |= set(safe_zones)

    wind = mission_events.wind_model(check, top.get("wind"), size)
    if "generate" in fleet:
        stormy = {cell for closure in closures if closure.active(0) for cell in closure.cells}
        drones = drones + _generate(
            check, fleet["generate"], blocked, alpha, stations, fuel, protected | stormy, drones, options.horizon
        )
    if not drones:
        raise check.error(top["fleet"], "the fleet has no drones")
    events = mission_events.events(check, top.get("events"), size, drones, blocked)
    world = World(
        size=size,
        blocked=blocked,
        stations=frozenset(stations),
        safe_zones=frozenset(safe_zones),
        alpha=alpha,
        closures=closures,
        wind=wind,
        fuel=fuel,
        frame=frame,
        separation=separation,
    )
    ardupilot = _ardupilot(check, top["ardupilot"], path) if "ardupilot" in top else None
    battery = _battery(check, top["battery"]) if "battery" in top else None
    _check_memory(check, top["grid"], size, len(world.wind.epochs))
    return Mission(path=path, name=name, world=world, drones=drones, events=events, options=options,
                   ardupilot=ardupilot, battery=battery)


def _ardupilot(check: Checker, at: At, path: str) -> ArdupilotSpec:
    fields = check.mapping(at, ("binary", "speedup", "defaults"))
    here = Path(path).parent

    def file(key: str) -> str | None:
        if key not in fields:
            return None
        return str((here / check.string(fields[key])).resolve())

    speedup = check.number(fields["speedup"], above=0, maximum=100) if "speedup" in fields else 1.0
    return ArdupilotSpec(binary=file("binary"), speedup=speedup, defaults=file("defaults"))


def _battery(check: Checker, at: At) -> BatteryMap:
    fields = check.mapping(at, ("mah_per_unit", "percent_per_unit", "tolerance"))
    if ("mah_per_unit" in fields) == ("percent_per_unit" in fields):
        raise check.error(at, "give exactly one of mah_per_unit and percent_per_unit")
    mah = check.number(fields["mah_per_unit"], above=0) if "mah_per_unit" in fields else None
    pct = check.number(fields["percent_per_unit"], above=0, maximum=100) if "percent_per_unit" in fields else None
    tolerance = check.number(fields["tolerance"], minimum=0) if "tolerance" in fields else 1.0
    return BatteryMap(mah_per_unit=mah, percent_per_unit=pct, tolerance=tolerance)


def plan_memory_bytes(size: Size, wind_epochs: int) -> int:
    """The fleet plan's estimated peak memory (PLAN_BYTES_PER_CELL and _PER_CELL_EPOCH, measured)."""
    return size[0] * size[1] * size[2] * (PLAN_BYTES_PER_CELL + PLAN_BYTES_PER_CELL_EPOCH * max(1, wind_epochs))


def machine_memory_bytes() -> int:
    """Physical memory of this machine (a large number where it cannot be read)."""
    try:
        return int(os.sysconf("SC_PHYS_PAGES")) * int(os.sysconf("SC_PAGE_SIZE"))
    except (ValueError, OSError, AttributeError):
        return 1 << 40


def _check_memory(check: Checker, grid: At, size: Size, wind_epochs: int) -> None:
    need = plan_memory_bytes(size, wind_epochs)
    budget = MEMORY_BUDGET_FRACTION * machine_memory_bytes()
    if need > budget:
        nx, ny, nz = size
        raise check.error(grid, f"a {nx}x{ny}x{nz} grid with {wind_epochs} wind epoch(s) needs about "
                                f"{need / 2**30:.1f} GiB to plan, more than {budget / 2**30:.1f} GiB "
                                f"({MEMORY_BUDGET_FRACTION:.0%} of this machine's memory)")


def _grid(check: Checker, at: At) -> tuple[Size, Frame]:
    fields = check.mapping(at, ("size", "frame"), ("size",))
    size = check.triple(fields["size"])
    if any(not 1 <= n <= MAX_GRID_SIDE for n in size):
        raise check.error(fields["size"], f"each side must be 1..{MAX_GRID_SIDE}, got {list(size)}")
    if "frame" not in fields:
        return size, Frame()
    frame = check.mapping(
        fields["frame"], ("origin_lat_deg", "origin_lon_deg", "origin_alt_m", "cell_m", "cell_up_m")
    )
    default = Frame()
    bounds = {
        "origin_lat_deg": {"minimum": -89.0, "maximum": 89.0},
        "origin_lon_deg": {"minimum": -180.0, "maximum": 180.0},
        "origin_alt_m": {"minimum": MAX_ORIGIN_ALT_M[0], "maximum": MAX_ORIGIN_ALT_M[1]},
        "cell_m": {"minimum": CELL_M_RANGE[0], "maximum": CELL_M_RANGE[1]},
        "cell_up_m": {"minimum": CELL_M_RANGE[0], "maximum": CELL_M_RANGE[1]},
    }
    values = {
        key: check.number(frame[key], **bounds[key]) if key in frame else getattr(default, key)
        for key in bounds
    }
    if max(size[0], size[1]) * values["cell_m"] > MAX_EXTENT_M:
        raise check.error(frame.get("cell_m", fields["size"]),
                          f"the grid spans {max(size[0], size[1]) * values['cell_m'] / 1000:g} km, "
                          f"more than {MAX_EXTENT_M / 1000:g} km")
    top_m = values["origin_alt_m"] + size[2] * values["cell_up_m"]
    if top_m > MAX_TOP_ALT_M:
        raise check.error(frame.get("cell_up_m", fields["size"]),
                          f"the grid's top is at {top_m:g} m, above {MAX_TOP_ALT_M:g} m")
    return size, Frame(**values)


def _fuel(check: Checker, at: At | None) -> FuelParams:
    if at is None:
        return FuelParams()
    fields = check.mapping(at, ("capacity", "refuel"))
    capacity = check.number(fields["capacity"], above=0, maximum=MAX_FUEL) if "capacity" in fields else 20.0
    refuel = check.number(fields["refuel"], minimum=0, maximum=MAX_FUEL) if "refuel" in fields else 10.0
    return FuelParams(capacity=capacity, refuel=refuel)


def _run(check: Checker, at: At | None) -> RunOptions:
    if at is None:
        return RunOptions()
    fields = check.mapping(at, ("step_s", "rate", "horizon", "objective", "lead_steps", "seed"))
    default = RunOptions()
    options = RunOptions(
        step_s=check.number(fields["step_s"], minimum=STEP_S_RANGE[0], maximum=STEP_S_RANGE[1])
        if "step_s" in fields
        else default.step_s,
        rate=check.number(fields["rate"], minimum=RATE_RANGE[0], maximum=RATE_RANGE[1])
        if "rate" in fields
        else default.rate,
        horizon=check.integer(fields["horizon"], minimum=1, maximum=MAX_HORIZON)
        if "horizon" in fields
        else default.horizon,
        objective=check.choice(fields["objective"], ("fuel", "steps"))
        if "objective" in fields  # type: ignore[arg-type]
        else default.objective,
        lead_steps=check.integer(fields["lead_steps"], minimum=0)
        if "lead_steps" in fields
        else default.lead_steps,
        seed=check.seed(fields["seed"]) if "seed" in fields else default.seed,
    )
    if options.horizon * options.step_s > MAX_MISSION_TIME_S:
        raise check.error(fields.get("horizon", at), f"horizon x step_s is {options.horizon * options.step_s:g} s, "
                          f"more than {MAX_MISSION_TIME_S / 86400:g} days")
    return options


def _pads(
    check: Checker, at: At | None, size: Size, blocked: np.ndarray
) -> tuple[tuple[Cell, ...], At | None]:
    """Explicit pad cells, and the node asking for seeded ones (``{cells, count, seed, altitude}``)."""
    if at is None:
        return (), None
    generate: At | None = None
    if isinstance(at.node, yaml.SequenceNode):
        items = check.sequence(at)
    else:
        fields = check.mapping(at, ("cells", "count", "seed", "altitude"))
        items = check.sequence(fields["cells"]) if "cells" in fields else []
        generate = at if "count" in fields else None
    cells = []
    for item in items:
        cell = check.cell(item, size)
        if blocked[cell]:
            raise check.error(item, f"pad {tuple(cell)} is inside an obstacle")
        cells.append(cell)
    return tuple(cells), generate


def _generate_pads(check: Checker, at: At | None, blocked: np.ndarray, taken: set[Cell]) -> tuple[Cell, ...]:
    if at is None:
        return ()
    fields = check.mapping(at, ("cells", "count", "seed", "altitude"))
    count = check.integer(fields["count"], minimum=0)
    seed = check.seed(fields["seed"]) if "seed" in fields else 0
    altitude = _altitude(check, fields.get("altitude"), blocked.shape[2])
    try:
        return tuple(fleetgen.spread_cells(blocked, count, seed, taken, altitude))
    except fleetgen.GenerationError as exc:
        raise check.error(fields["count"], str(exc)) from None


def _altitude(check: Checker, at: At | None, nz: int) -> tuple[int, int] | None:
    if at is None:
        return None
    items = check.sequence(at)
    if len(items) != 2:
        raise check.error(at, "expected [z_min, z_max]")
    low, high = (check.integer(item, minimum=0, maximum=nz - 1) for item in items)
    if high < low:
        raise check.error(at, f"z_max {high} is below z_min {low}")
    return low, high


def _turbulence(check: Checker, at: At | None, size: Size) -> np.ndarray:
    """Turbulence zones; where zones overlap the largest alpha applies (the cautious reading)."""
    alpha = np.ones(size, dtype=np.float64)
    for item in check.sequence(at) if at is not None else []:
        fields, cells = mission_events.region(check, item, size, ("alpha",))
        value = check.number(fields["alpha"], above=1.0, maximum=100.0) if "alpha" in fields else 1.5
        for cell in cells:
            alpha[cell] = max(alpha[cell], value)
    return alpha


def _drones(
    check: Checker, at: At | None, size: Size, blocked: np.ndarray, closures: tuple[object, ...], horizon: int
) -> tuple[DroneSpec, ...]:
    drones: list[DroneSpec] = []
    seen: dict[str, int] = {}
    starts: dict[tuple[Cell, int], str] = {}
    for item in check.sequence(at) if at is not None else []:
        fields = check.mapping(
            item, ("id", "start", "goal", "start_step", "endpoint"), ("id", "start", "goal")
        )
        drone_id = check.name(fields["id"])
        if drone_id in seen:
            raise check.error(
                fields["id"], f"duplicate drone id {drone_id!r} (first on line {seen[drone_id]})"
            )
        seen[drone_id] = fields["id"].line
        start_step = (check.integer(fields["start_step"], minimum=0, maximum=horizon - 1)
                      if "start_step" in fields else 0)
        start, goal = check.cell(fields["start"], size), check.cell(fields["goal"], size)
        for role, cell in (("start", start), ("goal", goal)):
            if blocked[cell]:
                raise check.error(fields[role], f"{role} {tuple(cell)} is inside an obstacle")
        if any(c.active(start_step) and start in c.cells for c in closures):  # type: ignore[attr-defined]
            raise check.error(fields["start"], f"start {tuple(start)} is inside a storm at step {start_step}")
        if goal == start:
            raise check.error(fields["goal"], "goal is the start cell")
        if (start, start_step) in starts:
            raise check.error(
                fields["start"],
                f"start {tuple(start)} at step {start_step} is taken by drone "
                f"{starts[(start, start_step)]!r}",
            )
        starts[(start, start_step)] = drone_id
        endpoint = None
        if "endpoint" in fields and not fields["endpoint"].is_null:
            endpoint = check.string(fields["endpoint"])
        drones.append(DroneSpec(drone_id, start, goal, start_step, endpoint))
    return tuple(drones)


def _generate(
    check: Checker,
    at: At,
    blocked: np.ndarray,
    alpha: np.ndarray,
    stations: tuple[Cell, ...],
    fuel: FuelParams,
    taken: set[Cell],
    explicit: tuple[DroneSpec, ...],
    horizon: int,
) -> tuple[DroneSpec, ...]:
    fields = check.mapping(
        at,
        (
            "count",
            "seed",
            "min_distance",
            "max_distance",
            "altitude",
            "fuel_margin",
            "id_prefix",
            "start_step",
        ),
        ("count",),
    )
    count = check.integer(fields["count"], minimum=1, maximum=10000)
    min_distance = check.integer(fields["min_distance"], minimum=1) if "min_distance" in fields else 1
    max_distance = (
        check.integer(fields["max_distance"], minimum=min_distance) if "max_distance" in fields else None
    )
    margin = check.number(fields["fuel_margin"], minimum=0, maximum=0.9) if "fuel_margin" in fields else 0.25
    prefix = check.string(fields["id_prefix"]) if "id_prefix" in fields else "d"
    start_step = check.integer(fields["start_step"], minimum=0, maximum=horizon - 1) if "start_step" in fields else 0
    try:
        pairs = fleetgen.generate_fleet(
            blocked,
            alpha,
            stations,
            fuel.capacity,
            count,
            check.seed(fields["seed"]) if "seed" in fields else 0,
            taken=taken,
            min_distance=min_distance,
            max_distance=max_distance,
            altitude=_altitude(check, fields.get("altitude"), blocked.shape[2]),
            fuel_margin=margin,
        )
    except fleetgen.GenerationError as exc:
        raise check.error(fields["count"], str(exc)) from None
    used = {d.id for d in explicit}
    result = []
    number = 1
    for start, goal in pairs:
        while f"{prefix}{number}" in used:
            number += 1
        used.add(f"{prefix}{number}")
        result.append(DroneSpec(f"{prefix}{number}", start, goal, start_step))
    return tuple(result)
