"""Bring a vehicle up the ArduPilot way: streams, readiness, GUIDED, arm, take off at once, AUTO."""

from __future__ import annotations

import asyncio
import contextlib
import time
from collections.abc import Sequence

from pymavlink.dialects.v20 import ardupilotmega as mavlink2

from groundctl import commands, mission_client
from groundctl.errors import CommandFailed, LinkClosed, LinkTimeout, MissionRejected, NotReady
from groundctl.link import VehicleLink
from groundctl.mission_client import MissionItem
from groundctl.telemetry import VehicleTelemetry

STREAMED = (mavlink2.MAVLINK_MSG_ID_SYS_STATUS, mavlink2.MAVLINK_MSG_ID_GPS_RAW_INT,
            mavlink2.MAVLINK_MSG_ID_GLOBAL_POSITION_INT, mavlink2.MAVLINK_MSG_ID_LOCAL_POSITION_NED,
            mavlink2.MAVLINK_MSG_ID_BATTERY_STATUS, mavlink2.MAVLINK_MSG_ID_MISSION_CURRENT,
            mavlink2.MAVLINK_MSG_ID_EXTENDED_SYS_STATE, mavlink2.MAVLINK_MSG_ID_WIND,
            mavlink2.MAVLINK_MSG_ID_EKF_STATUS_REPORT)
"""What the controller reads, asked for at the telemetry rate (ArduPilot SITL streams only HEARTBEAT until
asked). MISSION_ITEM_REACHED, STATUSTEXT and ADSB_VEHICLE are sent on events, not streamed."""
SLOW_STREAMED = (mavlink2.MAVLINK_MSG_ID_HOME_POSITION,)
"""Asked for at 1 Hz: home changes rarely, but ArduPilot sends it only once it is set."""

STREAM_COMMAND_TIMING = {True: {"timeout_s": 0.25, "retries": 40}, False: {"timeout_s": 1.0, "retries": 8}}
"""SET_MESSAGE_INTERVAL patience per message, by whether the vehicle is on this machine. A round trip gets
through 50% loss each way one time in four: loopback sends 41 times 0.25 s apart (10 s, for a machine so
loaded that the emulator answers late too; one message in 130,000 fails on loss alone), a radio link 9 times
1 s apart (one in 13; the caller retries the whole request)."""

# REQUEST_DATA_STREAM ids covering STREAMED, for autopilots without SET_MESSAGE_INTERVAL.
_LEGACY_STREAMS = (mavlink2.MAV_DATA_STREAM_EXTENDED_STATUS, mavlink2.MAV_DATA_STREAM_POSITION,
                   mavlink2.MAV_DATA_STREAM_EXTRA1, mavlink2.MAV_DATA_STREAM_EXTRA2,
                   mavlink2.MAV_DATA_STREAM_EXTRA3)


async def request_streams(link: VehicleLink, rate_hz: float = 4.0,
                          messages: Sequence[int] = STREAMED) -> dict[int, bool]:
    """Ask for the telemetry the controller needs with MAV_CMD_SET_MESSAGE_INTERVAL.

    An autopilot that answers UNSUPPORTED to the first request gets REQUEST_DATA_STREAM for the classic
    stream groups instead. A single message refused (DENIED/FAILED: the autopilot cannot send it) is
    recorded and skipped.

    Args:
        link: the vehicle.
        rate_hz: the rate of the regular messages (wall-clock Hz).
        messages: message ids to stream at ``rate_hz`` (HOME_POSITION is added at 1 Hz).

    Returns:
        Message id -> accepted (all True after the REQUEST_DATA_STREAM fallback).

    Raises:
        LinkTimeout: the vehicle did not answer.
    """
    wanted = [(msg_id, rate_hz) for msg_id in messages] + [(msg_id, 1.0) for msg_id in SLOW_STREAMED]
    accepted: dict[int, bool] = {}
    timing = STREAM_COMMAND_TIMING[link.transport.loopback]
    for msg_id, hz in wanted:
        try:
            await commands.set_message_interval(link, msg_id, hz, **timing)  # type: ignore[arg-type]
            accepted[msg_id] = True
        except CommandFailed as exc:
            if exc.result == mavlink2.MAV_RESULT_UNSUPPORTED and not any(accepted.values()):
                request_data_streams(link, rate_hz)
                return {m: True for m, _ in wanted}
            accepted[msg_id] = False
    return accepted


def request_data_streams(link: VehicleLink, rate_hz: float) -> None:
    """The pre-2018 way: REQUEST_DATA_STREAM per stream group (no acknowledgement; resent by callers)."""
    for stream_id in _LEGACY_STREAMS:
        link.send(link.mav.request_data_stream_encode(link.target_system or 0, link.target_component,
                                                      stream_id, max(1, round(rate_hz)), 1))


