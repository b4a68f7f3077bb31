"""Mission items as stored on the vehicle (the MISSION_ITEM_INT fields) and their conversion to cells."""

from __future__ import annotations

from dataclasses import dataclass, replace
from typing import Any

from planner.world.grid import Frame
from planner.world.types import Cell
from sitl_sim.mav import mavlink

RELATIVE_FRAMES = frozenset(
    {mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT, mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT}
)
ABSOLUTE_FRAMES = frozenset({mavlink.MAV_FRAME_GLOBAL, mavlink.MAV_FRAME_GLOBAL_INT})
SUPPORTED_FRAMES = RELATIVE_FRAMES | ABSOLUTE_FRAMES | {mavlink.MAV_FRAME_MISSION}

# ArduPilot stores frames without the _INT distinction and reads them back as the float variants.
READ_BACK_FRAME = {
    mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT: mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT,
    mavlink.MAV_FRAME_GLOBAL_INT: mavlink.MAV_FRAME_GLOBAL,
}


@dataclass(frozen=True, slots=True)
class StoredItem:
    """One stored item: the MISSION_ITEM_INT fields (x, y are degrees * 1e7, z is metres)."""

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
    autocontinue: int = 1
    mission_type: int = 0

    @classmethod
    def from_message(cls, msg: Any) -> StoredItem:
        """From a MISSION_ITEM_INT or (legacy, float degrees) MISSION_ITEM message."""
        x, y = msg.x, msg.y
        if msg.get_type() == "MISSION_ITEM":
            x, y = round(float(x) * 1e7), round(float(y) * 1e7)
        frame = int(msg.frame)
        return cls(
            int(msg.seq),
            READ_BACK_FRAME.get(frame, frame),
            int(msg.command),
            float(msg.param1),
            float(msg.param2),
            float(msg.param3),
            float(msg.param4),
            int(x),
            int(y),
            float(msg.z),
            int(msg.autocontinue),
            int(getattr(msg, "mission_type", 0)),
        )

    def with_seq(self, seq: int) -> StoredItem:
        return replace(self, seq=seq)


def home_item(frame: Frame, home_cell: Cell) -> StoredItem:
    """Item 0: home, frame GLOBAL with altitude AMSL (what ArduPilot returns)."""
    lat, lon, _alt = frame.cell_to_geo(home_cell)
    return StoredItem(
        0,
        mavlink.MAV_FRAME_GLOBAL,
        mavlink.MAV_CMD_NAV_WAYPOINT,
        x=round(lat * 1e7),
        y=round(lon * 1e7),
        z=frame.origin_alt_m,
    )


def item_cell(item: StoredItem, frame: Frame, home_alt_m: float, here: Cell) -> Cell:
    """The cell an item's position falls in (a waypoint snaps to the cell containing it).

    Latitude and longitude 0, 0 mean "here" (as in ArduPilot); altitude is above home for the relative
    frames and AMSL for the absolute ones.
    """
    if item.x == 0 and item.y == 0:
        return here
    alt_m = (
        item.z + home_alt_m
        if item.frame in RELATIVE_FRAMES or item.frame == mavlink.MAV_FRAME_MISSION
        else item.z
    )
    return frame.geo_to_cell(item.x / 1e7, item.y / 1e7, alt_m)
