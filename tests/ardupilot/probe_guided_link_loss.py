"""What ArduCopter 4.5.6 SITL does when a station steering it in GUIDED goes quiet (docs/links.md).

Run inside the namespace: ``../shared/ardupilot/loopback python -m tests.ardupilot.probe_guided_link_loss``.
Boots one SITL (speedup 5), takes off to 10 m in GUIDED and streams position + velocity targets due east at
5 m/s, four a vehicle second, as groundctl steers. Then three silences, each after 6 s of steering:

1. the targets stop, the heartbeats go on (a station whose steering stalls);
2. everything stops, FS_GCS_ENABLE 0 (ArduCopter's default);
3. everything stops, FS_GCS_ENABLE as groundctl sets it.

For each it prints, in vehicle seconds from the last target: when the copter was below 0.3 m/s, how far past
the last target's position it stopped, the modes it went through and whether it landed. Exit 0 when all ran.
"""

from __future__ import annotations

import math
import os
import subprocess
import sys
import tempfile
import time

os.environ["MAVLINK20"] = "1"
from pymavlink import mavutil  # noqa: E402

from groundctl.ardupilot_flight import failsafe_params  # noqa: E402

M = mavutil.mavlink
LAT0, LON0, ALT0 = 47.3977, 8.5456, 408.0
MODES = {0: "STABILIZE", 3: "AUTO", 4: "GUIDED", 5: "LOITER", 6: "RTL", 9: "LAND", 17: "BRAKE"}


