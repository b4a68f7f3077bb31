"""Which telemetry messages a vehicle streams and when (wall-clock intervals, as the client asked)."""

from __future__ import annotations

from dataclasses import dataclass, field

from sitl_sim.mav import mavlink

STREAM_GROUPS: dict[int, tuple[str, ...]] = {
    mavlink.MAV_DATA_STREAM_EXTENDED_STATUS: (
        "SYS_STATUS",
        "GPS_RAW_INT",
        "MISSION_CURRENT",
        "EXTENDED_SYS_STATE",
    ),
    mavlink.MAV_DATA_STREAM_POSITION: ("GLOBAL_POSITION_INT", "LOCAL_POSITION_NED"),
    mavlink.MAV_DATA_STREAM_EXTRA1: ("ATTITUDE",),
    mavlink.MAV_DATA_STREAM_EXTRA2: ("VFR_HUD",),
    mavlink.MAV_DATA_STREAM_EXTRA3: ("WIND", "BATTERY_STATUS", "EKF_STATUS_REPORT", "SYSTEM_TIME"),
    mavlink.MAV_DATA_STREAM_RAW_SENSORS: (),
    mavlink.MAV_DATA_STREAM_RC_CHANNELS: (),
    mavlink.MAV_DATA_STREAM_RAW_CONTROLLER: (),
}
"""REQUEST_DATA_STREAM ids to the messages they start (MAV_DATA_STREAM_ALL starts every group)."""

STREAMABLE: dict[int, str] = {
    mavlink.MAVLINK_MSG_ID_HEARTBEAT: "HEARTBEAT",
    mavlink.MAVLINK_MSG_ID_SYS_STATUS: "SYS_STATUS",
    mavlink.MAVLINK_MSG_ID_SYSTEM_TIME: "SYSTEM_TIME",
    mavlink.MAVLINK_MSG_ID_GPS_RAW_INT: "GPS_RAW_INT",
    mavlink.MAVLINK_MSG_ID_ATTITUDE: "ATTITUDE",
    mavlink.MAVLINK_MSG_ID_LOCAL_POSITION_NED: "LOCAL_POSITION_NED",
    mavlink.MAVLINK_MSG_ID_GLOBAL_POSITION_INT: "GLOBAL_POSITION_INT",
    mavlink.MAVLINK_MSG_ID_MISSION_CURRENT: "MISSION_CURRENT",
    mavlink.MAVLINK_MSG_ID_VFR_HUD: "VFR_HUD",
    mavlink.MAVLINK_MSG_ID_BATTERY_STATUS: "BATTERY_STATUS",
    mavlink.MAVLINK_MSG_ID_EXTENDED_SYS_STATE: "EXTENDED_SYS_STATE",
    mavlink.MAVLINK_MSG_ID_HOME_POSITION: "HOME_POSITION",
    mavlink.MAVLINK_MSG_ID_WIND: "WIND",
    mavlink.MAVLINK_MSG_ID_EKF_STATUS_REPORT: "EKF_STATUS_REPORT",
    mavlink.MAVLINK_MSG_ID_AUTOPILOT_VERSION: "AUTOPILOT_VERSION",
}
"""Messages SET_MESSAGE_INTERVAL and REQUEST_MESSAGE accept (others: MAV_RESULT_UNSUPPORTED)."""

DEFAULT_STREAM_HZ = 4.0
"""``--stream-defaults``: every group at this rate (MAVProxy's default --streamrate is also 4 Hz)."""

HEARTBEAT_S = 1.0
"""HEARTBEAT goes out once a second whatever a client asks (a link's liveness, never switched off or flooded)."""
INTERVAL_RANGE_S = (0.01, 60.0)
"""A requested stream interval is clamped to this (100 Hz at most, at least once a minute)."""


@dataclass
class StreamSchedule:
    """Intervals (wall seconds) and next due times of one vehicle's streamed messages."""

    intervals: dict[str, float] = field(default_factory=lambda: {"HEARTBEAT": HEARTBEAT_S})
    due: dict[str, float] = field(default_factory=dict)
    next_due: float = 0.0
    """The earliest due time of any stream (the socket loop checks only this per vehicle)."""

    def set_interval(self, name: str, interval_s: float | None, now: float) -> None:
        """Stream ``name`` every ``interval_s`` seconds; None stops it (HEARTBEAT cannot be changed)."""
        if name == "HEARTBEAT":
            return
        if interval_s is None or not interval_s > 0:  # NaN stops it too
            self.intervals.pop(name, None)
            self.due.pop(name, None)
        else:
            interval_s = min(max(interval_s, INTERVAL_RANGE_S[0]), INTERVAL_RANGE_S[1])
            self.intervals[name] = interval_s
            self.due[name] = now
        self._refresh()

    def request_stream(self, stream_id: int, rate_hz: float, start: bool, now: float) -> None:
        """REQUEST_DATA_STREAM: start (at ``rate_hz``) or stop one group, or all with MAV_DATA_STREAM_ALL."""
        groups = (
            STREAM_GROUPS.values()
            if stream_id == mavlink.MAV_DATA_STREAM_ALL
            else [STREAM_GROUPS.get(stream_id, ())]
        )
        interval = 1.0 / rate_hz if (start and rate_hz > 0) else None
        for names in groups:
            for name in names:
                self.set_interval(name, interval, now)

    def start_defaults(self, now: float) -> None:
        self.request_stream(mavlink.MAV_DATA_STREAM_ALL, DEFAULT_STREAM_HZ, True, now)

    def take_due(self, now: float) -> list[str]:
        """The names due at ``now``; their next due times move on by one interval (no burst catch-up)."""
        if now < self.next_due:
            return []
        names = []
        for name, interval in self.intervals.items():
            due = self.due.get(name, now)
            if due <= now:
                names.append(name)
                due += interval
                self.due[name] = due if due > now else now + interval
        self._refresh()
        return names

    def _refresh(self) -> None:
        self.next_due = min((self.due.get(n, 0.0) for n in self.intervals), default=float("inf"))
