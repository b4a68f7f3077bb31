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


def test_real_vehicles_need_no_referee() -> None:
    assert report([outcome("a")], expected=["a"], referee=None, emulator=False).verdict()[0] == 0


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
