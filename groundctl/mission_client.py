"""The mission microservice, ground side (upload, download, clear, set current), and routes as items."""

from __future__ import annotations

import asyncio
import math
from collections.abc import Sequence
from dataclasses import dataclass

from pymavlink.dialects.v20 import ardupilotmega as mavlink2

from groundctl.commands import command_long, enum_name
from groundctl.errors import CommandFailed, LinkError, LinkTimeout, MissionRejected
from groundctl.link import Message, Subscription, VehicleLink
from planner.world.grid import Frame
from planner.world.route import Route
from planner.world.types import WAIT

MISSION = mavlink2.MAV_MISSION_TYPE_MISSION
REJECT_RESTARTS = 1
"""An upload refused by MISSION_ACK is started over this many times before MissionRejected."""
FENCE = mavlink2.MAV_MISSION_TYPE_FENCE
RALLY = mavlink2.MAV_MISSION_TYPE_RALLY

HANDSHAKE_TIMEOUT_S = 1.5
"""The spec's default protocol timeout (MISSION_COUNT -> first request, last item -> ACK, list -> count)."""
ITEM_TIMEOUT_S = 0.25
"""The spec's default per-item timeout."""
RETRIES = 5
"""The spec's retry count before a transfer is abandoned."""

_FRAME_ALIASES = {mavlink2.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT: mavlink2.MAV_FRAME_GLOBAL_RELATIVE_ALT,
                  mavlink2.MAV_FRAME_GLOBAL_INT: mavlink2.MAV_FRAME_GLOBAL,
                  mavlink2.MAV_FRAME_GLOBAL_TERRAIN_ALT_INT: mavlink2.MAV_FRAME_GLOBAL_TERRAIN_ALT}
"""The _INT frames say only how x/y are encoded; ArduPilot stores and reports the plain frame (6 -> 3)."""


@dataclass(frozen=True)
class MissionItem:
    """One MISSION_ITEM_INT: ``x``/``y`` lat/lon in degrees * 1e7, ``z`` metres (datum by frame)."""

    seq: int
    frame: int
    command: int
    param1: float = 0.0
    param2: float = 0.0
    param3: float = 0.0
    param4: float = 0.0
    x: int = 0
    y: int = 0
    z: float = 0.0
    current: int = 0
    autocontinue: int = 1
    mission_type: int = MISSION

    @property
    def lat_deg(self) -> float:
        return self.x / 1e7

    @property
    def lon_deg(self) -> float:
        return self.y / 1e7

    def encode(self, link: VehicleLink) -> Message:
        """The MISSION_ITEM_INT for ``link``'s vehicle."""
        return link.mav.mission_item_int_encode(
            link.target_system or 0, link.target_component, self.seq, self.frame, self.command, self.current,
            self.autocontinue, self.param1, self.param2, self.param3, self.param4, self.x, self.y, self.z,
            self.mission_type)

    @classmethod
    def from_message(cls, msg: Message) -> MissionItem:
        """From a MISSION_ITEM_INT, or an old float MISSION_ITEM (degrees converted to 1e7 integers)."""
        if msg.get_type() == "MISSION_ITEM":
            x, y = int(round(msg.x * 1e7)), int(round(msg.y * 1e7))
        else:
            x, y = int(msg.x), int(msg.y)
        return cls(seq=msg.seq, frame=msg.frame, command=msg.command, param1=msg.param1, param2=msg.param2,
                   param3=msg.param3, param4=msg.param4, x=x, y=y, z=float(msg.z), current=msg.current,
                   autocontinue=msg.autocontinue, mission_type=getattr(msg, "mission_type", MISSION))


def _for_us(link: VehicleLink, msg: Message, mission_type: int) -> bool:
    # target_system may be 0 from vehicles that broadcast; mission_type is a MAVLink 2 extension (0 default).
    return (getattr(msg, "target_system", 0) in (0, link.mav.srcSystem)
            and getattr(msg, "mission_type", MISSION) == mission_type)


def _rejected(operation: str, result: int, detail: str = "") -> MissionRejected:
    return MissionRejected(operation, result, enum_name("MAV_MISSION_RESULT", result), detail)


async def _next_or_resend(link: VehicleLink, replies: Subscription, resend: Message, timeout_s: float,
                          retries: int, what: str) -> Message:
    """Wait for a reply, resending ``resend`` on each timeout, up to ``retries`` times."""
    for attempt in range(retries + 1):
        try:
            return await replies.next(timeout_s)
        except LinkTimeout:
            if attempt < retries:
                link.send(resend)
    raise LinkTimeout(f"{link.name}: mission {what}: no answer after {retries} retries")


