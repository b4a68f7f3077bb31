"""The pure parts of flying ArduCopter: trajectory, conformance, vehicle clock, limits, separation, launcher."""

from __future__ import annotations

import dataclasses
import math
from pathlib import Path

import numpy as np
import pytest

from groundctl import conformance
from groundctl.ardupilot_flight import RouteNotFlyable, plan_limits
from groundctl.missionclock import VehicleClock
from groundctl.separation import SeparationMonitor
from groundctl.sitl_launcher import SitlError, SitlFleet, SitlOptions, home_of_cell
from groundctl.trajectory import Trajectory
from planner.missionfile.loader import parse_mission
from planner.world.errors import MissionError
from planner.world.grid import Frame, empty_world
from planner.world.route import Route, RouteStep
from planner.world.types import Cell

FRAME = Frame(cell_m=10.0, cell_up_m=5.0)


def route_of(cells: list[tuple[int, int, int]], start_step: int = 0) -> Route:
    return Route(tuple(RouteStep(start_step + i, Cell(*c), 20.0 - i) for i, c in enumerate(cells)))


def test_trajectory_is_on_the_cell_centres_of_straight_legs_and_inside_corners() -> None:
    route = route_of([(0, 0, 1), (1, 0, 1), (2, 0, 1), (2, 1, 1), (2, 2, 1)])
    traj = Trajectory(route, FRAME, step_s=2.0)
    # Mid-way along a straight leg the blend is over: exactly the straight line, at 5 m/s.
    t = traj.at(3.0)  # step 1.5: between (1,0) and (2,0)
    assert t.pos_m == pytest.approx((20.0, 5.0, 7.5)) and t.vel_m_s == pytest.approx((5.0, 0.0, 0.0))
    # A straight-through step boundary: on the centre, no acceleration.
    assert traj.at(2.0).pos_m == pytest.approx(FRAME.cell_to_local_m(Cell(1, 0, 1)))
    assert traj.at(2.0).acc_m_s2 == pytest.approx((0.0, 0.0, 0.0))
    # The 90 degree corner at step 2: step_s * dv / 8 inside it, dv = (-5, 5).
    corner = np.array(FRAME.cell_to_local_m(Cell(2, 0, 1)))
    got = np.array(traj.at(4.0).pos_m)
    assert got - corner == pytest.approx([-1.25, 1.25, 0.0])
    assert traj.at(4.0).acc_m_s2 == pytest.approx((-2.5, 2.5, 0.0))
    # Continuous through the blend boundaries, and at rest at both ends.
    for k in (2.5, 3.5, 4.5, 5.5):
        a, b = traj.at(k * 2.0 - 1e-6), traj.at(k * 2.0 + 1e-6)
        assert math.dist(a.pos_m, b.pos_m) < 1e-4 and math.dist(a.vel_m_s, b.vel_m_s) < 1e-4
    assert traj.at(-5.0).pos_m == FRAME.cell_to_local_m(Cell(0, 0, 1)) and traj.at(-5.0).vel_m_s == (0, 0, 0)
    assert traj.at(50.0).pos_m == FRAME.cell_to_local_m(Cell(2, 2, 1))


def test_a_sharp_corner_is_blended_over_a_longer_window() -> None:
    # A zigzag between diagonals: dv = 10 m/s, 5 m/s^2 within one 2 s step; blended over 2.5 s at 4 m/s^2.
    route = route_of([(0, 0, 1), (1, 1, 1), (2, 0, 1), (3, 0, 2)])
    traj = Trajectory(route, FRAME, 2.0)
    assert traj.window_s == pytest.approx(2.5)
    needs = traj.needs()
    assert needs.horizontal_m_s == pytest.approx(math.hypot(5, 5))
    assert needs.horizontal_acc_m_s2 == pytest.approx(4.0) and needs.worst_leg["horizontal_acc_m_s2"] in (0, 1)
    assert needs.up_m_s == pytest.approx(2.5, rel=0.05) and needs.down_m_s == 0.0
    cut_h, _, at = traj.corner_cut()
    assert cut_h == pytest.approx(10.0 * 2.5 / 8.0) and at == 1  # still inside the cell (edge 10 m)
    # One step is enough for gentle corners: then the window is the step.
    assert Trajectory(route_of([(0, 0, 1), (1, 0, 1), (2, 1, 1)]), FRAME, 2.0).window_s == 2.0


