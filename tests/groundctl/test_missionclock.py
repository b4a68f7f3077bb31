"""Mission clocks: telemetry-stamped (emulator) and wall-clock (real endpoints), on an injected clock."""

from __future__ import annotations

import pytest

from groundctl.missionclock import MissionClockError, TelemetryClock, WallClock
from tests.groundctl.fakes import FakeClock


def test_telemetry_clock_steps_from_boot_ms_and_t0() -> None:
    wall = FakeClock()
    clock = TelemetryClock(step_s=1.0, rate=10.0, clock=wall)
    assert not clock.known()
    with pytest.raises(MissionClockError):
        clock.step()
    clock.observe(42_300)  # emulator step 42, 0.3 into it
    assert clock.known()
    assert clock.emulator_step() == 42
    clock.set_t0(50)
    assert clock.step() == -8
    assert clock.step_of(55_000) == 5
    assert clock.step_of(54_999) == 4


def test_telemetry_clock_extrapolates_at_the_rate_and_never_runs_backwards() -> None:
    wall = FakeClock()
    clock = TelemetryClock(step_s=1.0, rate=10.0, clock=wall)
    clock.set_t0(0)
    clock.observe(10_000)
    wall.now += 0.25  # 2.5 emulator steps at 10 steps/s
    assert clock.step() == 12
    clock.observe(11_000)  # a late stamp from a slow link: ignored
    assert clock.step() == 12
    clock.observe(13_100)  # a newer stamp re-anchors
    assert clock.step() == 13
    assert clock.time_s() == pytest.approx(13.1)


def test_telemetry_clock_step_s_scales_boot_ms() -> None:
    clock = TelemetryClock(step_s=0.5, rate=4.0, clock=FakeClock())
    clock.set_t0(3)
    clock.observe(5_000)  # 10 emulator steps of 0.5 s
    assert clock.step() == 7
    assert clock.time_s() == pytest.approx(3.5)


def test_wall_clock_counts_steps_from_t0() -> None:
    wall = FakeClock()
    clock = WallClock(step_s=2.0, clock=wall)
    assert not clock.known()
    with pytest.raises(MissionClockError):
        clock.step()
    clock.start_at(wall.now + 3.0)
    assert clock.step() == -2
    wall.now += 7.0
    assert clock.step() == 2
    assert clock.step_of(999_999) == 2
    assert clock.wall_time_of_step(5) == pytest.approx(113.0)


@pytest.mark.parametrize("step_s,rate", [(0.0, 1.0), (1.0, 0.0), (-1.0, 1.0)])
def test_bad_parameters_are_refused(step_s: float, rate: float) -> None:
    with pytest.raises(ValueError):
        TelemetryClock(step_s=step_s, rate=rate)


def test_stamps_are_read_a_one_way_trip_late() -> None:
    from groundctl.missionclock import VehicleClock, one_way_latency_s

    wall = FakeClock()
    clock = TelemetryClock(step_s=1.0, rate=10.0, clock=wall)
    clock.use_latency(lambda: one_way_latency_s([0.602, None, 0.606, 0.598]))  # 300 ms each way, one unmeasured
    clock.observe(42_000)  # sent at emulator step 42; 0.3 s later, at 10 steps/s, the emulator is at 45
    assert clock.emulator_step() == 45
    clock.set_t0(45)
    assert clock.step_of(47_000) == 2  # a stamp still describes its own step
    # Real vehicles: the reference's clock is corrected, and another vehicle's offset is stamp against stamp.
    vehicles = VehicleClock(step_s=1.0, speedup=1.0, clock=wall)
    vehicles.use_latency(lambda: 0.3)
    vehicles.observe(10_000, "a")
    vehicles.observe(70_000, "b")  # b booted a minute before a
    assert vehicles.sim_time_s() == pytest.approx(10.3)
    assert vehicles.offset_s("b") == pytest.approx(-60.0)
    assert one_way_latency_s([None]) == 0.0
