"""Flight report: Table 1 from flown figures, the exit-code rule, referee counts, atomic write, event log."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from groundctl.event_recorder import EventRecorder, read_events
from groundctl.report import (
    DroneOutcome,
    FlightReport,
    flown_fuel,
    format_table1,
    percentile,
    referee_counts,
    with_truth,
    write_report,
)
from groundctl.tracking import DroneTrack
from planner.world.route import Route, RouteStep
from planner.world.types import Cell


def outcome(drone: str, status: str = "arrived", length: int = 10, fuel: float = 9.0, refuels: int = 0,
            optimal_length: int = 8, optimal_cost: float = 8.0) -> DroneOutcome:
    return DroneOutcome(drone, status, Cell(1, 1, 1), 0, length, length, fuel, refuels, 0,
                        optimal_length, optimal_cost, fuel, 2.0)


def report(*drones: DroneOutcome, referee: dict | None = None, timed_out: bool = False) -> FlightReport:
    return FlightReport("m", "fuel", 12.5, 30, list(drones), initial_planning_ms=10.0,
                        replan_latency_ms=[4.0, 6.0], replans_by_reason={"wind": 2}, referee=referee,
                        timed_out=timed_out)


def test_table1_from_flown_figures() -> None:
    metrics = report(outcome("a", length=10, fuel=9.0, refuels=1), outcome("b", length=20, fuel=11.0, refuels=2,
                                                                           optimal_length=16, optimal_cost=12.0)
                     ).metrics()
    assert metrics["total_simulation_time_s"] == 12.5
    assert metrics["total_path_planning_time_s"] == pytest.approx(0.02)
    assert metrics["average_path_planning_time_s"] == pytest.approx(0.005)
    assert metrics["average_path_length_steps"] == 15.0
    assert metrics["average_optimal_length_steps"] == 12.0
    assert metrics["optimality_ratio"] == pytest.approx(20.0 / 20.0)
    assert metrics["average_fuel_consumed"] == 10.0
    assert metrics["total_refuels"] == 2 + 1


@pytest.mark.parametrize("statuses,referee,timed_out,code", [
    (("arrived", "arrived"), {"collisions": 0, "crashes": 0, "fuel_outs": 0, "near_misses": 3}, False, 0),
    (("arrived", "parked"), None, False, 0),
    (("arrived", "lost"), None, False, 1),
    (("arrived", "failed"), None, False, 1),
    (("arrived", "arrived"), {"collisions": 1, "crashes": 0, "fuel_outs": 0}, False, 1),
    (("arrived", "arrived"), {"collisions": 0, "crashes": 0, "fuel_outs": 2}, False, 1),
    (("arrived", "arrived"), None, True, 1),
])
def test_exit_code_rule(statuses, referee, timed_out, code) -> None:
    flight = report(*(outcome(f"d{i}", s) for i, s in enumerate(statuses)), referee=referee, timed_out=timed_out)
    assert flight.exit_code() == code
    assert ("Result: OK" in format_table1(flight)) == (code == 0)


def test_referee_counts_nested_or_flat() -> None:
    assert referee_counts({"counts": {"collisions": 0, "arrivals": 5}, "vehicles": {}}) == {
        "collisions": 0, "arrivals": 5}
    assert referee_counts({"collisions": 1, "mission": "x", "ok": True}) == {"collisions": 1}


def test_percentile_nearest_rank() -> None:
    values = [float(v) for v in range(1, 101)]
    assert percentile(values, 50) == 50.0
    assert percentile(values, 95) == 95.0
    assert percentile([3.0], 95) == 3.0
    assert percentile([], 50) == 0.0


def test_flown_fuel_uses_route_burn_where_seen_on_route_and_fuel_drop_elsewhere() -> None:
    route = Route((RouteStep(0, Cell(0, 0, 1), 20.0), RouteStep(1, Cell(1, 0, 1), 19.0, (1, 0, 0), (0, 0, 0), 1.0),
                   RouteStep(2, Cell(2, 0, 1), 18.0, (1, 0, 0), (0, 0, 0), 1.0)))
    track = DroneTrack("d")
    track.record(0, Cell(0, 0, 1), 20.0)
    track.record(1, Cell(1, 0, 1), 19.0)
    assert flown_fuel(route, track, frozenset(), 10.0) == 2.0  # step 2 unseen: the route's burn
    track.record(2, Cell(2, 1, 1), 17.0)  # seen off the route with 2 units burned
    assert flown_fuel(route, track, frozenset(), 10.0) == 3.0


def test_report_json_is_written_atomically(tmp_path: Path) -> None:
    path = tmp_path / "out" / "report.json"
    write_report(path, report(outcome("a")))
    body = json.loads(path.read_text())
    assert body["exit_code"] == 0
    assert body["table1"]["average_path_length_steps"] == 10.0
    assert body["replan_latency_p95_ms"] == 6.0
    assert [p.name for p in path.parent.iterdir()] == ["report.json"]


def test_event_log_writes_jsonl_and_fans_out(tmp_path: Path) -> None:
    seen = []
    log = EventRecorder(tmp_path / "events.jsonl")
    log.add_listener(seen.append)
    log.add_listener(lambda record: 1 / 0)  # a broken listener does not stop the others or the log
    log.emit(3, "replan", "d1", "wind at (1, 2, 3)", reason="wind", cell=Cell(1, 2, 3))
    log.emit(4, "arrival", "d1", "landed at goal")
    log.close()
    assert [r.kind for r in seen] == ["replan", "arrival"]
    lines = read_events(tmp_path / "events.jsonl")
    assert lines[0]["data"] == {"reason": "wind", "cell": [1, 2, 3]}
    assert lines[1]["step"] == 4 and lines[1]["drone"] == "d1"
    assert log.count("replan") == 1


def test_the_referees_truth_decides_arrived_or_landed_elsewhere() -> None:
    goal = Cell(5, 5, 2)
    # The link died, the referee saw it land at its goal.
    assert with_truth("lost", "arrived", [5, 5, 0], goal) == "arrived"
    # The ground station took a safety landing elsewhere for an arrival.
    assert with_truth("arrived", "landed", [3, 5, 0], goal) == "landed"
    # An operator moved its goal: the referee, knowing the mission's goal only, says "landed", but it came down
    # at the goal the ground station gave it.
    assert with_truth("arrived", "landed", [5, 5, 0], goal) == "arrived"
    assert with_truth("parked", "landed", [1, 1, 0], goal) == "parked"  # a pad is not its goal
    assert with_truth("landed", None, None, goal) == "landed"  # no referee (real endpoints)
    assert with_truth("failed", "crashed", [3, 5, 2], goal) == "failed"
