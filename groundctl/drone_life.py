"""A drone's life in flight as one explicit state machine: its phases and the transitions allowed between them.

Every change of a drone's phase goes through `DroneLife.to`, which checks it against `TRANSITIONS`; a
transition that is not in the table raises `IllegalTransition` at once instead of leaving the drone in a
state nobody planned for. Pure: no I/O, no clock.
"""

from __future__ import annotations

from enum import Enum


class Phase(Enum):
    """Where a drone is in its flight. The value is the word the front ends and the event log show."""

    CONNECTING = "connecting"
    READY = "ready"
    """Up and ready to arm; not planned yet."""
    UPLOADING = "uploading"
    """Its first route is being uploaded."""
    TAKEOFF = "takeoff"
    """Being armed and switched to AUTO."""
    FLYING = "flying"
    """In AUTO, flying the route on board."""
    HOLDING = "holding"
    """Held in LOITER by a safety rule until a route from the hold is on board."""
    LANDING = "landing"
    """Told to land where it is (a safety rule or the operator)."""
    ARRIVED = "arrived"
    """Landed at its goal."""
    PARKED = "parked"
    """Landed on the pad its parked route ends at."""
    LANDED = "landed"
    """Landed somewhere else."""
    FAILED = "failed"
    """Bring-up, planning, the first upload or the launch failed, or it crashed."""
    NOT_LAUNCHED = "not launched"
    """The fleet plan failed: it stays on the ground."""
    LOST = "lost"
    """Its link stayed silent past its planned landing: its end is not known."""


ENDED = frozenset({Phase.ARRIVED, Phase.PARKED, Phase.LANDED, Phase.FAILED, Phase.NOT_LAUNCHED, Phase.LOST})
"""Final phases: nothing leaves them."""

AIRBORNE = frozenset({Phase.TAKEOFF, Phase.FLYING, Phase.HOLDING, Phase.LANDING})
"""Phases in which the drone may be in the air (and so may land, be lost or crash)."""

_TOUCHDOWN = frozenset({Phase.ARRIVED, Phase.PARKED, Phase.LANDED})
_ON_THE_WAY = frozenset({Phase.FAILED, Phase.LOST}) | _TOUCHDOWN

TRANSITIONS: dict[Phase, frozenset[Phase]] = {
    Phase.CONNECTING: frozenset({Phase.READY, Phase.FAILED, Phase.NOT_LAUNCHED}),
    Phase.READY: frozenset({Phase.UPLOADING, Phase.FAILED, Phase.NOT_LAUNCHED}),
    Phase.UPLOADING: frozenset({Phase.TAKEOFF, Phase.FAILED}),
    Phase.TAKEOFF: frozenset({Phase.FLYING, Phase.LANDING}) | _ON_THE_WAY,
    Phase.FLYING: frozenset({Phase.HOLDING, Phase.LANDING}) | _ON_THE_WAY,
    Phase.HOLDING: frozenset({Phase.HOLDING, Phase.FLYING, Phase.LANDING}) | _ON_THE_WAY,
    Phase.LANDING: frozenset({Phase.LANDING}) | _ON_THE_WAY,
    **{phase: frozenset() for phase in ENDED},
}
"""For each phase, the phases it may go to (drawn in docs/architecture.md)."""

_SHOWN = {Phase.ARRIVED: "landed"}
"""The word the fleet table shows where it differs from the phase (an arrival is a landing there)."""


class IllegalTransition(RuntimeError):
    """A phase change that the table does not allow: a bug in the controller, reported at once."""


class DroneLife:
    """The current phase of one drone, changed only through `to`."""

    __slots__ = ("phase",)

    def __init__(self, phase: Phase = Phase.CONNECTING) -> None:
        self.phase = phase

    def to(self, new: Phase) -> None:
        """Go to ``new``; raises IllegalTransition when the table does not allow it."""
        if new not in TRANSITIONS[self.phase]:
            raise IllegalTransition(f"{self.phase.value} -> {new.value}")
        self.phase = new

    @property
    def ended(self) -> bool:
        return self.phase in ENDED

    @property
    def airborne(self) -> bool:
        return self.phase in AIRBORNE

    @property
    def shown(self) -> str:
        """The phase as the fleet table and the event log show it."""
        return _SHOWN.get(self.phase, self.phase.value)

    @property
    def outcome(self) -> str:
        """The report's status: arrived, parked, landed, failed, lost, or flying while it has not ended."""
        if self.phase is Phase.NOT_LAUNCHED:
            return "failed"
        return self.phase.value if self.ended else "flying"

    def __repr__(self) -> str:
        return f"DroneLife({self.phase.value})"
