"""The plan document: its format, an independent re-check from the JSON alone, round trip, atomic writes."""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from planner.missionfile.loader import load_mission
from planner.plandoc.document import (
    FORMAT,
    plan_document,
    read_plan,
    read_plan_document,
    route_document,
    write_plan_document,
)
from planner.plandoc.fleet_io import fleet_plan_document, known_traffic, plan_mission_fleet
from planner.search.astar import plan_route
from planner.search.validate import validate_route
from planner.world.cost import transition
from planner.world.errors import MissionError
from planner.world.route import Infeasible, Route, RouteQuery, RouteResult, RouteStep
from planner.world.types import Cell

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

    horizon = doc["planning"]["horizon"]
    buffer = doc["planning"]["traffic_buffer"]

    def near_traffic(cell: tuple[int, ...], step: int) -> bool:
        for aircraft in doc["traffic"]:
            if not aircraft["from_step"] <= step < aircraft["to_step"]:
                continue
            k = step - aircraft["from_step"]
            at = [s + k * v for s, v in zip(aircraft["start"], aircraft["velocity"], strict=True)]
            if max(abs(a - b) for a, b in zip(at, cell, strict=True)) <= buffer:
                return True
        return False

    problems = []
    for drone in doc["drones"]:
        route = drone["route"]
        if drone["status"] != "planned":
            continue
        end = drone["parked_at"] if drone["parked"] else drone["goal"]
        if route[0]["cell"] != drone["start"] or route[-1]["cell"] != end:
            problems.append(f"{drone['id']}: route does not join start and goal (or its pad, parked)")
        if drone["parked"] and tuple(end) not in pads:
            problems.append(f"{drone['id']}: parked off a pad")
        # A launch may be delayed on the ground: the first entry is the take-off, at start_step or later.
        if route[0]["fuel"] != capacity or route[0]["step"] < drone["start_step"]:
            problems.append(f"{drone['id']}: does not start full at or after its start step")
        if len(route) > 1 and not is_open(tuple(route[0]["cell"]), route[0]["step"]):
            problems.append(f"{drone['id']}: takes off into a closed cell at step {route[0]['step']}")
        if route[-1]["step"] > route[0]["step"] + horizon:
            problems.append(f"{drone['id']}: arrives after the horizon")
        if any(near_traffic(tuple(e["cell"]), e["step"]) for e in route):
            problems.append(f"{drone['id']}: inside a traffic buffer")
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


def recheck_collisions(doc: dict[str, Any]) -> list[str]:
    """Same cell at the same step, or a swap, between airborne drones, by docs/plan-format.md's occupancy rule:
    a drone holds no cell before its first entry (on the ground) nor after arriving at its goal; a parked
    drone holds its pad from its last entry on, for good. (A fleet plan's promise; independent plans may
    collide.)"""
    routes = {d["id"]: d for d in doc["drones"] if d["status"] == "planned"}
    last = max((d["route"][-1]["step"] for d in routes.values()), default=0) + 1

    def where(drone: dict[str, Any], step: int) -> tuple[int, ...] | None:
        route = drone["route"]
        if step < route[0]["step"]:
            return None
        if step > route[-1]["step"]:
            return tuple(route[-1]["cell"]) if drone["parked"] else None
        return tuple(route[step - route[0]["step"]]["cell"])

    problems = []
    for step in range(last + 1):
        seen: dict[tuple[int, ...], str] = {}
        for name, drone in sorted(routes.items()):
            cell = where(drone, step)
            if cell is not None and cell in seen:
                problems.append(f"{seen[cell]}, {name}: collision at step {step}")
            elif cell is not None:
                seen[cell] = name
            before = where(drone, step - 1)
            for other_name, other in routes.items():
                if other_name > name and cell is not None and before is not None and cell != before:
                    if where(other, step - 1) == cell and where(other, step) == before:
                        problems.append(f"{name}, {other_name}: swap at step {step}")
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


