"""The time-varying parts of a mission file: the wind model, storms and timed events (docs/missions.md)."""

from __future__ import annotations

import numpy as np
import yaml

from planner.missionfile.model import DroneSpec, Event, Traffic
from planner.missionfile.schema import At, Checker
from planner.world.grid import Closure
from planner.world.types import Cell
from planner.world.wind import WindEpoch, WindSchedule, calm, field_from_cells, seeded_schedule

Size = tuple[int, int, int]

WIND_MODELS = ("calm", "seeded", "schedule")
EVENT_TYPES = ("wind", "storm", "obstacle", "traffic", "goal")
_EVENT_COMMON = ("type", "step", "announced", "notice_steps")


def region(
    check: Checker, at: At, size: Size, extra: tuple[str, ...] = (), *, required: bool = True
) -> tuple[dict[str, At], frozenset[Cell]]:
    """A mapping with ``cells`` and/or ``boxes`` (inclusive min/max corners) plus ``extra`` keys.

    Returns the mapping's fields and the cells it covers.
    """
    fields = check.mapping(at, ("cells", "boxes", *extra))
    cells: set[Cell] = set()
    for item in check.sequence(fields["cells"]) if "cells" in fields else []:
        cells.add(check.cell(item, size))
    for item in check.sequence(fields["boxes"]) if "boxes" in fields else []:
        box = check.mapping(item, ("min", "max"), ("min", "max"))
        low, high = check.cell(box["min"], size), check.cell(box["max"], size)
        if any(a > b for a, b in zip(low, high, strict=True)):
            raise check.error(box["max"], f"box max {tuple(high)} is below min {tuple(low)} in some axis")
        for x in range(low.x, high.x + 1):
            for y in range(low.y, high.y + 1):
                for z in range(low.z, high.z + 1):
                    cells.add(Cell(x, y, z))
    if required and not cells:
        raise check.error(at, "needs at least one cell (cells: [[x, y, z]] or boxes: [{min, max}])")
    return fields, frozenset(cells)


def wind_field(check: Checker, fields: dict[str, At], size: Size) -> np.ndarray:
    """A field from ``prevailing: [wx, wy, wz]`` plus per-cell ``cells: [[x, y, z, wx, wy, wz]]``."""
    prevailing = check.vector(fields["prevailing"]) if "prevailing" in fields else (0, 0, 0)
    cells = []
    for item in check.sequence(fields["cells"]) if "cells" in fields else []:
        values = check.sequence(item)
        if len(values) != 6:
            raise check.error(item, f"expected [x, y, z, wx, wy, wz], got {len(values)} items")
        x, y, z = (check.integer(v) for v in values[:3])
        check.inside(item, (x, y, z), size)
        wind = tuple(check.integer(v, minimum=-1, maximum=1) for v in values[3:])
        cells.append((x, y, z, *wind))
    return field_from_cells(size, cells, prevailing)  # type: ignore[arg-type]


def wind_model(check: Checker, at: At | None, size: Size) -> WindSchedule:
    """The ``wind`` section: calm, seeded or an explicit schedule."""
    if at is None:
        return calm(size)
    model_at = check.mapping(
        at,
        ("model", "seed", "period", "epochs", "bands", "variation", "calm_probability", "vertical"),
        ("model",),
    )["model"]
    model = check.choice(model_at, WIND_MODELS)
    if model == "calm":
        check.mapping(at, ("model",))
        return calm(size)
    if model == "seeded":
        fields = check.mapping(
            at, ("model", "seed", "period", "epochs", "bands", "variation", "calm_probability", "vertical")
        )
        return seeded_schedule(
            size,
            seed=check.seed(fields["seed"]) if "seed" in fields else 0,
            period=check.integer(fields["period"], minimum=1, maximum=10_000) if "period" in fields else 5,
            epochs=check.integer(fields["epochs"], minimum=1, maximum=1000) if "epochs" in fields else 40,
            bands=check.integer(fields["bands"], minimum=1, maximum=size[2]) if "bands" in fields else 3,
            variation=check.number(fields["variation"], minimum=0, maximum=1)
            if "variation" in fields
            else 0.1,
            calm_probability=(
                check.number(fields["calm_probability"], minimum=0, maximum=1)
                if "calm_probability" in fields
                else 0.3
            ),
            vertical=check.boolean(fields["vertical"]) if "vertical" in fields else False,
        )
    fields = check.mapping(at, ("model", "epochs"), ("epochs",))
    epochs: list[WindEpoch] = []
    for item in check.sequence(fields["epochs"], min_items=1):
        epoch = check.mapping(item, ("from_step", "prevailing", "cells"), ("from_step",))
        step = check.integer(epoch["from_step"], minimum=0)
        if epochs and step <= epochs[-1].from_step:
            raise check.error(
                epoch["from_step"],
                f"from_step must increase (previous epoch starts at {epochs[-1].from_step})",
            )
        epochs.append(WindEpoch(step, wind_field(check, epoch, size)))
    return WindSchedule(size, tuple(epochs))


