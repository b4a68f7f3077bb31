"""The exit rule of `groundctl fly`: 0 only when every drone of the mission is accounted for as arrived or
parked and the referee answered clean; every other end says why in one line."""

from __future__ import annotations

import pytest

from groundctl.report import DroneOutcome, FlightReport, format_table1
from planner.world.types import Cell

CLEAN = {"collisions": 0, "crashes": 0, "fuel_outs": 0}


def outcome(drone: str, status: str = "arrived") -> DroneOutcome:
    return DroneOutcome(drone, status, Cell(1, 1, 1), 0, 10, 10, 9.0, 0, 0)


def report(drones: list[DroneOutcome], *, expected: list[str] | None, referee: dict | None = None,
           emulator: bool = True, message: str = "", failure: str = "") -> FlightReport:
    return FlightReport("m", "fuel", 1.0, 10, drones, 0.0, referee=referee, message=message,
                        expected_drones=expected, uses_emulator=emulator, failure=failure)


@pytest.mark.parametrize("flight,why", [
    (report([], expected=["a", "b"], referee=CLEAN), "2 of 2 drones neither arrived nor parked: a not flown"),
    (report([], expected=[], referee=CLEAN), "the fleet is empty"),
    (report([outcome("a")], expected=["a", "b"], referee=CLEAN), "b not flown"),
    (report([outcome("a")], expected=["a"], referee=None), "no referee summary from the emulator"),
    (report([outcome("a")], expected=["a"], referee=CLEAN, message="flight aborted: no vehicle came up: a"),
     "flight aborted: no vehicle came up"),
    (report([outcome("a")], expected=["a"], referee=CLEAN, failure="stopped by SIGTERM"), "stopped by SIGTERM"),
    (report([outcome("a", "landed")], expected=["a"], referee=CLEAN), "a landed"),
    (report([outcome("a")], expected=["a"], referee={**CLEAN, "fuel_outs": 5}), "referee: fuel_outs 5"),
])
def test_no_false_success(flight: FlightReport, why: str) -> None:
    code, reason = flight.verdict()
    assert code == 1
    assert why in reason and "\n" not in reason
    assert format_table1(flight).splitlines()[-1] == f"Result: FAILED: {reason}"
    assert flight.to_json()["exit_code"] == 1


@pytest.mark.parametrize("statuses", [("arrived", "arrived"), ("arrived", "parked")])
def test_success_needs_every_drone_and_a_clean_referee(statuses: tuple[str, ...]) -> None:
    flight = report([outcome(f"d{i}", s) for i, s in enumerate(statuses)], expected=["d0", "d1"], referee=CLEAN)
    assert flight.verdict()[0] == 0
    assert format_table1(flight).splitlines()[-1] == "Result: OK"


def measured(pairs: dict[str, float], *, source: str = "simstate", limit_m: float = 5.0) -> dict:
    return {"separation": {"limit_m": limit_m, source: {"pairs_min_m": pairs, "samples": 40,
                                                        "min_pair_m": min(pairs.values(), default=None)}}}


def real_flight(real: dict | None, drones: tuple[str, ...] = ("a", "b")) -> FlightReport:
    flight = report([outcome(d) for d in drones], expected=list(drones), referee=None, emulator=False)
    flight.real = real
    return flight


def test_real_vehicles_need_no_referee_but_their_separation_kept() -> None:
    flight = real_flight(measured({"a-b": 29.46}))
    assert flight.verdict() == (0, "every drone arrived or parked, separation kept")


@pytest.mark.parametrize("real,why", [
    (measured({"a-b": 3.21}), "separation: a-b came 3.21 m apart (SIM_STATE), below the 5 m limit"),
    (measured({"a-b": 4.0}, source="telemetry"), "separation: a-b came 4.00 m apart (telemetry), below"),
    (measured({}), "no separation was measured for a real fleet of 2"),
    ({"separation": {"limit_m": 5.0}}, "no separation was measured for a real fleet (no position report)"),
    ({}, "no separation was measured for a real fleet"),
])
def test_a_real_flight_fails_on_its_measured_separation(real: dict, why: str) -> None:
    code, reason = real_flight(real).verdict()
    assert code == 1 and reason.startswith(why) and "\n" not in reason


def test_the_simulators_truth_judges_before_the_stations_estimate() -> None:
    real = measured({"a-b": 2.0}, source="telemetry")
    real["separation"]["simstate"] = {"pairs_min_m": {"a-b": 12.0}, "samples": 40}
    assert real_flight(real).verdict()[0] == 0


def test_one_real_drone_has_no_pair_to_measure() -> None:
    assert real_flight(measured({}), drones=("a",)).verdict()[0] == 0


@pytest.mark.parametrize("separation,cell_m,cell_up_m,limit_m", [
    (1, 10.0, 5.0, 5.0),    # missions/sitl2.yaml: 2 x 5 m up, less twice the 2.5 m vertical tolerance
    (1, 10.0, 10.0, 12.0),  # 2 x 10 m across, less twice the 4 m horizontal tolerance
    (0, 10.0, 5.0, 1.0),    # the tolerance eats the plan: only contact is judged
])
def test_the_separation_limit_follows_the_mission(separation: int, cell_m: float, cell_up_m: float,
                                                  limit_m: float) -> None:
    import dataclasses

    from groundctl.separation import SeparationMonitor, separation_limit_m
    from planner.world.grid import Frame, empty_world

    world = dataclasses.replace(empty_world((4, 4, 3), frame=Frame(cell_m=cell_m, cell_up_m=cell_up_m)),
                                separation=separation)
    assert separation_limit_m(world) == limit_m
    assert SeparationMonitor(world).report()["limit_m"] == limit_m


def test_an_emulator_that_could_not_keep_the_rate_fails_the_flight(tmp_path) -> None:
    import json

    from groundctl.emulator import EmulatorProcess
    from groundctl.supervisor import emulator_problem

    summary = tmp_path / "summary.json"
    emulator = EmulatorProcess(tmp_path / "m.yaml", 1, workdir=tmp_path, summary_path=summary)
    emulator.returncode = 0
    summary.write_text(json.dumps({"final": True, "rate": 1000.0,
                                   "timing": {"ticks": 500, "ticks_late": 300, "max_lag_s": 2.0}}))
    assert emulator_problem(emulator) == "the emulator could not keep 1000.0 steps/s (300 of 500 steps more than a " \
                                         "step late)"
    summary.write_text(json.dumps({"final": True, "rate": 10.0, "timing": {"ticks": 500, "ticks_late": 3}}))
    assert emulator_problem(emulator) == ""
    summary.write_text(json.dumps({"final": False}))
    assert "not final" in emulator_problem(emulator)
    emulator.returncode = -9
    assert emulator_problem(emulator).startswith("the emulator exited with code -9")
