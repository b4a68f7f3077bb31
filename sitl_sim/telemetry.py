"""Telemetry messages built from a vehicle's state (the wire semantics are in docs/emulator.md)."""

from __future__ import annotations

import math
from functools import lru_cache
from typing import Any, Protocol

from planner.world.autopilot import MAH_PER_FUEL_UNIT
from planner.world.grid import Frame
from planner.world.types import Cell
from sitl_sim.continuous import reported
from sitl_sim.mav import AUTO, mavlink
from sitl_sim.vehicle import Vehicle
from sitl_sim.world_truth import TrueWorld

S = mavlink
SENSORS_PRESENT = (
    S.MAV_SYS_STATUS_SENSOR_3D_GYRO
    | S.MAV_SYS_STATUS_SENSOR_3D_ACCEL
    | S.MAV_SYS_STATUS_SENSOR_3D_MAG
    | S.MAV_SYS_STATUS_SENSOR_ABSOLUTE_PRESSURE
    | S.MAV_SYS_STATUS_SENSOR_GPS
    | S.MAV_SYS_STATUS_SENSOR_MOTOR_OUTPUTS
    | S.MAV_SYS_STATUS_AHRS
    | S.MAV_SYS_STATUS_SENSOR_BATTERY
    | S.MAV_SYS_STATUS_PREARM_CHECK
)
"""Sensors reported present and enabled. GEOFENCE is absent (FENCE_ENABLE 0): present, enabled and healthy
bits agree, so MAVProxy reports no fence breach."""
NOT_READY_UNHEALTHY = S.MAV_SYS_STATUS_SENSOR_GPS | S.MAV_SYS_STATUS_AHRS | S.MAV_SYS_STATUS_PREARM_CHECK
EKF_READY = (
    S.EKF_ATTITUDE
    | S.EKF_VELOCITY_HORIZ
    | S.EKF_VELOCITY_VERT
    | S.EKF_POS_HORIZ_REL
    | S.EKF_POS_HORIZ_ABS
    | S.EKF_POS_VERT_ABS
    | S.EKF_PRED_POS_HORIZ_REL
    | S.EKF_PRED_POS_HORIZ_ABS
)
EKF_BOOTING = S.EKF_ATTITUDE | S.EKF_CONST_POS_MODE
VOLTAGE_MV = 12600


class SimView(Protocol):
    """What telemetry needs from the engine."""

    truth: TrueWorld

    def time_boot_ms(self, now: float) -> int: ...

    def ready(self, now: float) -> bool: ...

    def world_step(self) -> int: ...


@lru_cache(maxsize=65536)
def cell_geo(frame: Frame, cell: Cell) -> tuple[int, int, int]:
    """(lat * 1e7, lon * 1e7, alt mm AMSL) of a cell centre (cached: telemetry asks for it constantly)."""
    lat, lon, alt = frame.cell_to_geo(cell)
    return round(lat * 1e7), round(lon * 1e7), round(alt * 1000)


def ground_geo(frame: Frame, cell: Cell) -> tuple[int, int, int]:
    """(lat * 1e7, lon * 1e7, alt mm AMSL) of the ground below a cell (the origin's altitude)."""
    lat, lon, _ = cell_geo(frame, cell)
    return lat, lon, round(frame.origin_alt_m * 1000)