class Copter:
    def __init__(self) -> None:
        workdir = tempfile.mkdtemp(prefix="probe-guided-")
        self.proc = subprocess.Popen([os.environ["ARDUPILOT_BIN"], "--model", "+", "--speedup", "5", "--defaults",
                                      os.environ["ARDUPILOT_PARM"], "-I0", "--home", f"{LAT0},{LON0},{ALT0},0"],
                                     cwd=workdir, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
        time.sleep(0.5)
        self.m = mavutil.mavlink_connection("tcp:127.0.0.1:5760", source_system=255, source_component=190)
        self.m.wait_heartbeat(timeout=30)
        for msg in (M.MAVLINK_MSG_ID_GLOBAL_POSITION_INT, M.MAVLINK_MSG_ID_SYS_STATUS,
                    M.MAVLINK_MSG_ID_EKF_STATUS_REPORT, M.MAVLINK_MSG_ID_EXTENDED_SYS_STATE):
            self.m.mav.command_long_send(1, 1, M.MAV_CMD_SET_MESSAGE_INTERVAL, 0, msg, 1e5, 0, 0, 0, 0, 0)
        self.t_s = 0.0
        self.east = self.north = self.alt = self.speed = 0.0
        self.mode = -1
        self.armed = False
        self.last_hb = 0.0

    def pump(self, wall_s: float, heartbeat: bool = True) -> list[tuple[float, str]]:
        """Read for ``wall_s``; the mode changes seen, with their vehicle time."""
        changes = []
        end = time.time() + wall_s
        while time.time() < end:
            if heartbeat and time.time() - self.last_hb > 0.2:
                self.m.mav.heartbeat_send(M.MAV_TYPE_GCS, M.MAV_AUTOPILOT_INVALID, 0, 0, 0)
                self.last_hb = time.time()
            msg = self.m.recv_match(blocking=True, timeout=0.05)
            if msg is None:
                continue
            kind = msg.get_type()
            if kind == "GLOBAL_POSITION_INT":
                self.t_s = msg.time_boot_ms / 1000.0
                self.north = math.radians(msg.lat / 1e7 - LAT0) * 6378137.0
                self.east = math.radians(msg.lon / 1e7 - LON0) * 6378137.0 * math.cos(math.radians(LAT0))
                self.alt = msg.relative_alt / 1000.0
                self.speed = math.hypot(msg.vx, msg.vy) / 100.0
            elif kind == "STATUSTEXT" and ("ailsafe" in msg.text or "Land" in msg.text):
                changes.append((self.t_s, repr(msg.text)))
            elif kind == "HEARTBEAT" and msg.get_srcSystem() == 1:
                self.armed = bool(msg.base_mode & M.MAV_MODE_FLAG_SAFETY_ARMED)
                if msg.custom_mode != self.mode:
                    self.mode = msg.custom_mode
                    changes.append((self.t_s, MODES.get(self.mode, str(self.mode))))
        return changes

    def command(self, cmd: int, *params: float) -> None:
        p = list(params) + [0.0] * (7 - len(params))
        self.m.mav.command_long_send(1, 1, cmd, 0, *p)

    def param(self, name: str, value: float) -> None:
        self.m.mav.param_set_send(1, 1, name.encode(), value, M.MAV_PARAM_TYPE_REAL32)

    def target(self, east: float, north: float, ve: float) -> None:
        lat = LAT0 + math.degrees(north / 6378137.0)
        lon = LON0 + math.degrees(east / (6378137.0 * math.cos(math.radians(LAT0))))
        mask = (M.POSITION_TARGET_TYPEMASK_YAW_IGNORE | M.POSITION_TARGET_TYPEMASK_YAW_RATE_IGNORE
                | M.POSITION_TARGET_TYPEMASK_AX_IGNORE | M.POSITION_TARGET_TYPEMASK_AY_IGNORE
                | M.POSITION_TARGET_TYPEMASK_AZ_IGNORE)
        self.m.mav.set_position_target_global_int_send(0, 1, 1, M.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT, mask,
                                                        int(lat * 1e7), int(lon * 1e7), 10.0, 0.0, ve, 0.0,
                                                        0, 0, 0, 0, 0)


def ready(c: Copter) -> None:
    began = time.time()
    while time.time() - began < 90:
        s = c.m.recv_match(type="SYS_STATUS", blocking=True, timeout=5)
        e = c.m.recv_match(type="EKF_STATUS_REPORT", blocking=True, timeout=5)
        if s and e and (s.onboard_control_sensors_health & 0x10000000) and (e.flags & 0x213) == 0x213:
            return
    sys.exit("not ready to arm after 90 s")


def steer(c: Copter, vehicle_s: float) -> tuple[float, float]:
    """Targets due east at 5 m/s from where it is, every 0.25 vehicle s; the last target's east and time."""
    east0, t0 = c.east, c.t_s
    east = east0
    while c.t_s - t0 < vehicle_s:
        east = east0 + 5.0 * (c.t_s - t0)
        c.target(east, 0.0, 5.0)
        c.pump(0.05)
    return east, c.t_s


def silence(c: Copter, name: str, heartbeat: bool, watch_s: float = 20.0) -> None:
    last_east, last_t = steer(c, 6.0)
    stopped_at = None
    changes: list[tuple[float, str]] = []
    while c.t_s - last_t < watch_s:
        changes += c.pump(0.05, heartbeat)
        if stopped_at is None and c.speed < 0.3:
            stopped_at = (c.t_s - last_t, c.east - last_east)
    moves = ", ".join(f"{mode} at +{t - last_t:.1f} s" for t, mode in changes) or "none"
    stop = f"below 0.3 m/s at +{stopped_at[0]:.1f} s, {stopped_at[1]:+.1f} m past the last target" \
        if stopped_at else "still moving"
    print(f"{name}: {stop}; mode changes and failsafe texts: {moves}; at the end {c.east - last_east:+.1f} m past "
          f"the last target, alt {c.alt:.1f} m, armed {c.armed}")


def main() -> None:
    c = Copter()
    try:
        ready(c)
        c.command(M.MAV_CMD_DO_SET_MODE, 1, 4)
        c.pump(0.3)
        c.command(M.MAV_CMD_COMPONENT_ARM_DISARM, 1)
        c.pump(0.3)
        c.command(M.MAV_CMD_NAV_TAKEOFF, 0, 0, 0, 0, 0, 0, 10)
        while c.alt < 9.5:
            c.pump(0.1)
        silence(c, "1. targets stop, heartbeats go on", heartbeat=True)
        silence(c, "2. all stops, FS_GCS_ENABLE 0", heartbeat=False)
        c.pump(0.5)
        wanted = failsafe_params(1.0, 5.0)  # the station's 1 s heartbeats at speedup 5
        for name, value in wanted.items():
            c.param(name, value)
        c.pump(0.5)
        c.command(M.MAV_CMD_DO_SET_MODE, 1, 4)
        c.pump(0.5)
        text = ", ".join(f"{k} {v:g}" for k, v in wanted.items())
        silence(c, f"3. all stops, {text}", heartbeat=False, watch_s=40.0)
    finally:
        c.proc.terminate()
        c.proc.wait(timeout=10)


if __name__ == "__main__":
    main()