async def wait_ready(link: VehicleLink, telemetry: VehicleTelemetry, timeout_s: float = 60.0,
                     home_request_period_s: float = 2.0, stream_rate_hz: float = 2.0) -> None:
    """Wait until the vehicle may arm by ArduPilot's rules (``telemetry.ready_to_arm``).

    ``telemetry`` must be attached to ``link``. HOME_POSITION is asked for (MAV_CMD_REQUEST_MESSAGE) while
    it is missing: at once, every ``home_request_period_s``, and as soon as everything else is ready, so
    a slow HOME_POSITION stream does not delay the launch.

    Raises:
        NotReady: not ready within ``timeout_s`` (a LinkTimeout; ``reasons`` says what is missing).
    """
    deadline = time.monotonic() + timeout_s
    next_home_request = time.monotonic()
    next_stream_check = time.monotonic() + STREAM_RECHECK_S
    asked_when_ready = False
    with link.subscribe(("SYS_STATUS", "EKF_STATUS_REPORT", "GPS_RAW_INT", "HOME_POSITION")) as updates:
        while not telemetry.ready_to_arm:
            now = time.monotonic()
            if now >= deadline:
                raise NotReady(link.name, timeout_s, telemetry.not_ready_reasons())
            only_home = telemetry.not_ready_reasons() == ["no HOME_POSITION"]
            if telemetry.home is None and (now >= next_home_request or (only_home and not asked_when_ready)):
                asked_when_ready = asked_when_ready or only_home
                next_home_request = now + home_request_period_s
                _request_home_soon(link)
            if now >= next_stream_check:
                next_stream_check = now + STREAM_RECHECK_S
                _rerequest_missing(link, telemetry, stream_rate_hz)
            with contextlib.suppress(LinkTimeout):
                await updates.next(min(deadline - now, 0.5))


STREAM_RECHECK_S = 3.0
"""While not ready, a readiness message still never seen after this long is asked for again: its request can
look acknowledged when a late COMMAND_ACK of the request before it (same command, resent under loss) came
instead of its own, which names only the command."""


def _rerequest_missing(link: VehicleLink, telemetry: VehicleTelemetry, rate_hz: float) -> None:
    missing = [msg_id for msg_id, seen in ((mavlink2.MAVLINK_MSG_ID_SYS_STATUS, telemetry.have_sys_status),
                                           (mavlink2.MAVLINK_MSG_ID_EKF_STATUS_REPORT, telemetry.ekf_flags != 0),
                                           (mavlink2.MAVLINK_MSG_ID_GPS_RAW_INT, telemetry.gps_fix_type != 0))
               if not seen]
    for msg_id in missing:
        link.send(link.mav.command_long_encode(link.target_system or 0, link.target_component,
                                               mavlink2.MAV_CMD_SET_MESSAGE_INTERVAL, 0, msg_id, 1e6 / rate_hz,
                                               0, 0, 0, 0, 0))


def _request_home_soon(link: VehicleLink) -> None:
    # Fire and forget: the answer arrives as a HOME_POSITION that the telemetry picks up; a refusal
    # (not set yet) is normal during boot.
    async def ask() -> None:
        with contextlib.suppress(CommandFailed, LinkTimeout, LinkClosed):
            await commands.command_long(link, mavlink2.MAV_CMD_REQUEST_MESSAGE,
                                        (mavlink2.MAVLINK_MSG_ID_HOME_POSITION,), retries=0, timeout_s=1.0)

    task = asyncio.get_running_loop().create_task(ask())
    _background.add(task)
    task.add_done_callback(_background.discard)


_background: set[asyncio.Task[None]] = set()


async def launch(link: VehicleLink, telemetry: VehicleTelemetry, takeoff_alt_m: float,
                 speed_m_s: float | None = None) -> None:
    """GUIDED, arm, and take off at once (ArduCopter disarms after ~10 s idle on the ground).

    Args:
        takeoff_alt_m: metres above home.
        speed_m_s: if given, DO_CHANGE_SPEED after takeoff (one cell per step: cell_m / step_s).

    Raises:
        CommandFailed: a step was refused (``statustext`` has ArduPilot's reason, e.g. "PreArm: ...").
        LinkTimeout: a step was not answered.
    """
    await commands.set_mode(link, "GUIDED")
    await commands.arm(link)
    await commands.takeoff(link, takeoff_alt_m)
    if speed_m_s is not None:
        await commands.change_speed(link, speed_m_s)


async def start_auto(link: VehicleLink, speed_m_s: float | None = None) -> None:
    """Switch to AUTO (ArduCopter flies from item 1, or the current item when airborne).

    Args:
        speed_m_s: if given, DO_CHANGE_SPEED once in AUTO, so each cell takes one step.
    """
    await commands.set_mode(link, "AUTO")
    if speed_m_s is not None:
        await commands.change_speed(link, speed_m_s)


async def upload_verified(link: VehicleLink, items: Sequence[MissionItem], attempts: int = 2) -> None:
    """Upload, download and compare (ArduPilot's frame 6 -> 3 and item-0 rewrite tolerated); retry once.

    Raises:
        MissionRejected: refused, or still different after ``attempts`` (operation ``verify``).
        LinkTimeout: the vehicle stopped answering.
    """
    problems: list[str] = []
    for _ in range(attempts):
        await mission_client.upload(link, items)
        got = await mission_client.download(link)
        problems = mission_client.mission_differences(items, got)
        if not problems:
            return
    raise MissionRejected("verify", mavlink2.MAV_MISSION_ERROR, "MAV_MISSION_ERROR",
                          "; ".join(problems[:3]))
