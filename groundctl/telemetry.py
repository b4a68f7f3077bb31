"""The latest known state of one vehicle, from its MAVLink messages (MAVSDK's telemetry plugin)."""

from __future__ import annotations

import math
import re
import time
from collections import deque
from collections.abc import Callable
from dataclasses import dataclass

from pymavlink.dialects.v20 import ardupilotmega as mavlink2

from groundctl.link import Message, VehicleLink
from planner.world.autopilot import MAH_PER_FUEL_UNIT
from planner.world.types import Cell, Wind

EKF_READY_FLAGS = (mavlink2.EKF_ATTITUDE | mavlink2.EKF_VELOCITY_HORIZ | mavlink2.EKF_POS_HORIZ_ABS
                   | mavlink2.EKF_PRED_POS_HORIZ_ABS)
"""EKF_STATUS_REPORT flags ArduCopter needs before it arms (FIELD-NOTES): attitude, horizontal velocity,
absolute and predicted absolute horizontal position."""
PREARM_CHECK_BIT = mavlink2.MAV_SYS_STATUS_PREARM_CHECK
"""SYS_STATUS health bit 0x10000000: ArduPilot sets it when its pre-arm checks pass."""
GPS_FIX_3D = mavlink2.GPS_FIX_TYPE_3D_FIX

TELEMETRY_MESSAGES = ("HEARTBEAT", "SYS_STATUS", "GLOBAL_POSITION_INT", "LOCAL_POSITION_NED",
                      "BATTERY_STATUS", "GPS_RAW_INT", "EKF_STATUS_REPORT", "HOME_POSITION",
                      "MISSION_CURRENT", "MISSION_ITEM_REACHED", "WIND", "STATUSTEXT", "EXTENDED_SYS_STATE",
                      "ADSB_VEHICLE")

_OBSTACLE_RE = re.compile(r"Obstacle at (-?\d+),(-?\d+),(-?\d+): holding")


def parse_obstacle_text(text: str) -> Cell | None:
    """The cell of an emulator obstacle report (``"Obstacle at x,y,z: holding"``), else None."""
    m = _OBSTACLE_RE.search(text)
    return Cell(int(m[1]), int(m[2]), int(m[3])) if m else None


@dataclass(frozen=True)
class StatusText:
    """One STATUSTEXT: MAV_SEVERITY (0 emergency .. 7 debug), the text, and when it came (clock seconds)."""

    severity: int
    text: str
    time_s: float


@dataclass(frozen=True)
class AdsbReport:
    """One ADSB_VEHICLE report of a (non-cooperative) aircraft."""

    icao: int
    callsign: str
    lat_deg: float
    lon_deg: float
    alt_m: float
    """AMSL (ADSB_VEHICLE altitude is in mm)."""
    heading_deg: float
    hor_velocity_m_s: float
    ver_velocity_m_s: float
    time_s: float


