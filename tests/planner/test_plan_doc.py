"""The plan document: its format, an independent re-check from the JSON alone, round trip, atomic writes."""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from planner.astar import plan_route
from planner.errors import MissionError
from planner.mission import load_mission
from planner.plan_doc import FORMAT, plan_document, read_plan_document, write_plan_document
from planner.route import Infeasible, RouteQuery, RouteResult
from planner.validate import validate_route

DATA = Path(__file__).resolve().parents[1] / "data" / "missions"


@pytest.fixture(scope="module")
def planned() -> tuple[Any, list[RouteResult]]:
    mission = load_mission(DATA / "tiny.yaml")
    results = [
        plan_route(mission.world, RouteQuery(d.start, d.goal, d.start_step, horizon=mission.options.horizon))
        for d in mission.drones
    ]
    assert all(r.ok for r in results)
    return mission, results


def recheck(doc: dict[str, Any]) -> list[str]:
    """Re-check every route from the document alone, reading the format as docs/plan-format.md states it.

    Deliberately shares no code with the planner: this is what an independent program would do.
    """
    world = doc["world"]
    size = world["size"]
    blocked = {tuple(c) for c in world["blocked"]}
    stations = {tuple(c) for c in world["stations"]}
    pads = stations | {tuple(c) for c in world["safe_zones"]}
    alpha = {tuple(t[:3]): t[3] for t in world["turbulence"]}
    capacity, refuel = world["fuel"]["capacity"], world["fuel"]["refuel"]

    def wind(cell: tuple[int, ...], step: int) -> tuple[int, ...]:
        current: dict[tuple[int, ...], tuple[int, ...]] = {}
        for epoch in world["wind"]:
            if epoch["from_step"] <= step:
                current = {tuple(c[:3]): tuple(c[3:]) for c in epoch["cells"]}
        return current.get(cell, (0, 0, 0))

    def is_open(cell: tuple[int, ...], step: int) -> bool:
        if not all(0 <= v < n for v, n in zip(cell, size, strict=True)) or cell in blocked:
            return False
        return not any(
            c["from_step"] <= step
            and (c["to_step"] is None or step < c["to_step"])
            and list(cell) in c["cells"]
            for c in world["closures"]
        )

    problems = []
    for drone in doc["drones"]:
        route = drone["route"]
        if drone["status"] != "planned":
            continue
        if route[0]["cell"] != drone["start"] or route[-1]["cell"] != drone["goal"]:
            problems.append(f"{drone['id']}: route does not join start and goal")
        if route[0]["fuel"] != capacity or route[0]["step"] != drone["start_step"]:
            problems.append(f"{drone['id']}: does not start full at its start step")
        for before, after in zip(route, route[1:], strict=False):
            t, cell, fuel = before["step"], tuple(before["cell"]), before["fuel"]
            if after["action"] == "wait":
                landing, burn, w = cell, 0.0, (0, 0, 0)
                ok = cell in pads and is_open(cell, t + 1)
            else:
                move = tuple(after["action"])
                intended = tuple(c + m for c, m in zip(cell, move, strict=True))
                w = wind(intended, t)
                landing = tuple(min(max(i + v, 0), n - 1) for i, v, n in zip(intended, w, size, strict=True))
                dot = sum(m * v for m, v in zip(move, w, strict=True))
                burn = (1 + (move[2] != 0) + (1 if dot < 0 else -0.5 if dot > 0 else 0)) * alpha.get(
                    landing, 1.0
                )
                ok = is_open(intended, t + 1) and is_open(landing, t + 1)
            left = fuel - burn
            if landing in stations:
                left = min(left + refuel, capacity)
            if not ok or left < 0 or after["step"] != t + 1 or tuple(after["cell"]) != landing:
                problems.append(f"{drone['id']}: illegal step at {t}")
            if not math.isclose(after["fuel"], left, abs_tol=1e-6) or not math.isclose(after["burn"], burn):
                problems.append(f"{drone['id']}: fuel or burn wrong at step {t}")
            if tuple(after["wind"]) != tuple(w):
                problems.append(f"{drone['id']}: wind wrong at step {t}")
    return problems