async def upload(link: VehicleLink, items: Sequence[MissionItem], mission_type: int = MISSION, *,
                 timeout_s: float = HANDSHAKE_TIMEOUT_S, item_timeout_s: float = ITEM_TIMEOUT_S,
                 retries: int = RETRIES) -> None:
    """Upload a mission: MISSION_COUNT, then answer each MISSION_REQUEST_INT / MISSION_REQUEST with
    MISSION_ITEM_INT, until MISSION_ACK.

    Requests may come in any order and repeat (the vehicle re-requests what it lost); each is answered.
    On silence the last message is resent (COUNT before the first request, else the last item).

    Args:
        link: the vehicle.
        items: the items, ``seq`` 0..n-1 in order (item 0 is home for ArduPilot).
        mission_type: MISSION, FENCE or RALLY.

    Raises:
        MissionRejected: MISSION_ACK with an error (the vehicle keeps its old mission).
        LinkTimeout: the vehicle stopped answering for more than ``retries`` timeouts.
        ValueError: items are not numbered 0..n-1.
    """
    if any(item.seq != i for i, item in enumerate(items)):
        raise ValueError("mission items must be numbered 0..n-1 in order")
    if any(item.mission_type != mission_type for item in items):
        raise ValueError("every item's mission_type must match the upload's")
    count = len(items)

    def reply(msg: Message) -> bool:
        return (msg.get_type() in ("MISSION_REQUEST_INT", "MISSION_REQUEST", "MISSION_ACK")
                and _for_us(link, msg, mission_type))

    async with link.mission_lock:
        with link.subscribe(reply) as replies:
            last: Message = link.mav.mission_count_encode(link.target_system or 0, link.target_component,
                                                          count, mission_type)
            link.send(last)
            requested: set[int] = set()
            restarts_left = REJECT_RESTARTS
            while True:
                wait_s = link.patience_s(item_timeout_s if requested and len(requested) < count else timeout_s)
                msg = await _next_or_resend(link, replies, last, wait_s, retries, "upload")
                if msg.get_type() == "MISSION_ACK":
                    if msg.type != mavlink2.MAV_MISSION_ACCEPTED:
                        if restarts_left > 0:
                            # One refusal may be transient (ArduPilot answers NO_SPACE just after boot) or
                            # not the vehicle's at all (a spoofed ACK): start over once before giving up.
                            restarts_left -= 1
                            requested.clear()
                            last = link.mav.mission_count_encode(link.target_system or 0, link.target_component,
                                                                 count, mission_type)
                            link.send(last)
                            continue
                        raise _rejected("upload", msg.type)
                    if count == 0 or len(requested) == count:
                        return
                    if requested:
                        # It finished another transfer (ours superseded one whose MISSION_COUNT it never got,
                        # and it went on asking for that one's items, answered with ours): it holds a short
                        # mix of both. Start over. Measured in the dynamic scenario under 20% loss: the route
                        # taken as uploaded was not on board, and the vehicle chased a waypoint of the mix
                        # into an obstacle for 8 steps.
                        requested.clear()
                        last = link.mav.mission_count_encode(link.target_system or 0, link.target_component,
                                                             count, mission_type)
                        link.send(last)
                    continue  # an ACCEPTED left over from an earlier transfer: not ours
                if not 0 <= msg.seq < count:
                    raise _rejected("upload", mavlink2.MAV_MISSION_INVALID_SEQUENCE,
                                    f"vehicle asked for item {msg.seq} of {count}")
                requested.add(msg.seq)
                last = items[msg.seq].encode(link)
                link.send(last)


async def upload_many(uploads: Sequence[tuple[VehicleLink, Sequence[MissionItem]]],
                      mission_type: int = MISSION) -> list[Exception | None]:
    """Upload to many vehicles at once (one coroutine per link; a slow or failing link delays no other).

    Returns:
        Per upload, in order: None when accepted, else the exception (MissionRejected, LinkError).
    """
    async def one(link: VehicleLink, items: Sequence[MissionItem]) -> Exception | None:
        try:
            await upload(link, items, mission_type)
        except (MissionRejected, LinkError) as exc:
            return exc
        return None

    return list(await asyncio.gather(*(one(link, items) for link, items in uploads)))