class VehicleTelemetry:
    """The latest state of one vehicle. ``update(msg)`` it, or ``attach(link)`` to keep it current.

    Fields stay None until the message that carries them arrives. Mutable by design: it is a cache of the
    last messages, read by the controller every step (not a value object).
    """

    def __init__(self, clock: Callable[[], float] = time.monotonic, max_statustexts: int = 200) -> None:
        self._clock = clock
        # heartbeat
        self.armed: bool = False
        self.custom_mode: int | None = None
        self.system_status: int | None = None
        self.vehicle_type: int | None = None
        self.autopilot: int | None = None
        self.heartbeats = 0
        # GLOBAL_POSITION_INT
        self.lat_deg: float | None = None
        self.lon_deg: float | None = None
        self.alt_m: float | None = None
        """AMSL."""
        self.relative_alt_m: float | None = None
        """Above home."""
        self.velocity_m_s: tuple[float, float, float] | None = None
        """(north, east, down), as GLOBAL_POSITION_INT's vx, vy, vz."""
        self.time_boot_ms: int | None = None
        """From GLOBAL_POSITION_INT: mission time for the emulator (step * step_s * 1000)."""
        self.position_time_s: float | None = None
        # LOCAL_POSITION_NED
        self.local_ned_m: tuple[float, float, float] | None = None
        # BATTERY_STATUS / SYS_STATUS
        self.current_consumed_mah: float | None = None
        self.battery_remaining_pct: int | None = None
        self.sensors_present = 0
        self.sensors_enabled = 0
        self.sensors_health = 0
        self.have_sys_status = False
        # GPS / EKF / home
        self.gps_fix_type: int = 0
        self.satellites: int | None = None
        self.ekf_flags: int = 0
        self.home: tuple[float, float, float] | None = None
        """(lat_deg, lon_deg, alt_m AMSL) from HOME_POSITION."""
        # mission
        self.mission_seq: int | None = None
        """MISSION_CURRENT.seq: the item being flown."""
        self.reached: list[int] = []
        """MISSION_ITEM_REACHED seqs, in arrival order."""
        # environment
        self.wind_direction_deg: float | None = None
        """Where the wind comes from (meteorological)."""
        self.wind_speed_m_s: float | None = None
        self.wind_speed_z_m_s: float | None = None
        self.statustexts: deque[StatusText] = deque(maxlen=max_statustexts)
        self.obstacles: list[Cell] = []
        """Cells reported by "Obstacle at x,y,z: holding", in order (repeats kept)."""
        self.landed_state: int | None = None
        """MAV_LANDED_STATE from EXTENDED_SYS_STATE (1 on ground, 2 in air, 3 taking off, 4 landing)."""
        self.adsb: dict[int, AdsbReport] = {}
        """Latest report per ICAO address."""
        self.last_update_s: float | None = None
        self.counts: dict[str, int] = {}
        """Messages seen per type (for the UI and tests)."""

    # --- feeding -----------------------------------------------------------------------------------------

    def attach(self, link: VehicleLink) -> Callable[[], None]:
        """Update from every message of ``link``; returns the function that detaches."""
        return link.add_listener(self.update, TELEMETRY_MESSAGES)

    def update(self, msg: Message) -> None:
        """Take one message into the state (other types are ignored)."""
        kind = msg.get_type()
        handler = getattr(self, "_on_" + kind.lower(), None)
        if handler is None:
            return
        now = self._clock()
        handler(msg, now)
        self.last_update_s = now
        self.counts[kind] = self.counts.get(kind, 0) + 1

    def _on_heartbeat(self, msg: Message, now: float) -> None:
        if msg.type == mavlink2.MAV_TYPE_GCS:
            return
        self.armed = bool(msg.base_mode & mavlink2.MAV_MODE_FLAG_SAFETY_ARMED)
        self.custom_mode = msg.custom_mode
        self.system_status = msg.system_status
        self.vehicle_type = msg.type
        self.autopilot = msg.autopilot
        self.heartbeats += 1

    def _on_global_position_int(self, msg: Message, now: float) -> None:
        self.lat_deg = msg.lat / 1e7
        self.lon_deg = msg.lon / 1e7
        self.alt_m = msg.alt / 1000.0
        self.relative_alt_m = msg.relative_alt / 1000.0
        self.velocity_m_s = (msg.vx / 100.0, msg.vy / 100.0, msg.vz / 100.0)
        self.time_boot_ms = msg.time_boot_ms
        self.position_time_s = now

    def _on_local_position_ned(self, msg: Message, now: float) -> None:
        self.local_ned_m = (msg.x, msg.y, msg.z)

    def _on_battery_status(self, msg: Message, now: float) -> None:
        if msg.current_consumed >= 0:  # -1: the autopilot does not know
            self.current_consumed_mah = float(msg.current_consumed)
        if msg.battery_remaining >= 0:
            self.battery_remaining_pct = msg.battery_remaining

    def _on_sys_status(self, msg: Message, now: float) -> None:
        self.sensors_present = msg.onboard_control_sensors_present
        self.sensors_enabled = msg.onboard_control_sensors_enabled
        self.sensors_health = msg.onboard_control_sensors_health
        self.have_sys_status = True
        if self.battery_remaining_pct is None and msg.battery_remaining >= 0:
            self.battery_remaining_pct = msg.battery_remaining

    def _on_gps_raw_int(self, msg: Message, now: float) -> None:
        self.gps_fix_type = msg.fix_type
        self.satellites = msg.satellites_visible

    def _on_ekf_status_report(self, msg: Message, now: float) -> None:
        self.ekf_flags = msg.flags

    def _on_home_position(self, msg: Message, now: float) -> None:
        self.home = (msg.latitude / 1e7, msg.longitude / 1e7, msg.altitude / 1000.0)

    def _on_mission_current(self, msg: Message, now: float) -> None:
        self.mission_seq = msg.seq

    def _on_mission_item_reached(self, msg: Message, now: float) -> None:
        if not self.reached or self.reached[-1] != msg.seq:  # a repeated report is one arrival
            self.reached.append(msg.seq)

    def _on_wind(self, msg: Message, now: float) -> None:
        self.wind_direction_deg = msg.direction
        self.wind_speed_m_s = msg.speed
        self.wind_speed_z_m_s = msg.speed_z

    def _on_statustext(self, msg: Message, now: float) -> None:
        text = msg.text
        self.statustexts.append(StatusText(msg.severity, text, now))
        cell = parse_obstacle_text(text)
        if cell is not None:
            self.obstacles.append(cell)

    def _on_extended_sys_state(self, msg: Message, now: float) -> None:
        self.landed_state = msg.landed_state

    def _on_adsb_vehicle(self, msg: Message, now: float) -> None:
        self.adsb[msg.ICAO_address] = AdsbReport(
            icao=msg.ICAO_address, callsign=msg.callsign, lat_deg=msg.lat / 1e7, lon_deg=msg.lon / 1e7,
            alt_m=msg.altitude / 1000.0, heading_deg=msg.heading / 100.0,
            hor_velocity_m_s=msg.hor_velocity / 100.0, ver_velocity_m_s=msg.ver_velocity / 100.0, time_s=now)

    # --- derived -----------------------------------------------------------------------------------------

    @property
    def prearm_ok(self) -> bool:
        """SYS_STATUS says the pre-arm checks pass (health bit 0x10000000)."""
        return bool(self.sensors_health & PREARM_CHECK_BIT)

    @property
    def ekf_ok(self) -> bool:
        return bool(self.ekf_flags & EKF_READY_FLAGS == EKF_READY_FLAGS)

    def not_ready_reasons(self) -> list[str]:
        """Why the vehicle may not arm yet, by ArduPilot's rules; empty when ready."""
        reasons = []
        if not self.ekf_ok:
            reasons.append(f"EKF flags 0x{self.ekf_flags:x} lack 0x{EKF_READY_FLAGS & ~self.ekf_flags:x}")
        if not self.prearm_ok:
            reasons.append("pre-arm checks not passed" if self.have_sys_status else "no SYS_STATUS")
        if self.gps_fix_type < GPS_FIX_3D:
            reasons.append(f"GPS fix type {self.gps_fix_type} < 3")
        if self.home is None:
            reasons.append("no HOME_POSITION")
        return reasons

    @property
    def ready_to_arm(self) -> bool:
        """EKF flags complete, pre-arm bit set, 3D GPS fix or better and home known."""
        return not self.not_ready_reasons()

    @property
    def airborne(self) -> bool:
        return self.landed_state in (mavlink2.MAV_LANDED_STATE_IN_AIR, mavlink2.MAV_LANDED_STATE_TAKEOFF,
                                     mavlink2.MAV_LANDED_STATE_LANDING)

    def fuel(self, capacity: float) -> float | None:
        """Planner fuel units left, from BATTERY_STATUS (fuel = capacity - mAh consumed / 100)."""
        if self.current_consumed_mah is None:
            return None
        return capacity - self.current_consumed_mah / MAH_PER_FUEL_UNIT

    @property
    def wind_velocity_m_s(self) -> tuple[float, float, float] | None:
        """Air velocity (east, north, up) from WIND; ``direction`` is where it comes from."""
        if self.wind_direction_deg is None or self.wind_speed_m_s is None:
            return None
        towards = math.radians(self.wind_direction_deg + 180.0)
        return (self.wind_speed_m_s * math.sin(towards), self.wind_speed_m_s * math.cos(towards),
                self.wind_speed_z_m_s or 0.0)

    def wind_cells(self, cell_m: float, cell_up_m: float, step_s: float) -> Wind | None:
        """The reported wind as the planner's per-step displacement in cells, each component in {-1, 0, 1}."""
        v = self.wind_velocity_m_s
        if v is None:
            return None

        def cells(speed_m_s: float, size_m: float) -> int:
            return max(-1, min(1, round(speed_m_s * step_s / size_m)))

        return cells(v[0], cell_m), cells(v[1], cell_m), cells(v[2], cell_up_m)

