"""What a vehicle tells the ground station is sanity-checked; nothing from the wire reaches a terminal raw."""

from __future__ import annotations

import io

from groundctl.airspace import Airspace
from groundctl.fleet_state import EventRecord
from groundctl.headless import HeadlessPrinter
from groundctl.printable import printable
from planner.world.types import Cell
from tests.groundctl.test_airspace import mission


def test_a_flood_of_obstacle_texts_closes_at_most_one_cell_per_drone_and_step() -> None:
    airspace = Airspace(mission())
    drones = len(airspace.mission.drones)
    believed = [airspace.report_obstacle(f"Obstacle at {x},{y},1: holding", 7) for x in range(8) for y in range(8)]
    assert sum(c is not None for c in believed) == drones
    assert airspace.reports_refused == 64 - drones
    assert airspace.report_obstacle("Obstacle at 6,6,1: holding", 8) == Cell(6, 6, 1)  # the next step: again


def test_obstacle_text_must_be_the_whole_report() -> None:
    airspace = Airspace(mission())
    assert airspace.report_obstacle("xx Obstacle at 4,5,1: holding", 7) is None
    assert airspace.report_obstacle("Obstacle at 4,5,1", 7) is None
    assert airspace.report_obstacle("Obstacle at -4,5,1: holding", 7) is None


def test_adsb_garbage_far_outside_the_grid_is_not_traffic() -> None:
    airspace = Airspace(mission())
    assert airspace.report_traffic(0xABC, "X", Cell(-64394, -527629, -82), 7, (1, 0, 0)) is None
    assert airspace.report_traffic(0x1000000, "X", Cell(1, 1, 1), 7, (1, 0, 0)) is None
    assert airspace.tracks == {} and airspace.reports_refused == 2
    assert airspace.report_traffic(0xABC, "X", Cell(-3, 4, 2), 7, (1, 0, 0)) is not None  # just outside: real


def test_control_characters_are_escaped_before_printing() -> None:
    assert printable("d1") == "d1"
    assert printable("\x1b[2Jboom\x00\x07") == "\\x1b[2Jboom\\x00\\x07"
    out = io.StringIO()
    HeadlessPrinter(out, tty=False).on_event(EventRecord(3, "airspace", "d\x1b1", "traffic \x1b]0;pwned\x07 seen"))
    assert "\x1b" not in out.getvalue() and "\x07" not in out.getvalue()
    assert "\\x1b]0;pwned\\x07" in out.getvalue()


def test_a_spoofed_far_future_time_stamp_does_not_move_the_mission_clock() -> None:
    from groundctl.missionclock import TelemetryClock

    now = [0.0]
    clock = TelemetryClock(1.0, 10.0, clock=lambda: now[0])
    clock.observe(5_000)
    clock.set_t0(10)
    clock.observe(4_000_000_000)  # SYSTEM_TIME's time_boot_ms from someone else: 46 days ahead
    assert clock.emulator_step() == 5 and clock.implausible == 1
    now[0] = 0.5
    clock.observe(10_000)  # a stalled emulator catching up 5 s at once is still believed
    assert clock.emulator_step() == 10 and clock.step() == 0
