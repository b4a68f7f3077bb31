"""The ``QGC WPL 110`` waypoint file that Mission Planner and MAVProxy (``wp load``) read and write."""

from __future__ import annotations

from groundctl.exchange.route_mission import RouteMission
from groundctl.mission_client import MissionItem

HEADER = "QGC WPL 110"


def _frame_plain(frame: int) -> int:
    return {5: 0, 6: 3, 11: 10}.get(frame, frame)


def wpl_text(mission: RouteMission) -> str:
    """One line per item: seq, current, frame, command, param1-4, lat, lon, alt, autocontinue (tabs).

    Item 0 is home (current 1, frame GLOBAL, altitude AMSL), as Mission Planner writes it.
    """
    lines = [HEADER]
    for item in mission.items:
        current = 1 if item.seq == 0 else 0
        lines.append("\t".join([
            str(item.seq), str(current), str(_frame_plain(item.frame)), str(item.command),
            f"{item.param1:.8f}", f"{item.param2:.8f}", f"{item.param3:.8f}", f"{item.param4:.8f}",
            f"{item.x / 1e7:.8f}", f"{item.y / 1e7:.8f}", f"{item.z:.6f}", str(item.autocontinue)]))
    return "\n".join(lines) + "\n"


def parse_wpl(text: str, *, source: str = "<wpl>") -> list[MissionItem]:
    """Read a ``QGC WPL 110`` file back into mission items.

    Raises:
        ValueError: not a WPL 110 file, or a malformed line (``source:line: ...``).
    """
    lines = text.splitlines()
    if not lines or lines[0].strip() != HEADER:
        raise ValueError(f"{source}:1: expected the header {HEADER!r}")
    items = []
    for number, line in enumerate(lines[1:], start=2):
        if not line.strip():
            continue
        fields = line.split("\t") if "\t" in line else line.split()
        if len(fields) != 12:
            raise ValueError(f"{source}:{number}: expected 12 fields, found {len(fields)}")
        try:
            seq, current, frame, command = (int(f) for f in fields[:4])
            p1, p2, p3, p4, lat, lon, alt = (float(f) for f in fields[4:11])
            auto = int(fields[11])
        except ValueError:
            raise ValueError(f"{source}:{number}: a field is not a number") from None
        items.append(MissionItem(seq, frame, command, p1, p2, p3, p4, x=int(round(lat * 1e7)),
                                 y=int(round(lon * 1e7)), z=alt, current=current, autocontinue=auto))
    return items