def storms(check: Checker, at: At | None, size: Size) -> tuple[Closure, ...]:
    """The ``storms`` section: zones closed for ``from_step <= s < to_step`` (to_step null: open-ended)."""
    result = []
    for item in check.sequence(at) if at is not None else []:
        fields, cells = region(check, item, size, ("from_step", "to_step"))
        start = check.integer(fields["from_step"], minimum=0) if "from_step" in fields else 0
        end = _to_step(check, fields.get("to_step"), start, "from_step")
        result.append(Closure(start, end, cells, "storm"))
    return tuple(result)


def _to_step(check: Checker, at: At | None, start: int, start_name: str) -> int | None:
    if at is None or at.is_null:
        return None
    end = check.integer(at)
    if end <= start:
        raise check.error(at, f"to_step {end} must be greater than {start_name} {start}")
    return end


def events(
    check: Checker, at: At | None, size: Size, drones: tuple[DroneSpec, ...], blocked: np.ndarray
) -> tuple[Event, ...]:
    """The ``events`` section, in file order (consumers sort by step when they need to)."""
    ids = {d.id for d in drones}
    result = []
    for item in check.sequence(at) if at is not None else []:
        if not isinstance(item.node, yaml.MappingNode):
            check.mapping(item, ())  # raises the "expected a mapping" error
        kind_at = next(
            (At(v, f"{item.field}.type") for k, v in item.node.value if getattr(k, "value", None) == "type"),
            None,
        )
        if kind_at is None:
            raise check.error(item.child(item.node, "type"), "required field is missing")
        kind = check.choice(kind_at, EVENT_TYPES)
        result.append(_event(check, item, kind, size, ids, blocked))
    return tuple(result)


def _event(check: Checker, item: At, kind: str, size: Size, ids: set[str], blocked: np.ndarray) -> Event:
    extra = {
        "wind": ("prevailing", "cells"),
        "storm": ("cells", "boxes", "to_step"),
        "obstacle": ("cells", "boxes"),
        "traffic": ("ident", "icao", "start", "velocity", "duration_steps"),
        "goal": ("drone", "goal"),
    }[kind]
    required = {
        "traffic": ("ident", "icao", "start", "velocity", "duration_steps"),
        "goal": ("drone", "goal"),
        "storm": ("to_step",),
    }.get(kind, ())
    fields = check.mapping(item, (*_EVENT_COMMON, *extra), ("step", *required))
    step = check.integer(fields["step"], minimum=0)
    announced = check.boolean(fields["announced"]) if "announced" in fields else True
    notice = check.integer(fields["notice_steps"], minimum=0) if "notice_steps" in fields else 0
    if notice > step:
        raise check.error(
            fields["notice_steps"], f"notice_steps {notice} reaches before step 0 (step is {step})"
        )
    common = {"kind": kind, "step": step, "announced": announced, "notice_steps": notice, "line": item.line}
    if kind == "wind":
        return Event(**common, wind=WindEpoch(step, wind_field(check, fields, size)))  # type: ignore[arg-type]
    if kind in ("storm", "obstacle"):
        cell_fields = {k: v for k, v in fields.items() if k in ("cells", "boxes")}
        if not cell_fields:
            raise check.error(item, "needs at least one cell (cells: [[x, y, z]] or boxes: [{min, max}])")
        _, cells = region(check, item, size, tuple(k for k in fields if k not in ("cells", "boxes")))
        to_step = _to_step(check, fields["to_step"], step, "step") if kind == "storm" else None
        if kind == "storm" and to_step is None:
            raise check.error(fields["to_step"], "a storm needs a to_step (use an obstacle event for good)")
        return Event(**common, cells=cells, to_step=to_step)  # type: ignore[arg-type]
    if kind == "traffic":
        duration = check.integer(fields["duration_steps"], minimum=1)
        traffic = Traffic(
            ident=check.name(fields["ident"]),
            icao=check.integer(fields["icao"], minimum=0, maximum=0xFFFFFF),
            start=check.cell(fields["start"], size),
            velocity=check.vector(fields["velocity"]),
            from_step=step,
            to_step=step + duration,
        )
        return Event(**common, traffic=traffic, to_step=step + duration)  # type: ignore[arg-type]
    drone = check.name(fields["drone"])
    if drone not in ids:
        raise check.error(fields["drone"], f"unknown drone {drone!r} (fleet has: {', '.join(sorted(ids))})")
    goal = check.cell(fields["goal"], size)
    if blocked[goal]:
        raise check.error(fields["goal"], f"goal {tuple(goal)} is inside an obstacle")
    return Event(**common, drone=drone, goal=goal)  # type: ignore[arg-type]