async def download(link: VehicleLink, mission_type: int = MISSION, *, timeout_s: float = HANDSHAKE_TIMEOUT_S,
                   item_timeout_s: float = ITEM_TIMEOUT_S, retries: int = RETRIES) -> list[MissionItem]:
    """Download the vehicle's mission: MISSION_REQUEST_LIST, MISSION_COUNT, one MISSION_REQUEST_INT per item
    (MISSION_ITEM_INT or the old MISSION_ITEM accepted in reply), then our MISSION_ACK.

    Raises:
        MissionRejected: the vehicle answered with a MISSION_ACK error.
        LinkTimeout: no answer after the retries.
    """
    tgt, comp = link.target_system or 0, link.target_component

    def reply(msg: Message) -> bool:
        return (msg.get_type() in ("MISSION_COUNT", "MISSION_ITEM_INT", "MISSION_ITEM", "MISSION_ACK")
                and _for_us(link, msg, mission_type))

    async with link.mission_lock:
        with link.subscribe(reply) as replies:
            ask: Message = link.mav.mission_request_list_encode(tgt, comp, mission_type)
            link.send(ask)
            while True:
                msg = await _next_or_resend(link, replies, ask, timeout_s, retries, "download")
                if msg.get_type() == "MISSION_ACK":
                    if msg.type != mavlink2.MAV_MISSION_ACCEPTED:
                        raise _rejected("download", msg.type)
                    continue
                if msg.get_type() == "MISSION_COUNT":
                    break
            count = msg.count
            items: list[MissionItem] = []
            for seq in range(count):
                ask = link.mav.mission_request_int_encode(tgt, comp, seq, mission_type)
                link.send(ask)
                while True:
                    msg = await _next_or_resend(link, replies, ask, item_timeout_s, retries, "download")
                    kind = msg.get_type()
                    if kind == "MISSION_ACK" and msg.type != mavlink2.MAV_MISSION_ACCEPTED:
                        raise _rejected("download", msg.type)
                    if kind in ("MISSION_ITEM_INT", "MISSION_ITEM") and msg.seq == seq:
                        items.append(MissionItem.from_message(msg))
                        break
                    # a repeated COUNT, an earlier item answered twice, a stray ACK: keep waiting
            link.send(link.mav.mission_ack_encode(tgt, comp, mavlink2.MAV_MISSION_ACCEPTED, mission_type))
            return items


async def clear(link: VehicleLink, mission_type: int = MISSION, *, timeout_s: float = HANDSHAKE_TIMEOUT_S,
                retries: int = RETRIES) -> None:
    """MISSION_CLEAR_ALL, confirmed by MISSION_ACK.

    Raises:
        MissionRejected: the ACK carries an error.
        LinkTimeout: no ACK after the retries.
    """
    async with link.mission_lock:
        def is_ack(msg: Message) -> bool:
            return bool(msg.get_type() == "MISSION_ACK" and _for_us(link, msg, mission_type))

        with link.subscribe(is_ack) as acks:
            ask = link.mav.mission_clear_all_encode(link.target_system or 0, link.target_component,
                                                    mission_type)
            link.send(ask)
            ack = await _next_or_resend(link, acks, ask, timeout_s, retries, "clear")
            if ack.type != mavlink2.MAV_MISSION_ACCEPTED:
                raise _rejected("clear", ack.type)


async def set_current(link: VehicleLink, seq: int, *, timeout_s: float = HANDSHAKE_TIMEOUT_S,
                      retries: int = RETRIES) -> bool:
    """Make item ``seq`` the current one.

    Tries MAV_CMD_DO_SET_MISSION_CURRENT first (it has an explicit COMMAND_ACK); a vehicle that does not
    support it gets the older MISSION_SET_CURRENT, confirmed by a MISSION_CURRENT with that seq.

    Returns:
        True once a MISSION_CURRENT with ``seq`` was seen; False when only the COMMAND_ACK confirmed it
        (vehicles that stream no MISSION_CURRENT).

    Raises:
        MissionRejected: the vehicle refused (the command's result, or a MISSION_ACK error).
        LinkTimeout: no confirmation at all.
    """
    def current(msg: Message) -> bool:
        return bool(msg.get_type() == "MISSION_CURRENT" and msg.seq == seq)

    with link.subscribe(current) as confirmations:
        try:
            await command_long(link, mavlink2.MAV_CMD_DO_SET_MISSION_CURRENT, (seq,), retries=1,
                               timeout_s=timeout_s / 2)
        except CommandFailed as exc:
            if exc.result != mavlink2.MAV_RESULT_UNSUPPORTED:
                raise MissionRejected("set_current", exc.result, exc.result_name, exc.statustext) from exc
        except LinkTimeout:
            pass
        else:
            try:
                await confirmations.next(timeout_s)
                return True
            except LinkTimeout:
                return False

    def answer(msg: Message) -> bool:
        return current(msg) or (msg.get_type() == "MISSION_ACK" and _for_us(link, msg, MISSION))

    async with link.mission_lock:
        with link.subscribe(answer) as replies:
            ask = link.mav.mission_set_current_encode(link.target_system or 0, link.target_component, seq)
            link.send(ask)
            while True:
                msg = await _next_or_resend(link, replies, ask, timeout_s, retries, "set current")
                if msg.get_type() == "MISSION_CURRENT":
                    return True
                if msg.type != mavlink2.MAV_MISSION_ACCEPTED:
                    raise _rejected("set_current", msg.type)


# --- routes as missions ---------------------------------------------------------------------------------