def test_limits_are_raised_to_the_need_or_the_route_is_refused_in_one_line() -> None:
    smooth = route_of([(0, 0, 1), (1, 0, 1), (2, 1, 1), (3, 1, 2)])
    current = {"WPNAV_SPEED": 1000.0, "WPNAV_SPEED_UP": 250.0, "WPNAV_SPEED_DN": 150.0, "WPNAV_ACCEL": 250.0,
               "WPNAV_ACCEL_Z": 100.0}
    wanted = plan_limits(smooth, Trajectory(smooth, FRAME, 2.0), current, "d1")
    assert wanted == {"WPNAV_SPEED_UP": 300.0, "WPNAV_ACCEL": 313.0, "WPNAV_ACCEL_Z": 157.0}
    zigzag = route_of([(0, 0, 1), (1, 1, 1), (2, 0, 1)])
    assert plan_limits(zigzag, Trajectory(zigzag, FRAME, 2.0), current, "d2")["WPNAV_ACCEL"] == 500.0
    fast = route_of([(0, 0, 1), (1, 1, 1), (2, 2, 1), (3, 3, 1)])
    with pytest.raises(RouteNotFlyable) as info:  # 10 m cells every 0.4 s: 35 m/s on the diagonal
        plan_limits(fast, Trajectory(fast, FRAME, 0.4), current, "d2")
    text = str(info.value)
    assert "\n" not in text and text.startswith("d2: leg ") and "needs horizontal speed 3" in text
    assert "WPNAV_SPEED is at most 20.00 m/s" in text
    back = route_of([(0, 0, 1), (1, 1, 1), (0, 0, 1)])
    with pytest.raises(RouteNotFlyable, match=r"d3: the turn at step 1 \(\(0, 0, 1\) -> \(1, 1, 1\) -> on\).*"
                                              r"passes 6.2 m from the cell centre"):
        plan_limits(back, Trajectory(back, FRAME, 2.0), current, "d3")


def test_conformance_raises_after_a_second_beyond_and_clears_with_hysteresis() -> None:
    judge = conformance.Conformance()
    near = conformance.Error(1.0, 0.0, 0.0, 0.0)
    far = conformance.Error(5.0, 0.0, -5.0, 1.0)
    middle = conformance.Error(3.0, 0.0, 0.0, 0.0)  # within the tolerance, above half of it
    assert not judge.observe(0.0, far) and not judge.observe(0.8, far)
    assert not judge.observe(0.9, near)  # back within: the count starts again
    assert not judge.observe(1.0, far) and not judge.observe(1.5, far)
    assert judge.observe(2.0, far) and judge.deviating
    assert not judge.observe(2.2, middle) and not judge.observe(4.0, middle) and judge.deviating
    judge.observe(4.2, near)
    judge.observe(5.3, near)
    assert not judge.deviating
    assert judge.worst_horizontal_m == 5.0 and judge.worst_lateness_s == 1.0


def test_error_splits_lateness_along_the_track() -> None:
    from groundctl.trajectory import Target

    target = Target((10.0, 0.0, 5.0), (5.0, 0.0, 0.0), (0.0, 0.0, 0.0))
    err = conformance.error((7.5, 1.0, 5.5), target)
    assert err.along_m == pytest.approx(-2.5) and err.lateness_s == pytest.approx(0.5)
    assert err.horizontal_m == pytest.approx(math.hypot(2.5, 1.0)) and err.vertical_m == pytest.approx(0.5)


class Wall:
    def __init__(self) -> None:
        self.now = 0.0

    def __call__(self) -> float:
        return self.now


def test_vehicle_clock_maps_every_vehicle_onto_the_reference_at_its_speedup() -> None:
    wall = Wall()
    clock = VehicleClock(step_s=2.0, speedup=5.0, clock=wall)
    clock.observe(40_000, "d1")  # d1 booted 40 s of vehicle time ago
    clock.observe(37_000, "d2")  # d2 booted 3 vehicle s later
    assert clock.offset_s("d2") == pytest.approx(3.0)
    clock.set_t0(clock.emulator_step() + 2)  # step 20 + 2
    assert clock.t0_step == 22
    wall.now = 1.0  # 5 vehicle s later at speedup 5
    assert clock.time_s() == pytest.approx(45.0 - 44.0)
    assert clock.step() == 0
    # d2's stamp of the same instant maps to the same mission time.
    assert clock.vehicle_time_s(42_000, "d2") == pytest.approx(1.0)
    assert clock.step_of(44_000, "d1") == 0 and clock.step_of(45_000, "d2") == 2
    # The rate is measured from the reference's stamps (a SITL running at 4.5x, not 5x).
    for k in range(1, 11):
        wall.now = 1.0 + 0.5 * k
        clock.observe(45_000 + int(2250 * k), "d1")
    assert clock.speedup == pytest.approx((67.5 - 40.0) / 6.0) and clock.rate_known


