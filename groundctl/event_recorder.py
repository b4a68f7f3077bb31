"""The flight's event stream: EventRecords fanned out to listeners and appended to events.jsonl."""

from __future__ import annotations

import json
import logging
import time
from collections.abc import Callable
from pathlib import Path
from typing import IO

from groundctl.fleet_state import EventRecord

EVENT_KINDS = ("plan", "upload", "replan", "conflict", "deviation", "refuel", "arrival", "parked", "link-lost",
               "link-restored", "launch", "airspace", "goal", "failed", "operator", "finish", "error", "info")
"""Kinds the controller emits (EventRecord.kind); front ends may colour by them."""

log = logging.getLogger(__name__)


def _jsonable(value: object) -> object:
    """Cells and other tuples become lists; anything else unknown becomes its str (never fail a log line)."""
    if isinstance(value, dict):
        return {str(k): _jsonable(v) for k, v in value.items()}
    if isinstance(value, (list, tuple, set, frozenset)):
        return [_jsonable(v) for v in value]
    if isinstance(value, (str, int, float, bool)) or value is None:
        return value
    return str(value)


def record_to_json(record: EventRecord, wall_s: float | None = None) -> str:
    """One events.jsonl line (without the newline)."""
    body: dict[str, object] = {"step": record.step, "kind": record.kind, "drone": record.drone,
                               "message": record.message, "data": _jsonable(record.data)}
    if wall_s is not None:
        body["wall_s"] = round(wall_s, 4)
    return json.dumps(body, separators=(",", ":"))


class EventRecorder:
    """Collects the flight's events, writes each as one JSON line and hands it to every listener.

    A listener that raises is logged and kept: a broken front end must not stop the flight.
    """

    def __init__(self, path: Path | None, clock: Callable[[], float] = time.monotonic) -> None:
        self.path = path
        self._clock = clock
        self._t0 = clock()
        self._file: IO[str] | None = None
        if path is not None:
            path.parent.mkdir(parents=True, exist_ok=True)
            self._file = path.open("w", encoding="utf-8")
        self._closed = False
        self.records: list[EventRecord] = []
        self._listeners: list[Callable[[EventRecord], None]] = []

    def add_listener(self, listener: Callable[[EventRecord], None]) -> None:
        self._listeners.append(listener)

    def emit(self, step: int, kind: str, drone: str | None, message: str, **data: object) -> EventRecord:
        """Record an event now; returns the record."""
        record = EventRecord(step, kind, drone, message, dict(data))
        self.records.append(record)
        if self._file is None and self._closed and self.path is not None:
            # After close (the verdict of a supervised run comes after the controller's last line): append.
            self._file = self.path.open("a", encoding="utf-8")
        if self._file is not None:
            self._file.write(record_to_json(record, self._clock() - self._t0) + "\n")
            self._file.flush()
        for listener in list(self._listeners):
            try:
                listener(record)
            except Exception:  # a front end's bug is logged, not fatal to the flight
                log.exception("event listener failed")
        return record

    def count(self, kind: str) -> int:
        return sum(1 for r in self.records if r.kind == kind)

    def close(self) -> None:
        self._closed = True
        if self._file is not None:
            self._file.close()
            self._file = None


def read_events(path: Path) -> list[dict[str, object]]:
    """Read an events.jsonl file back (tests, tools)."""
    with path.open(encoding="utf-8") as handle:
        return [json.loads(line) for line in handle if line.strip()]