class Telemetry:
    """Builds the messages one vehicle streams."""

    def __init__(self, sim: SimView, vehicle: Vehicle) -> None:
        self.sim = sim
        self.v = vehicle
        self.frame = sim.truth.world.frame
        self.home_geo = ground_geo(self.frame, vehicle.home_cell)
        hx, hy, _ = self.frame.cell_to_local_m(vehicle.home_cell)
        self.home_local = (hx, hy, 0.0)

    def build(self, name: str, now: float) -> Any | None:
        method = getattr(self, "_" + name.lower(), None)
        return None if method is None else method(now)

    # --- helpers ---------------------------------------------------------------------------------------

    def position(self) -> tuple[int, int, int]:
        v = self.v
        now = reported(v, self.sim.truth.world)
        if now is not None:  # continuous kinematics: where it is between cells
            lat, lon, alt = self.frame.local_m_to_geo(*now[0])
            return round(lat * 1e7), round(lon * 1e7), round(alt * 1000)
        return cell_geo(self.frame, v.cell) if v.airborne else ground_geo(self.frame, v.cell)

    def velocity_m_s(self) -> tuple[float, float, float]:
        """(north, east, down) of the last step's displacement (continuous kinematics: its velocity now)."""
        now = reported(self.v, self.sim.truth.world)
        if now is not None:
            east, north, up = now[1]
            return north, east, -up
        dx, dy, dz = self.v.last_move
        step_s = self.v.step_s
        return (
            dy * self.frame.cell_m / step_s,
            dx * self.frame.cell_m / step_s,
            -dz * self.frame.cell_up_m / step_s,
        )

    def system_status(self) -> int:
        v = self.v
        if v.crashed:
            return int(S.MAV_STATE_EMERGENCY)
        return int(S.MAV_STATE_ACTIVE if v.armed else S.MAV_STATE_STANDBY)

    # --- messages --------------------------------------------------------------------------------------

    def _heartbeat(self, now: float) -> Any:
        v = self.v
        base = S.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED | S.MAV_MODE_FLAG_STABILIZE_ENABLED
        if v.mode in (3, 4, 6, 9):  # AUTO, GUIDED, RTL, LAND: as ArduCopter sets them
            base |= S.MAV_MODE_FLAG_GUIDED_ENABLED | S.MAV_MODE_FLAG_AUTO_ENABLED
        if v.armed:
            base |= S.MAV_MODE_FLAG_SAFETY_ARMED
        return S.MAVLink_heartbeat_message(
            S.MAV_TYPE_QUADROTOR, S.MAV_AUTOPILOT_ARDUPILOTMEGA, base, v.mode, self.system_status(), 3
        )

    def battery_remaining(self) -> int:
        return max(0, min(100, round(100 * self.v.fuel / self.v.capacity)))

    def _sys_status(self, now: float) -> Any:
        health = SENSORS_PRESENT if self.sim.ready(now) else SENSORS_PRESENT & ~NOT_READY_UNHEALTHY
        return S.MAVLink_sys_status_message(
            SENSORS_PRESENT,
            SENSORS_PRESENT,
            health,
            100,
            VOLTAGE_MV,
            -1,
            self.battery_remaining(),
            0,
            0,
            0,
            0,
            0,
            0,
        )

    def _system_time(self, now: float) -> Any:
        return S.MAVLink_system_time_message(0, self.sim.time_boot_ms(now))

    def _gps_raw_int(self, now: float) -> Any:
        if not self.sim.ready(now):
            return S.MAVLink_gps_raw_int_message(
                self.sim.time_boot_ms(now) * 1000, S.GPS_FIX_TYPE_NO_FIX, 0, 0, 0, 65535, 65535, 0, 65535, 0
            )
        lat, lon, alt = self.position()
        n, e, _ = self.velocity_m_s()
        speed = math.hypot(n, e)
        return S.MAVLink_gps_raw_int_message(
            self.sim.time_boot_ms(now) * 1000,
            S.GPS_FIX_TYPE_3D_FIX,
            lat,
            lon,
            alt,
            70,
            110,
            round(speed * 100),
            round(self.v.heading_deg * 100),
            12,
        )

    def _global_position_int(self, now: float) -> Any:
        t = self.sim.time_boot_ms(now)
        if not self.sim.ready(now):
            return S.MAVLink_global_position_int_message(t, 0, 0, 0, 0, 0, 0, 0, 65535)
        lat, lon, alt = self.position()
        n, e, d = self.velocity_m_s()
        return S.MAVLink_global_position_int_message(
            t,
            lat,
            lon,
            alt,
            alt - self.home_geo[2],
            round(n * 100),
            round(e * 100),
            round(d * 100),
            round(self.v.heading_deg * 100) % 36000,
        )

    def _local_position_ned(self, now: float) -> Any:
        v = self.v
        if v.airborne:
            east, north, up = self.frame.cell_to_local_m(v.cell)
        else:
            east, north, _ = self.frame.cell_to_local_m(v.cell)
            up = 0.0
        n, e, d = self.velocity_m_s()
        return S.MAVLink_local_position_ned_message(
            self.sim.time_boot_ms(now), north - self.home_local[1], east - self.home_local[0], -up, n, e, d
        )

    def _attitude(self, now: float) -> Any:
        yaw = math.radians(self.v.heading_deg)
        if yaw > math.pi:
            yaw -= 2 * math.pi
        return S.MAVLink_attitude_message(self.sim.time_boot_ms(now), 0.0, 0.0, yaw, 0.0, 0.0, 0.0)

    def _vfr_hud(self, now: float) -> Any:
        n, e, d = self.velocity_m_s()
        _, _, alt = self.position()
        speed = math.hypot(n, e)
        return S.MAVLink_vfr_hud_message(
            speed, speed, round(self.v.heading_deg) % 360, 50 if self.v.airborne else 0, alt / 1000.0, -d
        )

    def _mission_current(self, now: float) -> Any:
        v = self.v
        total = max(0, len(v.items) - 1)
        if total == 0:
            state = S.MISSION_STATE_NO_MISSION
        elif v.current >= len(v.items) or (v.landed and v.current >= len(v.items) - 1):
            state = S.MISSION_STATE_COMPLETE
        elif v.mode == AUTO and v.airborne:
            state = S.MISSION_STATE_ACTIVE
        else:
            state = S.MISSION_STATE_NOT_STARTED
        return S.MAVLink_mission_current_message(v.current, total, state, 1 if v.mode == AUTO else 2)

    def _extended_sys_state(self, now: float) -> Any:
        landed = S.MAV_LANDED_STATE_IN_AIR if self.v.airborne else S.MAV_LANDED_STATE_ON_GROUND
        return S.MAVLink_extended_sys_state_message(S.MAV_VTOL_STATE_UNDEFINED, landed)

    def _battery_status(self, now: float) -> Any:
        v = self.v
        voltages = [VOLTAGE_MV] + [65535] * 9
        consumed = round((v.capacity - v.fuel) * MAH_PER_FUEL_UNIT)
        return S.MAVLink_battery_status_message(
            0,
            S.MAV_BATTERY_FUNCTION_ALL,
            S.MAV_BATTERY_TYPE_LIPO,
            32767,
            voltages,
            -1,
            consumed,
            -1,
            self.battery_remaining(),
        )

    def wind_m_s(self) -> tuple[float, float, float]:
        """The true wind at the vehicle's cell now, as air velocity (east, north, up) in m/s."""
        truth = self.sim.truth
        wx, wy, wz = truth.world.wind_at(self.v.cell, self.sim.world_step())
        step_s = self.v.step_s
        return (
            wx * self.frame.cell_m / step_s,
            wy * self.frame.cell_m / step_s,
            wz * self.frame.cell_up_m / step_s,
        )

    def _wind(self, now: float) -> Any:
        if self.v.kin is not None:
            # ArduCopter 4.5.6 estimates no wind on a copter without EK3 drag fusion: its WIND reads speed 0 from
            # -180 degrees in any wind (SITL with SIM_WIND_SPD 5, measured); the continuous mode says the same.
            return S.MAVLink_wind_message(-180.0, 0.0, 0.0)
        east, north, up = self.wind_m_s()
        speed = math.hypot(east, north)
        # Meteorological: the direction the wind blows FROM, clockwise from north.
        direction = (math.degrees(math.atan2(-east, -north)) % 360.0) if speed > 0 else 0.0
        return S.MAVLink_wind_message(direction, speed, up)

    def _ekf_status_report(self, now: float) -> Any:
        flags = EKF_READY if self.sim.ready(now) else EKF_BOOTING
        return S.MAVLink_ekf_status_report_message(flags, 0.1, 0.1, 0.1, 0.1, 0.0)

    def _home_position(self, now: float) -> Any | None:
        if not self.sim.ready(now):
            return None
        lat, lon, alt = self.home_geo
        return S.MAVLink_home_position_message(
            lat, lon, alt, 0.0, 0.0, 0.0, [1.0, 0.0, 0.0, 0.0], 0.0, 0.0, 0.0
        )

    def _autopilot_version(self, now: float) -> Any:
        caps = (
            S.MAV_PROTOCOL_CAPABILITY_MISSION_FLOAT
            | S.MAV_PROTOCOL_CAPABILITY_PARAM_FLOAT
            | S.MAV_PROTOCOL_CAPABILITY_MISSION_INT
            | S.MAV_PROTOCOL_CAPABILITY_COMMAND_INT
            | S.MAV_PROTOCOL_CAPABILITY_SET_POSITION_TARGET_GLOBAL_INT
            | S.MAV_PROTOCOL_CAPABILITY_MAVLINK2
            | S.MAV_PROTOCOL_CAPABILITY_MISSION_FENCE
            | S.MAV_PROTOCOL_CAPABILITY_MISSION_RALLY
        )
        version = (4 << 24) | (5 << 16) | (6 << 8) | 255  # reports itself as ArduCopter 4.5.6 official
        return S.MAVLink_autopilot_version_message(
            caps, version, 0, 0, 0, [0] * 8, [0] * 8, [0] * 8, 0, 0, self.v.sysid
        )
