"""One vehicle's MAVLink endpoint: bytes in, state changes and replies out (no sockets, no clock)."""

from __future__ import annotations

import math
import time
from typing import Any, Protocol

from planner.world.autopilot import MAH_PER_FUEL_UNIT
from sitl_sim.continuous import guided_target_continuous
from sitl_sim.items import home_item, item_cell
from sitl_sim.mav import ARMABLE_MODES, AUTO, COPTER_MODES, FORCE_ARM_MAGIC, GUIDED, LAND, RTL, mavlink
from sitl_sim.mission_server import MissionServer
from sitl_sim.params import vehicle_params
from sitl_sim.signing import install_safe_check
from sitl_sim.streams import STREAMABLE, StreamSchedule
from sitl_sim.telemetry import SimView, Telemetry
from sitl_sim.vehicle import SEVERITY_INFO, Notice, Vehicle

S = mavlink
ACCEPTED: int = int(S.MAV_RESULT_ACCEPTED)
FAILED: int = int(S.MAV_RESULT_FAILED)
UNSUPPORTED: int = int(S.MAV_RESULT_UNSUPPORTED)
TEMPORARILY_REJECTED: int = int(S.MAV_RESULT_TEMPORARILY_REJECTED)
MAVLINK_EPOCH_UNIX_S = 1420070400
"""Signing timestamps count 10 us units from 2015-01-01 (MAVLink 2 signing spec)."""
FTP_NAK = 129
FTP_ERR_FAIL = 1
DENIED: int = int(S.MAV_RESULT_DENIED)
MAX_PARAM_MAGNITUDE = 1e9
"""A command parameter the emulator acts on must be finite and no larger than this (else MAV_RESULT_DENIED)."""
USED_PARAMS: dict[int, tuple[int, ...]] = {
    int(S.MAV_CMD_COMPONENT_ARM_DISARM): (0, 1),
    int(S.MAV_CMD_DO_SET_MODE): (0, 1),
    int(S.MAV_CMD_NAV_TAKEOFF): (6,),
    int(S.MAV_CMD_DO_SET_MISSION_CURRENT): (0,),
    int(S.MAV_CMD_SET_MESSAGE_INTERVAL): (0, 1),
    int(S.MAV_CMD_REQUEST_MESSAGE): (0,),
    int(S.MAV_CMD_DO_CHANGE_SPEED): (1,),
}
"""The parameters each command reads (others may be NaN, which MAVLink uses for "unchanged")."""
HANDLER_ERRORS = (ValueError, OverflowError, ArithmeticError, IndexError, KeyError, TypeError, AttributeError)
"""What a hostile message may still raise in a handler: the message is dropped and counted, never fatal."""


class SimHost(SimView, Protocol):
    """What a link needs from the engine besides telemetry."""

    sim_step: int
    step_s: float
    rate: float

    def get_t0(self) -> float: ...

    def set_t0(self, value: float) -> None: ...

    def entered_auto(self) -> None: ...

    def vehicle_crashed(self, v: Vehicle, kind: str) -> None: ...

    def stream_time_scale(self) -> float: ...


class _Sink:
    """pymavlink writes packed messages here; the socket loop drains ``out``."""

    def __init__(self) -> None:
        self.out: list[bytes] = []

    def write(self, data: bytes) -> None:
        self.out.append(bytes(data))


