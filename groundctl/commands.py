"""MAVLink commands (COMMAND_LONG with COMMAND_ACK), ArduCopter mode changes, message rates and parameters."""

from __future__ import annotations

import contextlib
import math
from collections.abc import Sequence

from pymavlink.dialects.v20 import ardupilotmega as mavlink2

from groundctl.errors import CommandFailed, LinkTimeout, ParamRejected
from groundctl.link import Message, VehicleLink

COPTER_MODES: dict[str, int] = {"STABILIZE": 0, "ALT_HOLD": 2, "AUTO": 3, "GUIDED": 4, "LOITER": 5, "RTL": 6,
                                "LAND": 9, "BRAKE": 17}
"""ArduCopter custom modes (HEARTBEAT.custom_mode), as FIELD-NOTES lists them."""

ARM_FORCE_MAGIC = 21196
"""param2 of MAV_CMD_COMPONENT_ARM_DISARM that skips the pre-arm checks (ArduPilot and PX4)."""


def enum_name(enum: str, value: int) -> str:
    """The dialect's name for an enum value (``MAV_RESULT``, 4 -> ``MAV_RESULT_FAILED``), or the number."""
    entry = mavlink2.enums.get(enum, {}).get(value)
    return entry.name if entry is not None else f"{enum}({value})"


def _ack_for(link: VehicleLink, command: int):  # type: ignore[no-untyped-def]
    me = link.mav.srcSystem

    def match(msg: Message) -> bool:
        if msg.get_type() != "COMMAND_ACK" or msg.command != command:
            return False
        # target_system is a MAVLink 2 extension: 0 from vehicles that leave it unset.
        return getattr(msg, "target_system", 0) in (0, me)

    return match


async def command_long(link: VehicleLink, command: int, params: Sequence[float] = (), *, retries: int = 3,
                       timeout_s: float = 1.0, in_progress_timeout_s: float = 30.0) -> Message:
    """Send a COMMAND_LONG and wait for its COMMAND_ACK, resending on silence.

    Each resend increments ``confirmation``, as the command protocol asks, so the vehicle can tell a
    retry from a new command. MAV_RESULT_IN_PROGRESS extends the wait (no resend) until a final result.

    Args:
        link: the vehicle.
        command: a MAV_CMD id.
        params: up to seven parameters (the rest are 0).
        retries: resends after the first attempt.
        timeout_s: wait per attempt.
        in_progress_timeout_s: how long a command reported IN_PROGRESS may take to finish.

    Returns:
        The accepting COMMAND_ACK.

    Raises:
        CommandFailed: the vehicle answered with a result other than ACCEPTED.
        LinkTimeout: no answer after all retries.
        LinkClosed: the link was closed.
    """
    if len(params) > 7:
        raise ValueError("COMMAND_LONG takes at most seven parameters")
    p = [float(x) for x in params] + [0.0] * (7 - len(params))
    texts: list[str] = []
    remove = link.add_listener(lambda m: texts.append(m.text), "STATUSTEXT")
    try:
        async with link.command_lock:
            with link.subscribe(_ack_for(link, command)) as acks:
                for attempt in range(retries + 1):
                    link.send(link.mav.command_long_encode(link.target_system or 0, link.target_component,
                                                           command, min(attempt, 255), *p))
                    try:
                        ack = await acks.next(link.patience_s(timeout_s))
                    except LinkTimeout:
                        continue
                    while ack.result == mavlink2.MAV_RESULT_IN_PROGRESS:
                        ack = await acks.next(in_progress_timeout_s)
                    if ack.result == mavlink2.MAV_RESULT_ACCEPTED:
                        return ack
                    raise CommandFailed(command, enum_name("MAV_CMD", command), ack.result,
                                        enum_name("MAV_RESULT", ack.result), texts[-1] if texts else "")
    finally:
        remove()
    raise LinkTimeout(f"{link.name}: {enum_name('MAV_CMD', command)} not acknowledged after "
                      f"{retries + 1} attempts of {timeout_s:.1f} s")


async def arm(link: VehicleLink, force: bool = False) -> None:
    """Arm (MAV_CMD_COMPONENT_ARM_DISARM param1=1); ``force`` skips the vehicle's pre-arm checks."""
    await command_long(link, mavlink2.MAV_CMD_COMPONENT_ARM_DISARM, (1, ARM_FORCE_MAGIC if force else 0))


async def disarm(link: VehicleLink, force: bool = False) -> None:
    """Disarm; ``force`` disarms even in the air (the vehicle falls: emergencies only)."""
    await command_long(link, mavlink2.MAV_CMD_COMPONENT_ARM_DISARM, (0, ARM_FORCE_MAGIC if force else 0))


async def set_mode(link: VehicleLink, mode: int | str) -> None:
    """Switch the custom (ArduCopter) mode with MAV_CMD_DO_SET_MODE param1=1 (custom mode enabled).

    Args:
        mode: a COPTER_MODES name (``"GUIDED"``) or the custom mode number.
    """
    number = COPTER_MODES[mode.upper()] if isinstance(mode, str) else int(mode)
    await command_long(link, mavlink2.MAV_CMD_DO_SET_MODE,
                       (mavlink2.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, number))


