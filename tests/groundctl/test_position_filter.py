"""A spoofed position from the vehicle's own address: a jump faster than it can fly is not believed, and counted."""

from __future__ import annotations

from pymavlink.dialects.v20 import ardupilotmega as mavlink2

from groundctl.link import VehicleLink
from groundctl.position_filter import PositionFilter, SpeedLimits
from groundctl.telemetry import VehicleTelemetry
from planner.world.grid import Frame

FRAME = Frame(origin_lat_deg=47.3977, origin_lon_deg=8.5456, origin_alt_m=408.0, cell_m=10.0, cell_up_m=5.0)
VEHICLE = mavlink2.MAVLink(None, srcSystem=1, srcComponent=1)


class Wall:
    def __init__(self) -> None:
        self.now = 0.0

    def __call__(self) -> float:
        return self.now


def position(time_s: float, east_m: float, north_m: float, up_m: float = 12.5) -> bytes:
    """A GLOBAL_POSITION_INT from sysid 1 at ``time_s`` vehicle seconds after its 100th (local metres)."""
    lat, lon, alt = FRAME.local_m_to_geo(east_m, north_m, up_m)
    msg = VEHICLE.global_position_int_encode(round((100.0 + time_s) * 1000), round(lat * 1e7), round(lon * 1e7),
                                             round(alt * 1000), round(up_m * 1000), 1000, 0, 0, 0)
    return bytes(msg.pack(VEHICLE))


def station() -> tuple[VehicleLink, VehicleTelemetry, PositionFilter, Wall]:
    wall = Wall()
    link = VehicleLink("udpout:127.0.0.1:9", name="d1", target_system=1, clock=wall)
    telemetry = VehicleTelemetry(clock=wall)
    telemetry.attach(link)
    check = PositionFilter.for_world(FRAME, 1.0, clock=wall)
    check.attach(link)
    return link, telemetry, check, wall


def east_m(telemetry: VehicleTelemetry) -> float:
    assert telemetry.lat_deg is not None and telemetry.lon_deg is not None and telemetry.alt_m is not None
    return FRAME.geo_to_local_m(telemetry.lat_deg, telemetry.lon_deg, telemetry.alt_m)[0]


def test_a_spoofed_jump_from_the_vehicles_own_address_is_not_believed() -> None:
    link, telemetry, check, wall = station()
    for i in range(10):  # flying east one 10 m cell a second, reported at 5 Hz
        wall.now = i * 0.2
        link._on_data(position(i * 0.2, 15.0 + 2.0 * i, 15.0))
    assert round(east_m(telemetry), 1) == 33.0
    link._on_data(position(1.9, 15.0, 95.0))  # "in the grid", eight cells north, stamped now
    link._on_data(position(1.9, 33.0, 15.0, up_m=60.0))  # or eleven cells up
    assert round(east_m(telemetry), 1) == 33.0 and telemetry.relative_alt_m == 12.5
    assert check.rejected == 2 and link.filtered_messages == 2
    link._on_data(position(2.0, 35.0, 15.0))  # the vehicle itself, on
    assert round(east_m(telemetry), 1) == 35.0
    # A forged stamp cannot buy the jump: a minute later, or a minute earlier.
    link._on_data(position(62.0, 800.0, 15.0))
    link._on_data(position(-58.0, 800.0, 15.0))
    assert round(east_m(telemetry), 1) == 35.0 and check.rejected == 4


def test_a_spoofer_who_keeps_at_it_is_not_followed_while_the_vehicle_reports() -> None:
    link, telemetry, check, wall = station()
    for i in range(25):  # five wall seconds: the vehicle at 5 Hz, a consistent forged track between its reports
        wall.now = i * 0.2
        link._on_data(position(i * 0.2, 15.0 + 2.0 * i, 15.0))
        link._on_data(position(i * 0.2 + 0.1, 15.0 + 2.0 * i, 150.0))
        assert FRAME.geo_to_local_m(telemetry.lat_deg or 0, telemetry.lon_deg or 0, telemetry.alt_m or 0)[1] < 20
    assert check.rejected == 25 and check.reanchored == 0


def test_a_wrong_first_report_does_not_lock_the_vehicle_out() -> None:
    link, telemetry, check, wall = station()
    link._on_data(position(0.0, 500.0, 500.0))  # believed: nothing is known before it
    for i in range(1, 8):
        wall.now = i * 0.2
        link._on_data(position(i * 0.2, 15.0 + 2.0 * i, 15.0))
    assert check.reanchored == 1 and round(east_m(telemetry), 1) == 29.0


def test_the_limits_follow_the_grid_and_arducopter() -> None:
    grid = SpeedLimits.for_world(Frame(cell_m=50.0, cell_up_m=20.0), 1.0)  # two cells a step beat 30 m/s
    assert round(grid.horizontal_m_s, 1) == 141.4 and grid.vertical_m_s == 40.0
    real = SpeedLimits.for_world(FRAME, 2.0)  # missions/sitl2.yaml: ArduCopter's limits are the larger
    assert real.horizontal_m_s == 30.0 and real.vertical_m_s == 10.0


def test_the_emulators_take_off_and_landing_in_one_step_are_believed() -> None:
    link, telemetry, check, wall = station()
    link._on_data(position(0.0, 15.0, 15.0, up_m=0.0))
    link._on_data(position(1.0, 15.0, 15.0, up_m=132.5))  # at its start cell, 26 cells up, a step later
    link._on_data(position(2.0, 25.0, 15.0, up_m=0.0))  # LAND: on the ground the next step
    assert check.rejected == 0 and telemetry.relative_alt_m == 0.0
    link._on_data(position(2.2, 95.0, 15.0, up_m=0.0))  # the ground is no way round the horizontal limit
    assert check.rejected == 1