def test_vehicle_clock_of_user_endpoints_measures_the_speedup() -> None:
    wall = Wall()
    clock = VehicleClock(step_s=2.0, speedup=None, clock=wall)
    clock.observe(10_000, "a")
    assert not clock.rate_known and clock.speedup == 1.0
    wall.now = 0.6
    clock.observe(13_000, "a")  # 3 vehicle s in 0.6 wall s
    assert clock.rate_known and clock.speedup == pytest.approx(5.0)
    assert clock.rate == pytest.approx(2.5)  # steps per wall second


def test_separation_pairs_and_obstacles() -> None:
    blocked = np.zeros((5, 5, 3), dtype=bool)
    blocked[2, 2, 0] = True
    world = dataclasses.replace(empty_world((5, 5, 3), frame=FRAME), blocked=blocked)
    mon = SeparationMonitor(world)
    mon.truth("a", 0.0, (0.0, 0.0, 2.0))
    mon.truth("b", 0.1, (3.0, 4.0, 2.0))
    mon.truth("b", 1.0, (100.0, 0.0, 2.0))  # a's report is 1 s old: not paired
    mon.truth("a", 1.05, (25.0, 25.0, 7.0))  # above the obstacle box (z 0..5): 2 m off its top face
    out = mon.report()["simstate"]
    assert out["pairs_min_m"] == {"a-b": 5.0}  # type: ignore[index]
    assert out["obstacle_min_m"]["a"] == 2.0  # type: ignore[index]
    assert "telemetry" not in mon.report()


def test_sitl_fleet_command_homes_each_instance_below_its_start(tmp_path: Path) -> None:
    binary = tmp_path / "arducopter"
    binary.write_text("#!/bin/sh\n")
    binary.chmod(0o755)
    homes = [home_of_cell(FRAME, Cell(2, 2, 1)), home_of_cell(FRAME, Cell(5, 2, 1))]
    fleet = SitlFleet(SitlOptions(binary, speedup=5.0), homes, workdir=tmp_path / "w", instances=[0, 3])
    assert fleet.endpoints == ["tcp:127.0.0.1:5760", "tcp:127.0.0.1:5790"]
    cmd = fleet.command(1, "copter.parm,own.parm")
    lat, lon, _ = FRAME.cell_to_geo(Cell(5, 2, 1))
    assert cmd[1:6] == ["--model", "+", "--speedup", "5", "--defaults"] and "-I3" in cmd
    assert cmd[-1] == f"{lat:.7f},{lon:.7f},{FRAME.origin_alt_m:.2f},0"
    with pytest.raises(SitlError):
        SitlFleet(SitlOptions(tmp_path / "missing"), homes)


def test_mission_ardupilot_and_battery_sections(tmp_path: Path) -> None:
    base = "grid: {size: [4, 4, 2]}\nfleet: {drones: [{id: a, start: [0, 0, 1], goal: [3, 3, 1]}]}\n"
    path = str(tmp_path / "m.yaml")
    m = parse_mission(base + "ardupilot: {binary: bin/arducopter, speedup: 5}\nbattery: {mah_per_unit: 18}\n", path)
    assert m.ardupilot is not None and m.ardupilot.speedup == 5.0
    assert m.ardupilot.binary == str((tmp_path / "bin" / "arducopter").resolve())
    assert m.battery is not None and m.battery.mah_per_unit == 18.0 and m.battery.tolerance == 1.0
    with pytest.raises(MissionError, match="exactly one of mah_per_unit and percent_per_unit"):
        parse_mission(base + "battery: {mah_per_unit: 18, percent_per_unit: 2}\n", path)
    with pytest.raises(MissionError, match=r"m.yaml:3:\d+: .*speedup"):
        parse_mission(base + "ardupilot: {speedup: 0}\n", path)