async def takeoff(link: VehicleLink, alt_m: float) -> None:
    """MAV_CMD_NAV_TAKEOFF to ``alt_m`` above home (ArduCopter: in GUIDED, armed)."""
    await command_long(link, mavlink2.MAV_CMD_NAV_TAKEOFF, (0, 0, 0, math.nan, 0, 0, alt_m))


async def land(link: VehicleLink) -> None:
    """Land where the vehicle is (ArduCopter LAND mode; it disarms after touchdown)."""
    await set_mode(link, "LAND")


async def rtl(link: VehicleLink) -> None:
    """Return to launch and land (ArduCopter RTL mode)."""
    await set_mode(link, "RTL")


async def change_speed(link: VehicleLink, speed_m_s: float) -> None:
    """MAV_CMD_DO_CHANGE_SPEED: ground speed (param1=1) to ``speed_m_s``, throttle unchanged (-1)."""
    await command_long(link, mavlink2.MAV_CMD_DO_CHANGE_SPEED, (1, speed_m_s, -1))


async def set_message_interval(link: VehicleLink, msg_id: int, rate_hz: float, *, retries: int = 3,
                               timeout_s: float = 1.0) -> None:
    """MAV_CMD_SET_MESSAGE_INTERVAL: stream ``msg_id`` at ``rate_hz`` (0 or less stops it)."""
    interval_us = 1e6 / rate_hz if rate_hz > 0 else -1
    await command_long(link, mavlink2.MAV_CMD_SET_MESSAGE_INTERVAL, (msg_id, interval_us), retries=retries,
                       timeout_s=timeout_s)


async def request_message(link: VehicleLink, msg_id: int, timeout_s: float = 1.5) -> Message:
    """MAV_CMD_REQUEST_MESSAGE: ask for one ``msg_id`` message now and return it.

    Raises:
        CommandFailed: the vehicle refused.
        LinkTimeout: the ack or the message did not come.
    """
    wanted = mavlink2.mavlink_map[msg_id].msgname if msg_id in mavlink2.mavlink_map else None
    with link.subscribe(lambda m: m.get_msgId() == msg_id) as replies:
        await command_long(link, mavlink2.MAV_CMD_REQUEST_MESSAGE, (msg_id,))
        try:
            return await replies.next(timeout_s)
        except LinkTimeout:
            raise LinkTimeout(f"{link.name}: {wanted or msg_id} not sent after REQUEST_MESSAGE") from None


def _param_match(name: str):  # type: ignore[no-untyped-def]
    def match(msg: Message) -> bool:
        return bool(msg.get_type() == "PARAM_VALUE" and msg.param_id == name)
    return match


def _same_value(a: float, b: float) -> bool:
    # PARAM_VALUE carries a float32: compare at that precision.
    return math.isclose(a, b, rel_tol=1e-6, abs_tol=1e-6)


async def param_set(link: VehicleLink, name: str, value: float, *,
                    param_type: int = mavlink2.MAV_PARAM_TYPE_REAL32, retries: int = 3,
                    timeout_s: float = 1.0) -> float:
    """PARAM_SET confirmed by the PARAM_VALUE the vehicle echoes; resent on silence.

    Returns:
        The value the vehicle reports.

    Raises:
        ParamRejected: the vehicle reports a different value (unknown, read-only or clamped).
        LinkTimeout: no PARAM_VALUE after all retries.
    """
    if len(name) > 16:
        raise ValueError(f"parameter name {name!r} is longer than 16 characters")
    with link.subscribe(_param_match(name)) as values:
        for _ in range(retries + 1):
            link.send(link.mav.param_set_encode(link.target_system or 0, link.target_component,
                                                name.encode(), float(value), param_type))
            try:
                reply = await values.next(timeout_s)
            except LinkTimeout:
                continue
            got = float(reply.param_value)
            if not _same_value(got, float(value)):
                # A stale echo of an earlier value may come first: give the fresh one a moment.
                with contextlib.suppress(LinkTimeout):
                    reply = await values.next(min(timeout_s, 0.2))
                    got = float(reply.param_value)
            if _same_value(got, float(value)):
                return got
            raise ParamRejected(name, float(value), got)
    raise LinkTimeout(f"{link.name}: PARAM_SET {name} not confirmed after {retries + 1} attempts")


async def param_get(link: VehicleLink, name: str, *, retries: int = 3, timeout_s: float = 1.0) -> float:
    """PARAM_REQUEST_READ by name.

    Raises:
        LinkTimeout: no PARAM_VALUE after all retries (also what an unknown name looks like).
    """
    with link.subscribe(_param_match(name)) as values:
        for _ in range(retries + 1):
            link.send(link.mav.param_request_read_encode(link.target_system or 0, link.target_component,
                                                         name.encode(), -1))
            try:
                return float((await values.next(timeout_s)).param_value)
            except LinkTimeout:
                continue
    raise LinkTimeout(f"{link.name}: parameter {name} not received after {retries + 1} attempts")
