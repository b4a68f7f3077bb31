"""The vehicle side of the MAVLink mission protocol, as a state machine with injected (wall-clock) time.

Upload (MISSION_COUNT, MISSION_REQUEST_INT per item, MISSION_ITEM_INT, MISSION_ACK) re-requests an item
after ``first_timeout_s`` (the first) or ``item_timeout_s`` (the others), gives up after ``retries``, and
keeps the old list until the new one is complete. Download, clear and set-current are stateless.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

from sitl_sim.items import SUPPORTED_FRAMES, StoredItem
from sitl_sim.mav import NAV_COMMANDS, mavlink

MISSION_TYPES = (
    mavlink.MAV_MISSION_TYPE_MISSION,
    mavlink.MAV_MISSION_TYPE_FENCE,
    mavlink.MAV_MISSION_TYPE_RALLY,
)
MAX_ITEMS = 1000
"""More than any route of the default horizon needs; a larger count is refused with MAV_MISSION_NO_SPACE."""


@dataclass
class _Upload:
    mission_type: int
    count: int
    partner: tuple[int, int]
    expected: int = 0
    items: list[StoredItem] = field(default_factory=list)
    requested_at: float = 0.0
    retries: int = 0


COORDINATE_CODES = (("x", mavlink.MAV_MISSION_INVALID_PARAM5_X), ("y", mavlink.MAV_MISSION_INVALID_PARAM6_Y),
                    ("z", mavlink.MAV_MISSION_INVALID_PARAM7))
MAX_COORDINATE = 1e10
"""An item coordinate beyond this (or not finite) is refused: degrees x 1e7 reach 1.8e9, metres far less."""


def _sane(value: object) -> bool:
    number = float(value)  # type: ignore[arg-type]
    return math.isfinite(number) and abs(number) <= MAX_COORDINATE


@dataclass
class MissionServer:
    """Holds the mission, fence and rally lists of one vehicle and answers the mission protocol.

    ``handle`` and ``poll`` return the messages to send (pymavlink message objects, not yet packed).
    """

    home: Callable[[], StoredItem]
    """Item 0 of the mission list (ArduPilot keeps home there and overwrites whatever is uploaded)."""
    on_commit: Callable[[int, list[StoredItem]], None]
    """Called with (mission_type, items) when an upload completes or a list is cleared."""
    on_set_current: Callable[[int], None]
    first_timeout_s: float = 1.5
    item_timeout_s: float = 0.25
    retries: int = 5
    lists: dict[int, list[StoredItem]] = field(default_factory=dict)
    upload: _Upload | None = None
    last_completed: tuple[int, int, tuple[int, int]] | None = None
    """(mission_type, count, partner) of the last finished upload, to re-ACK a repeated last item."""
    current: Callable[[], int] = lambda: 0

    def __post_init__(self) -> None:
        self.lists.setdefault(mavlink.MAV_MISSION_TYPE_MISSION, [self.home()])
        self.lists.setdefault(mavlink.MAV_MISSION_TYPE_FENCE, [])
        self.lists.setdefault(mavlink.MAV_MISSION_TYPE_RALLY, [])

    def items(self, mission_type: int = 0) -> list[StoredItem]:
        return self.lists.get(mission_type, [])

    # --- input -----------------------------------------------------------------------------------------

    def handle(self, msg: Any, now: float) -> list[Any]:
        """React to one mission-protocol message from ``(msg.get_srcSystem(), msg.get_srcComponent())``."""
        kind = msg.get_type()
        partner = (msg.get_srcSystem(), msg.get_srcComponent())
        mission_type = int(getattr(msg, "mission_type", 0))
        if kind == "MISSION_COUNT":
            return self._count(int(msg.count), mission_type, partner, now)
        if kind in ("MISSION_ITEM_INT", "MISSION_ITEM"):
            return self._item(msg, mission_type, partner, now)
        if kind == "MISSION_REQUEST_LIST":
            if mission_type not in MISSION_TYPES:
                return [self._ack(partner, mavlink.MAV_MISSION_UNSUPPORTED, mission_type)]
            return [
                mavlink.MAVLink_mission_count_message(
                    partner[0], partner[1], len(self.items(mission_type)), mission_type
                )
            ]
        if kind in ("MISSION_REQUEST_INT", "MISSION_REQUEST"):
            return self._send_item(int(msg.seq), mission_type, partner, legacy=kind == "MISSION_REQUEST")
        if kind == "MISSION_CLEAR_ALL":
            return self._clear(mission_type, partner)
        if kind == "MISSION_SET_CURRENT":
            return self.set_current(int(msg.seq))
        return []  # MISSION_ACK from the ground station after a download: nothing to do

    def set_current(self, seq: int) -> list[Any]:
        """MISSION_SET_CURRENT / MAV_CMD_DO_SET_MISSION_CURRENT; returns [] (the caller reports)."""
        if 0 <= seq < len(self.items(0)):
            self.on_set_current(seq)
        return []

    def poll(self, now: float) -> list[Any]:
        """Re-request an overdue item, or give the upload up after the retries."""
        up = self.upload
        if up is None:
            return []
        timeout = self.first_timeout_s if up.expected == 0 else self.item_timeout_s
        if now - up.requested_at < timeout:
            return []
        if up.retries >= self.retries:
            self.upload = None
            return [self._ack(up.partner, mavlink.MAV_MISSION_OPERATION_CANCELLED, up.mission_type)]
        up.retries += 1
        return [self._request(up, now)]

    # --- upload ----------------------------------------------------------------------------------------

    def _count(self, count: int, mission_type: int, partner: tuple[int, int], now: float) -> list[Any]:
        if mission_type not in MISSION_TYPES:
            return [self._ack(partner, mavlink.MAV_MISSION_UNSUPPORTED, mission_type)]
        if count > MAX_ITEMS:
            return [self._ack(partner, mavlink.MAV_MISSION_NO_SPACE, mission_type)]
        up = self.upload
        if up is not None and up.mission_type == mission_type and up.count == count and up.partner == partner:
            return [self._request(up, now)]  # a repeated COUNT: our first request was probably lost
        if count == 0:
            self.upload = None
            self._commit(mission_type, [])
            return [self._ack(partner, mavlink.MAV_MISSION_ACCEPTED, mission_type)]
        self.upload = _Upload(mission_type, count, partner)
        return [self._request(self.upload, now)]

    def _item(self, msg: Any, mission_type: int, partner: tuple[int, int], now: float) -> list[Any]:
        up = self.upload
        seq = int(msg.seq)
        if up is None or up.mission_type != mission_type or up.partner != partner:
            done = self.last_completed
            if done is not None and done == (mission_type, seq + 1, partner):
                return [self._ack(partner, mavlink.MAV_MISSION_ACCEPTED, mission_type)]  # our ACK was lost
            return []
        if seq != up.expected:
            return [self._request(up, now)]  # out of sequence (a duplicate or a skip): ask again
        bad = next((code for name, code in COORDINATE_CODES if not _sane(getattr(msg, name))), None)
        if bad is not None:
            self.upload = None  # as ArduPilot: the upload ends with the error, the client starts again
            return [self._ack(partner, bad, mission_type)]
        item = StoredItem.from_message(msg)
        if (
            item.command in NAV_COMMANDS
            and item.frame not in SUPPORTED_FRAMES
            and not (mission_type == 0 and seq == 0)
        ):
            self.upload = None
            return [self._ack(partner, mavlink.MAV_MISSION_UNSUPPORTED_FRAME, mission_type)]
        up.items.append(item)
        up.expected += 1
        up.retries = 0
        if up.expected < up.count:
            return [self._request(up, now)]
        self.upload = None
        self.last_completed = (mission_type, up.count, partner)
        self._commit(mission_type, up.items)
        return [self._ack(partner, mavlink.MAV_MISSION_ACCEPTED, mission_type)]

    def _commit(self, mission_type: int, items: list[StoredItem]) -> None:
        if mission_type == mavlink.MAV_MISSION_TYPE_MISSION:
            items = [self.home(), *(i.with_seq(k + 1) for k, i in enumerate(items[1:]))]
        self.lists[mission_type] = list(items)
        self.on_commit(mission_type, self.lists[mission_type])

    def _clear(self, mission_type: int, partner: tuple[int, int]) -> list[Any]:
        types = MISSION_TYPES if mission_type == mavlink.MAV_MISSION_TYPE_ALL else (mission_type,)
        for t in types:
            if t in MISSION_TYPES:
                self._commit(t, [])
        self.upload = None
        return [self._ack(partner, mavlink.MAV_MISSION_ACCEPTED, mission_type)]

    def _request(self, up: _Upload, now: float) -> Any:
        up.requested_at = now
        return mavlink.MAVLink_mission_request_int_message(
            up.partner[0], up.partner[1], up.expected, up.mission_type
        )

    # --- download --------------------------------------------------------------------------------------

    def _send_item(self, seq: int, mission_type: int, partner: tuple[int, int], *, legacy: bool) -> list[Any]:
        items = self.items(mission_type)
        if not 0 <= seq < len(items):
            return [self._ack(partner, mavlink.MAV_MISSION_INVALID_SEQUENCE, mission_type)]
        item = items[0] if (mission_type == 0 and seq == 0) else items[seq]
        if mission_type == 0 and seq == 0:
            item = self.home()
        current = 1 if (mission_type == 0 and seq == self.current()) else 0
        if legacy:
            return [
                mavlink.MAVLink_mission_item_message(
                    partner[0],
                    partner[1],
                    seq,
                    item.frame,
                    item.command,
                    current,
                    item.autocontinue,
                    item.param1,
                    item.param2,
                    item.param3,
                    item.param4,
                    item.x / 1e7,
                    item.y / 1e7,
                    item.z,
                    mission_type,
                )
            ]
        return [
            mavlink.MAVLink_mission_item_int_message(
                partner[0],
                partner[1],
                seq,
                item.frame,
                item.command,
                current,
                item.autocontinue,
                item.param1,
                item.param2,
                item.param3,
                item.param4,
                item.x,
                item.y,
                item.z,
                mission_type,
            )
        ]

    @staticmethod
    def _ack(partner: tuple[int, int], result: int, mission_type: int) -> Any:
        return mavlink.MAVLink_mission_ack_message(partner[0], partner[1], result, mission_type)