def test_fleet_document_with_a_delayed_launch_says_how_it_was_planned(tmp_path: Path) -> None:
    """Issue 12: the document alone lets a checker judge a delayed launch and the horizon."""
    mission = load_mission(DATA / "delayed_launch_storm.yaml")
    plan = plan_mission_fleet(mission)
    doc = json.loads(json.dumps(fleet_plan_document(mission, plan)))
    assert doc["planning"] == {"objective": "fuel", "horizon": mission.options.horizon, "traffic_buffer": 1}
    b = next(d for d in doc["drones"] if d["id"] == "b")
    assert b["start_step"] == 2 and b["route"][0]["step"] == 7 and b["parked"] is False
    assert recheck(doc) == [] and recheck_collisions(doc) == []  # a hovers on the pad while b is on the ground
    twin = json.loads(json.dumps(doc))
    twin["drones"][1]["route"] = twin["drones"][0]["route"]
    assert "a, b: collision at step 0" in recheck_collisions(twin)
    # The route the planner used to give b: it takes off at step 5, into the storm over its pad.
    world = mission.world
    steps = [RouteStep(5, Cell(0, 0, 0), world.fuel.capacity)]
    for action in [(1, 0, 0), (1, 0, 0), (1, 0, 0), (1, 1, 0)]:
        moved = transition(world, steps[-1].cell, steps[-1].fuel, steps[-1].step, action)
        assert not isinstance(moved, str)
        steps.append(RouteStep(moved.step, moved.cell, moved.fuel, action, moved.outcome.wind, moved.outcome.burn))
    b["route"] = route_document(Route(tuple(steps)))
    assert recheck(doc) == ["b: takes off into a closed cell at step 5"]
    write_plan_document(tmp_path / "p.json", doc)
    read = read_plan(tmp_path / "p.json")
    assert (read.objective, read.horizon, read.parked, read.traffic) == ("fuel", mission.options.horizon, {}, [])


def test_fleet_document_marks_a_parked_drone_and_the_traffic_it_avoided(tmp_path: Path) -> None:
    mission = load_mission(DATA / "parked_behind_traffic.yaml")
    plan = plan_mission_fleet(mission)
    assert plan.parked == {"a": Cell(1, 0, 0)}
    doc = json.loads(json.dumps(fleet_plan_document(mission, plan)))
    entry = doc["drones"][0]
    assert (entry["status"], entry["parked"], entry["parked_at"]) == ("planned", True, [1, 0, 0])
    assert entry["route"][-1]["cell"] == [1, 0, 0] != entry["goal"]
    assert doc["traffic"] == [
        {"ident": "HOVER1", "icao": 0x4B1812, "start": [4, 0, 0], "velocity": [0, 0, 0], "from_step": 0,
         "to_step": 60}
    ]
    assert recheck(doc) == [] and recheck_collisions(doc) == []
    closer = json.loads(json.dumps(doc))
    closer["traffic"][0]["start"] = [2, 0, 0]  # its buffer now covers the pad
    assert recheck(closer) == ["a: inside a traffic buffer"]
    write_plan_document(tmp_path / "p.json", doc)
    read = read_plan(tmp_path / "p.json")
    assert read.parked == {"a": Cell(1, 0, 0)} and read.horizon == 10
    assert read.traffic == known_traffic(mission)


def test_a_document_from_before_the_planning_fields_still_reads(
    tmp_path: Path, planned: tuple[Any, list[RouteResult]]
) -> None:
    mission, results = planned
    doc = plan_document(mission, mission.drones, results)
    del doc["planning"], doc["traffic"]
    for entry in doc["drones"]:
        del entry["parked"]
    write_plan_document(tmp_path / "old.json", doc)
    world, drones = read_plan_document(tmp_path / "old.json")
    assert [spec for spec, _ in drones] == list(mission.drones) and world.size == mission.world.size
    read = read_plan(tmp_path / "old.json")
    assert (read.objective, read.horizon, read.parked, read.traffic) == (None, None, {}, [])


def test_a_bad_planning_field_names_it(tmp_path: Path, planned: tuple[Any, list[RouteResult]]) -> None:
    mission, results = planned
    doc = plan_document(mission, mission.drones, results)
    doc["planning"]["objective"] = "speed"
    write_plan_document(tmp_path / "p.json", doc)
    with pytest.raises(MissionError, match="planning.objective"):
        read_plan(tmp_path / "p.json")
    with pytest.raises(ValueError, match="objective and horizon"):
        plan_document(mission.world, mission.drones, results)
