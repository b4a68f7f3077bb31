"""What the flight core asks the shell to do: the actions its event handlers return (values, no I/O).

groundctl.flight_core.FlightCore takes events and returns a list of these; groundctl.controller.FleetController
carries each out (a MAVLink command, an upload, a timer) and reports its outcome back to the core as an event
(``hold_confirmed``, ``upload_confirmed``, ...). An `EventRecord` in the list is a line for the event log.
"""

from __future__ import annotations

from dataclasses import dataclass

from groundctl.fleet_state import EventRecord
from groundctl.safety import ClosureThreat
from planner.world.route import Route


@dataclass(frozen=True)
class Hold:
    """LOITER now; its outcome is ``FlightCore.hold_confirmed`` or ``hold_failed``."""

    drone: str
    threat: ClosureThreat | None
    """The closure it is held for (None: a meeting, a failed replan, a rescue)."""
    awaiting: Route | None
    """An avoiding route still uploading, flown late once it is on board (not superseded)."""


@dataclass(frozen=True)
class Resume:
    """AUTO again, flying the route from its hold; its outcome is ``resume_confirmed`` or ``resume_failed``."""

    drone: str
    upload: int | None
    """The upload this AUTO completes (its serial): that upload counts as on its way until the AUTO is answered."""


@dataclass(frozen=True)
class Land:
    """LAND where it is (a safety rule or the operator); nothing is reported back."""

    drone: str


@dataclass(frozen=True)
class SetModes:
    """The same flight mode for several drones at once (the operator's pause and resume)."""

    drones: tuple[str, ...]
    mode: str
    what: str
    """The command's name in an error line (``pause``, ``resume``)."""


@dataclass(frozen=True)
class UploadRoute:
    """Upload ``route`` and set its current item; its outcome is ``upload_confirmed`` or ``upload_failed``."""

    drone: str
    route: Route
    serial: int
    """Numbers the drone's uploads: an outcome names the upload it is for."""
    replace: bool
    """Cancel the upload in flight first (its route starts from where the vehicle is not); its outcome is not
    reported."""


@dataclass(frozen=True)
class Rearm:
    """Arm and AUTO again: a launch that did not take (the vehicle disarmed on the ground after its AUTO);
    its outcome is ``rearm_done``."""

    drone: str


@dataclass(frozen=True)
class WakeReplanner:
    """Have the replan worker look for work (``after_s`` from now)."""

    after_s: float = 0.0


@dataclass(frozen=True)
class Rescue:
    """Queue the drone for the rescue planner's pad search (groundctl.low_fuel): held, then ``park_request``,
    then ``rescue_result``."""

    drone: str


Action = EventRecord | Hold | Resume | Land | SetModes | UploadRoute | Rearm | WakeReplanner | Rescue
"""Everything the core may ask for."""