def home_of(route: Route, frame: Frame) -> tuple[float, float, float]:
    """Home as the emulator defines it: the ground below the start cell (lat, lon, alt AMSL)."""
    lat_deg, lon_deg, _ = frame.cell_to_geo(route.start.cell)
    return lat_deg, lon_deg, frame.origin_alt_m


def route_to_items(route: Route, frame: Frame, home: tuple[float, float, float] | None = None,
                   step_s: float = 1.0) -> list[MissionItem]:
    """The mission for one route, in the layout the emulator flies (and ArduCopter accepts).

    Item 0 home (frame GLOBAL, alt AMSL; ArduPilot overwrites it); item 1 NAV_TAKEOFF to the start cell's
    altitude above home; items 2..N+1 one NAV_WAYPOINT per route step 1..N at that step's cell centre
    (frame GLOBAL_RELATIVE_ALT_INT, alt above home), a wait being a waypoint at the same cell with
    param1 (hold) = ``step_s``; last NAV_LAND at the goal cell's lat/lon.

    Args:
        route: the planned route (its first entry is the start cell).
        frame: cells to lat/lon/alt.
        home: (lat_deg, lon_deg, alt_m AMSL); default: the ground below the start cell.
        step_s: mission time per step (the hold of a wait).
    """
    home = home or home_of(route, frame)
    home_alt_m = home[2]
    rel = mavlink2.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT

    def e7(deg: float) -> int:
        return int(round(deg * 1e7))

    items = [MissionItem(0, mavlink2.MAV_FRAME_GLOBAL, mavlink2.MAV_CMD_NAV_WAYPOINT,
                         x=e7(home[0]), y=e7(home[1]), z=home_alt_m)]
    lat, lon, alt = frame.cell_to_geo(route.start.cell)
    items.append(MissionItem(1, rel, mavlink2.MAV_CMD_NAV_TAKEOFF, x=e7(lat), y=e7(lon), z=alt - home_alt_m))
    for step in route.steps[1:]:
        lat, lon, alt = frame.cell_to_geo(step.cell)
        hold_s = step_s if step.action == WAIT else 0.0
        items.append(MissionItem(len(items), rel, mavlink2.MAV_CMD_NAV_WAYPOINT, param1=hold_s,
                                 x=e7(lat), y=e7(lon), z=alt - home_alt_m))
    lat, lon, _ = frame.cell_to_geo(route.end.cell)
    items.append(MissionItem(len(items), rel, mavlink2.MAV_CMD_NAV_LAND, x=e7(lat), y=e7(lon), z=0.0))
    return items


def _close(a: float, b: float, tol: float) -> bool:
    if math.isnan(a) or math.isnan(b):
        return math.isnan(a) and math.isnan(b)
    return abs(a - b) <= tol


def mission_differences(uploaded: Sequence[MissionItem], downloaded: Sequence[MissionItem], *,
                        pos_tol_e7: int = 1, alt_tol_m: float = 0.01) -> list[str]:
    """What differs between an upload and its download, tolerating what ArduPilot changes.

    Item 0 (home) is not compared (ArduPilot overwrites it); _INT frames match their plain frame (6 == 3);
    positions may differ by ``pos_tol_e7`` (float MISSION_ITEM rounding), altitudes by ``alt_tol_m`` and
    parameters at float32 precision.

    Returns:
        One line per difference; empty when equivalent.
    """
    if len(uploaded) != len(downloaded):
        return [f"count: uploaded {len(uploaded)} items, downloaded {len(downloaded)}"]
    problems: list[str] = []
    for up, down in list(zip(uploaded, downloaded, strict=True))[1:]:
        where = f"item {up.seq}"
        if down.seq != up.seq:
            problems.append(f"{where}: seq {down.seq}")
        if down.command != up.command:
            problems.append(f"{where}: command {down.command} != {up.command}")
        if _FRAME_ALIASES.get(down.frame, down.frame) != _FRAME_ALIASES.get(up.frame, up.frame):
            problems.append(f"{where}: frame {down.frame} != {up.frame}")
        if abs(down.x - up.x) > pos_tol_e7 or abs(down.y - up.y) > pos_tol_e7:
            problems.append(f"{where}: position {down.x},{down.y} != {up.x},{up.y}")
        if not _close(down.z, up.z, alt_tol_m):
            problems.append(f"{where}: alt {down.z} != {up.z}")
        for name in ("param1", "param2", "param3", "param4"):
            a, b = getattr(up, name), getattr(down, name)
            if not _close(a, b, 1e-4 * max(1.0, abs(a))):
                problems.append(f"{where}: {name} {b} != {a}")
    return problems


def items_equivalent(uploaded: Sequence[MissionItem], downloaded: Sequence[MissionItem]) -> bool:
    """True when a download matches an upload up to ArduPilot's frame 6 -> 3 and item-0 rewrite."""
    return not mission_differences(uploaded, downloaded)