def test_document_has_the_format(planned: tuple[Any, list[RouteResult]]) -> None:
    mission, results = planned
    doc = plan_document(mission, mission.drones, results)
    assert doc["format"] == FORMAT == "groundctl-plan/1"
    world = doc["world"]
    assert world["size"] == [8, 8, 3] and world["separation"] == 0
    assert set(world["frame"]) == {"origin_lat_deg", "origin_lon_deg", "origin_alt_m", "cell_m", "cell_up_m"}
    assert [3, 0, 0] in world["blocked"] and len(world["blocked"]) == 21
    assert world["stations"] == [[5, 7, 0]] and world["safe_zones"] == [[0, 7, 0]]
    assert world["turbulence"] == [[4, 7, 0, 2.0]]
    assert world["closures"][0]["from_step"] == 0 and world["closures"][0]["to_step"] == 3
    assert world["closures"][0]["cells"] == [[2, 7, 0]]
    assert world["wind"][0] == {"from_step": 0, "cells": [[6, 6, 0, 0, 1, 0]]}
    assert len(world["wind"][1]["cells"]) == 8 * 8 * 3  # prevailing wind: every cell is listed
    assert world["fuel"] == {"capacity": 12.0, "refuel": 6.0}
    first = doc["drones"][0]
    assert first["status"] == "planned" and first["reason"] is None
    assert set(first["route"][0]) == {"step", "cell", "fuel"}
    assert set(first["route"][1]) == {"step", "cell", "fuel", "action", "wind", "burn"}
    assert doc["drones"][1]["start_step"] == 1 and doc["drones"][1]["route"][0]["step"] == 1


def test_independent_recheck_accepts_planned_routes(planned: tuple[Any, list[RouteResult]]) -> None:
    mission, results = planned
    doc = json.loads(json.dumps(plan_document(mission, mission.drones, results)))
    assert recheck(doc) == []
    steps = [s for d in doc["drones"] for s in d["route"][1:]]
    assert any(s["wind"] != [0, 0, 0] for s in steps)  # the check above had wind to apply
    assert any(s["cell"] == [5, 7, 0] for s in steps)  # and a station to refuel at


def test_independent_recheck_catches_a_tampered_route(planned: tuple[Any, list[RouteResult]]) -> None:
    mission, results = planned
    doc = plan_document(mission, mission.drones, results)
    doc["drones"][0]["route"][2]["fuel"] += 1.0
    assert recheck(doc)
    doc = plan_document(mission, mission.drones, results)
    doc["world"]["blocked"].append(doc["drones"][0]["route"][1]["cell"])
    assert recheck(doc)


def test_round_trip_through_a_file(tmp_path: Path, planned: tuple[Any, list[RouteResult]]) -> None:
    mission, results = planned
    path = tmp_path / "plan.json"
    write_plan_document(path, plan_document(mission, mission.drones, results))
    world, drones = read_plan_document(path)
    original = mission.world
    assert world.size == original.size and np.array_equal(world.blocked, original.blocked)
    assert world.stations == original.stations and world.safe_zones == original.safe_zones
    assert np.array_equal(world.alpha, original.alpha) and world.closures == original.closures
    assert world.fuel == original.fuel and world.frame == original.frame
    assert world.wind.change_steps == original.wind.change_steps
    for mine, theirs in zip(world.wind.epochs, original.wind.epochs, strict=True):
        assert np.array_equal(mine.field, theirs.field)
    for (spec, route), drone, result in zip(drones, mission.drones, results, strict=True):
        assert (spec.id, spec.start, spec.goal, spec.start_step) == (
            drone.id,
            drone.start,
            drone.goal,
            drone.start_step,
        )
        assert route == result.route
        assert route is not None
        assert (
            validate_route(world, route, start=spec.start, goal=spec.goal, start_step=spec.start_step) == []
        )


def test_infeasible_drone_has_reason_and_empty_route(tmp_path: Path) -> None:
    mission = load_mission(DATA / "walled.yaml")
    results = [plan_route(mission.world, RouteQuery(d.start, d.goal)) for d in mission.drones]
    assert results[0].ok and not results[1].ok
    doc = plan_document(
        mission.world,
        mission.drones,
        [results[0], RouteResult(None, Infeasible("unreachable", "walled in"))],
        objective="fuel",
        horizon=200,
    )
    entry = doc["drones"][1]
    assert (entry["status"], entry["reason"], entry["route"]) == ("infeasible", "unreachable: walled in", [])
    write_plan_document(tmp_path / "p.json", doc)
    _, drones = read_plan_document(tmp_path / "p.json")
    assert drones[1][1] is None and drones[0][1] == results[0].route


def test_write_is_atomic(tmp_path: Path, planned: tuple[Any, list[RouteResult]]) -> None:
    mission, results = planned
    path = tmp_path / "plan.json"
    path.write_text("previous plan")
    doc = plan_document(mission, mission.drones, results)
    doc["drones"][0]["route"][0]["fuel"] = float("nan")  # not JSON: the write must fail before touching path
    with pytest.raises(ValueError):
        write_plan_document(path, doc)
    assert path.read_text() == "previous plan"
    assert [p.name for p in tmp_path.iterdir()] == ["plan.json"]


def test_read_rejects_other_documents(tmp_path: Path) -> None:
    path = tmp_path / "x.json"
    path.write_text('{"format": "something/2"}')
    with pytest.raises(MissionError, match="groundctl-plan/1"):
        read_plan_document(path)
    path.write_text("{not json")
    with pytest.raises(MissionError, match="not a JSON plan document"):
        read_plan_document(path)