class VehicleEndpoint:
    """The MAVLink side of one vehicle (sysid = index + 1, compid 1)."""

    def __init__(
        self,
        sim: SimHost,
        vehicle: Vehicle,
        *,
        signing_key: bytes | None = None,
        signing_streams: dict[tuple[int, int, int], int] | None = None,
        stream_defaults: bool = False,
        now: float = 0.0,
    ) -> None:
        self.sim = sim
        self.v = vehicle
        self.sink = _Sink()
        self.mav = S.MAVLink(self.sink, srcSystem=vehicle.sysid, srcComponent=1)
        self.mav.robust_parsing = True  # a corrupt datagram becomes MAVLink_bad_data, not an exception
        if signing_key is not None:
            self.mav.signing.secret_key = signing_key
            self.mav.signing.sign_outgoing = True
            self.mav.signing.link_id = 0
            self.mav.signing.timestamp = int((time.time() - MAVLINK_EPOCH_UNIX_S) * 1e5)
            self.mav.signing.allow_unsigned_callback = lambda _mav, _msgid: False
            # Vehicles sharing a key share the replay table (``signing_streams``): a frame signed for one is
            # refused by every other; the check verifies the signature before it trusts the timestamp.
            install_safe_check(self.mav, signing_streams if signing_streams is not None else {})
        self.has_client = False
        self.streams = StreamSchedule()
        if stream_defaults:
            self.streams.start_defaults(now)
        self.telemetry = Telemetry(sim, vehicle)
        world = sim.truth.world
        self.params = vehicle_params(
            vehicle.sysid, vehicle.capacity * MAH_PER_FUEL_UNIT, sim.step_s, sim.rate, sim.get_t0, sim.set_t0
        )
        self.gcs_seen_s: float | None = None
        """Sim time of the last HEARTBEAT from the GCS (SYSID_MYGCS): the GCS failsafe counts from it."""
        self.missions = MissionServer(
            home=lambda: home_item(world.frame, vehicle.home_cell),
            on_commit=self._mission_committed,
            on_set_current=self._set_current,
            current=lambda: vehicle.current,
        )
        self.home_sent = False
        self.received = 0
        self.dropped = 0
        """Messages refused because handling them failed (a value no check foresaw): counted in the summary."""
        self.last_drop = ""
        self._after_ack: list[Any] = []

    @property
    def rejected(self) -> int:
        """Messages dropped for a missing or wrong signature."""
        return int(self.mav.signing.reject_count)

    # --- output ----------------------------------------------------------------------------------------

    def send(self, msg: Any) -> None:
        if self.has_client:
            self.mav.send(msg)

    def text(self, text: str, severity: int = SEVERITY_INFO) -> None:
        self.send(S.MAVLink_statustext_message(severity, text.encode()[:50]))

    def take_output(self) -> list[bytes]:
        out = self.sink.out
        self.sink.out = []
        return out

    # --- input -----------------------------------------------------------------------------------------

    def receive(self, data: bytes, now: float) -> int:
        """Parse one datagram and act on every message in it; returns how many were accepted (good CRC, and
        a good signature when signing): only a datagram with one is from a client worth answering."""
        try:
            msgs = self.mav.parse_buffer(data) or []
        except S.MAVError:
            return 0  # only without robust parsing; kept for safety against a garbled header
        accepted = 0
        for msg in msgs:
            kind = msg.get_type()
            if kind == "BAD_DATA":
                continue
            accepted += 1
            self.has_client = True
            self.received += 1
            try:
                self.handle(msg, now)
            except HANDLER_ERRORS as exc:
                # A vehicle on a network must outlive any datagram: the message is dropped and counted (the
                # summary shows the count and the last one), the vehicle goes on flying.
                self.dropped += 1
                self.last_drop = f"{kind}: {type(exc).__name__}: {exc}"[:200]
        return accepted

    def handle(self, msg: Any, now: float) -> None:
        kind = msg.get_type()
        target = getattr(msg, "target_system", None)
        if target is not None and target not in (0, self.v.sysid):
            return
        if kind == "HEARTBEAT":
            if msg.get_srcSystem() == self.params.get("SYSID_MYGCS"):
                self.gcs_seen_s = self.sim.time_boot_ms(now) / 1000.0
        elif kind == "COMMAND_LONG":
            self._command(
                msg,
                [msg.param1, msg.param2, msg.param3, msg.param4, msg.param5, msg.param6, msg.param7],
                now,
                msg.confirmation,
            )
        elif kind == "COMMAND_INT":
            self._command(
                msg,
                [msg.param1, msg.param2, msg.param3, msg.param4, msg.x, msg.y, msg.z],
                now,
                0,
                frame=msg.frame,
            )
        elif kind == "SET_MODE":
            ok = bool(msg.base_mode & S.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED) and self.set_mode(msg.custom_mode)
            self._ack(msg, S.MAVLINK_MSG_ID_SET_MODE, ACCEPTED if ok else FAILED)
        elif kind.startswith("PARAM_"):
            for reply in self.params.handle(msg):
                self.send(reply)
        elif kind == "MISSION_COUNT" and not self.sim.ready(now):
            # ArduCopter 4.5.6 SITL before its EKF and pre-arm checks are good: MISSION_ACK NO_SPACE at once, no
            # request (measured, ../shared/ardupilot/README.md); the same upload once ready is accepted.
            self.send(mavlink.MAVLink_mission_ack_message(msg.get_srcSystem(), msg.get_srcComponent(),
                                                          mavlink.MAV_MISSION_NO_SPACE, msg.mission_type))
        elif kind.startswith("MISSION_"):
            for reply in self.missions.handle(msg, now):
                self.send(reply)
            if kind == "MISSION_SET_CURRENT":
                self.send(self.telemetry.build("MISSION_CURRENT", now))
        elif kind == "REQUEST_DATA_STREAM":
            self.streams.request_stream(msg.req_stream_id, msg.req_message_rate, bool(msg.start_stop), now)
        elif kind == "FILE_TRANSFER_PROTOCOL":
            self._ftp_nak(msg)
        elif kind == "SET_POSITION_TARGET_GLOBAL_INT":
            self._position_target(msg)
        elif kind == "TIMESYNC" and msg.tc1 == 0:
            # As ArduPilot: answer a request with our clock in tc1 and the sender's ts1 echoed (the sender
            # measures its round trip from it).
            self.send(S.MAVLink_timesync_message(max(1, int(now * 1e9)), msg.ts1))

    # --- commands --------------------------------------------------------------------------------------

    def _ack(self, msg: Any, command: int, result: int) -> None:
        self.send(
            S.MAVLink_command_ack_message(command, result, 0, 0, msg.get_srcSystem(), msg.get_srcComponent())
        )

    def _command(self, msg: Any, p: list[float], now: float, confirmation: int, frame: int = 0) -> None:
        cmd = int(msg.command)
        result = self.run_command(cmd, p, now, frame=frame, is_int=msg.get_type() == "COMMAND_INT")
        self._ack(msg, cmd, result)
        after, self._after_ack = self._after_ack, []
        for reply in after:
            self.send(reply)

    def run_command(
        self, cmd: int, p: list[float], now: float, *, frame: int = 0, is_int: bool = False
    ) -> int:
        """Execute a COMMAND_LONG/COMMAND_INT; returns the MAV_RESULT (every command gets an ACK)."""
        v = self.v
        if any(not (math.isfinite(p[i]) and abs(p[i]) <= MAX_PARAM_MAGNITUDE) for i in USED_PARAMS.get(cmd, ())):
            return DENIED
        if cmd == S.MAV_CMD_COMPONENT_ARM_DISARM:
            return self._arm(p[0] >= 0.5, round(p[1]) == FORCE_ARM_MAGIC, now)
        if cmd == S.MAV_CMD_DO_SET_MODE:
            if not (int(p[0]) & S.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED):
                return FAILED
            return ACCEPTED if self.set_mode(int(p[1])) else FAILED
        if cmd == S.MAV_CMD_NAV_TAKEOFF:
            if v.airborne and v.mode == GUIDED:
                return ACCEPTED  # a repeated takeoff (its ACK was lost) changes nothing
            if v.mode != GUIDED or not v.armed or v.crashed:
                return FAILED
            self.notice(v.take_off(float(p[6]), self.sim.truth.world), now)
            return ACCEPTED
        if cmd == S.MAV_CMD_NAV_LAND:
            return ACCEPTED if self.set_mode(LAND) else FAILED
        if cmd == S.MAV_CMD_NAV_RETURN_TO_LAUNCH:
            return ACCEPTED if self.set_mode(RTL) else FAILED
        if cmd == S.MAV_CMD_MISSION_START:
            return ACCEPTED if self.set_mode(AUTO) else FAILED
        if cmd == S.MAV_CMD_DO_SET_MISSION_CURRENT:
            seq = int(p[0])
            if not 0 <= seq < len(self.missions.items(0)):
                return FAILED
            self.missions.set_current(seq)
            self.send(self.telemetry.build("MISSION_CURRENT", now))
            return ACCEPTED
        if cmd == S.MAV_CMD_SET_MESSAGE_INTERVAL:
            name = STREAMABLE.get(int(p[0]))
            if name is None:
                return UNSUPPORTED
            interval_us = p[1]
            # ArduCopter schedules streams on its own clock; the grid emulator on the wall's (docs/emulator.md).
            scale = self.sim.stream_time_scale()
            self.streams.set_interval(
                name, None if interval_us < 0 else (0.25 if interval_us == 0 else interval_us / 1e6) / scale, now
            )
            return ACCEPTED
        if cmd == S.MAV_CMD_REQUEST_MESSAGE:
            return self._send_named(STREAMABLE.get(int(p[0])), now)
        if cmd == S.MAV_CMD_GET_HOME_POSITION:
            return self._send_named("HOME_POSITION", now)
        if cmd == S.MAV_CMD_REQUEST_AUTOPILOT_CAPABILITIES:
            return self._send_named("AUTOPILOT_VERSION", now)
        if cmd == S.MAV_CMD_DO_CHANGE_SPEED:
            if p[1] > 0:
                v.speed_m_s = float(p[1])
            return ACCEPTED
        return UNSUPPORTED

    def _send_named(self, name: str | None, now: float) -> int:
        if name is None:
            return UNSUPPORTED
        msg = self.telemetry.build(name, now)
        if msg is None:
            return TEMPORARILY_REJECTED if name == "HOME_POSITION" else UNSUPPORTED
        # The ACK goes first, as from ArduPilot: a client waiting for it (pymavlink's recv_match drops
        # what does not match) then still sees the message it asked for.
        self._after_ack.append(msg)
        return ACCEPTED

    def _arm(self, arm: bool, force: bool, now: float) -> int:
        v = self.v
        if not arm:
            if not v.armed:
                return ACCEPTED
            if v.airborne and not force:
                self.text("Disarm: vehicle is flying", S.MAV_SEVERITY_CRITICAL)
                return FAILED
            if v.airborne:
                v.crash("disarmed_in_air")
                self.sim.vehicle_crashed(v, "disarmed_in_air")
            v.armed = False
            v.armed_on_ground_since = None
            return ACCEPTED
        if v.armed:
            return ACCEPTED
        if v.crashed:
            self.text("PreArm: Crashed", S.MAV_SEVERITY_CRITICAL)
            return FAILED
        if not force:
            if not self.sim.ready(now):
                self.text("PreArm: EKF3 waiting for GPS config data", S.MAV_SEVERITY_CRITICAL)
                self.text("PreArm: GPS 1: Bad fix", S.MAV_SEVERITY_CRITICAL)
                return FAILED
            if v.mode not in ARMABLE_MODES:
                self.text("Arm: Mode not armable", S.MAV_SEVERITY_CRITICAL)
                return FAILED
        v.armed = True
        if not v.airborne:
            v.armed_on_ground_since = self.sim.sim_step
            v.disarm_at = None
        self.text("Arming motors", S.MAV_SEVERITY_INFO)
        if v.mode == AUTO and not v.airborne:
            self._auto_takeoff(now)
        return ACCEPTED

    def gcs_failsafe(self, now: float) -> None:
        """ArduCopter's GCS failsafe: armed in the air and no GCS HEARTBEAT for FS_GCS_TIMEOUT (sim) seconds since
        the last one: RTL for FS_GCS_ENABLE 1, LAND for the others (FS_GCS_ENABLE 0: nothing, the default)."""
        v = self.v
        enable = int(self.params.get("FS_GCS_ENABLE") or 0)
        if not enable or self.gcs_seen_s is None or not (v.armed and v.airborne) or v.mode in (LAND, RTL):
            return
        if self.sim.time_boot_ms(now) / 1000.0 - self.gcs_seen_s <= (self.params.get("FS_GCS_TIMEOUT") or 5.0):
            return
        action = RTL if enable == 1 else LAND
        self.set_mode(action)
        self.text("GCS Failsafe", S.MAV_SEVERITY_CRITICAL)

    def set_mode(self, mode: int) -> bool:
        """Change flight mode as ArduCopter would; False when refused."""
        v = self.v
        if mode not in COPTER_MODES:
            return False
        if mode == v.mode:
            return True  # repeated mode changes are harmless
        if mode == AUTO:
            if len(self.missions.items(0)) < 2:
                self.text("Mode change to AUTO failed: no mission", S.MAV_SEVERITY_WARNING)
                return False
            v.mode = AUTO
            # ArduCopter (MIS_RESTART=0) resumes the active item when AUTO is re-entered, e.g. after a LOITER
            # pause; only a mission that has not started (or has finished) begins again at item 1.
            if v.current < 1 or v.current >= len(self.missions.items(0)):
                v.set_current(1)
            self.sim.entered_auto()
            if v.armed and not v.airborne:
                self._auto_takeoff(0.0)
            return True
        v.mode = mode
        v.guided_target = None
        return True

    def _auto_takeoff(self, now: float) -> None:
        """AUTO on the ground and armed: run item 1 (NAV_TAKEOFF) at once, like a GUIDED takeoff."""
        v = self.v
        items = self.missions.items(0)
        if len(items) < 2 or v.crashed:
            return
        item = items[1]
        world = self.sim.truth.world
        if item.command == S.MAV_CMD_NAV_TAKEOFF:
            alt = item.z if item.frame != S.MAV_FRAME_GLOBAL else item.z - world.frame.origin_alt_m
        else:
            cell = item_cell(item, world.frame, world.frame.origin_alt_m, v.cell)
            alt = (cell[2] + 0.5) * world.frame.cell_up_m
        self.notice(v.take_off(alt, world), now)
        if item.command == S.MAV_CMD_NAV_TAKEOFF:
            v.set_current(1)
            self.notice(Notice("reached", seq=1), now)
            self.notice(Notice("text", text="Reached command #1"), now)
            v.set_current(2)
            self.notice(Notice("current", seq=2), now)

    def _position_target(self, msg: Any) -> None:
        v = self.v
        if v.mode != GUIDED or not v.airborne:
            return
        world = self.sim.truth.world
        alt = msg.alt
        if not math.isfinite(alt) or abs(alt) > MAX_PARAM_MAGNITUDE:
            return
        if msg.coordinate_frame in (S.MAV_FRAME_GLOBAL_RELATIVE_ALT, S.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT):
            alt += world.frame.origin_alt_m
        target = world.frame.geo_to_cell(msg.lat_int / 1e7, msg.lon_int / 1e7, alt)
        if world.in_bounds(target):
            v.guided_target = target
        if v.kin is not None and v.clock_s is not None:
            guided_target_continuous(v, world, msg, alt)

    def _ftp_nak(self, msg: Any) -> None:
        """Refuse MAVFTP so MAVProxy falls back to the parameter protocol at once (FIELD-NOTES)."""
        payload = list(msg.payload)
        reply = [0] * 251
        seq = (payload[0] | (payload[1] << 8)) + 1
        reply[0], reply[1] = seq & 0xFF, (seq >> 8) & 0xFF
        reply[2] = payload[2]  # session
        reply[3] = FTP_NAK
        reply[4] = 1  # size of the data: one error code
        reply[5] = payload[3]  # the opcode refused
        reply[12] = FTP_ERR_FAIL
        self.send(
            S.MAVLink_file_transfer_protocol_message(0, msg.get_srcSystem(), msg.get_srcComponent(), reply)
        )

    # --- mission hooks ---------------------------------------------------------------------------------

    def _mission_committed(self, mission_type: int, items: list[Any]) -> None:
        if mission_type == S.MAV_MISSION_TYPE_MISSION:
            self.v.set_items(list(items))

    def _set_current(self, seq: int) -> None:
        self.v.set_current(seq)

    # --- periodic --------------------------------------------------------------------------------------

    def poll(self, now: float) -> None:
        """Send what is due: streams, a mission re-request, HOME_POSITION once ready."""
        for reply in self.missions.poll(now):
            self.send(reply)
        if not self.has_client:
            return
        if not self.home_sent and self.sim.ready(now):
            self.home_sent = True
            self.send(self.telemetry.build("HOME_POSITION", now))
        for name in self.streams.take_due(now):
            msg = self.telemetry.build(name, now)
            if msg is not None:
                self.mav.send(msg)

    def notice(self, note: Notice, now: float) -> None:
        """Report what the vehicle's step produced."""
        if note.kind == "reached":
            self.send(S.MAVLink_mission_item_reached_message(note.seq))
        elif note.kind == "current":
            self.send(self.telemetry.build("MISSION_CURRENT", now))
        elif note.kind == "text":
            self.text(note.text, note.severity)
