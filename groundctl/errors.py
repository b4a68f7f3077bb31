"""Ground-station errors.

GroundctlError
  EndpointError       a connection string is malformed (one line; the CLI exits 2)
  LinkError           something went wrong on one vehicle link
    LinkTimeout       the vehicle did not answer in time (after the retries)
      NotReady        the vehicle did not become ready to arm in time (carries the reasons)
    LinkClosed        we closed the link (trio's Closed)
    LinkLost          the vehicle went silent or the transport broke (trio's Broken)
  MissionRejected     the vehicle answered a mission operation with a MISSION_ACK error
  CommandFailed       the vehicle answered a command with a COMMAND_ACK error
  ParamRejected       a PARAM_SET was not applied as asked
  EmulatorError       the bundled emulator could not be started or stopped
"""

from __future__ import annotations


class GroundctlError(Exception):
    """Base class of every error the ground station raises."""


class EndpointError(GroundctlError, ValueError):
    """A connection string cannot be used: ``endpoint`` is the string, the message says why in one line."""

    def __init__(self, endpoint: str, message: str) -> None:
        self.endpoint = endpoint
        self.message = message
        super().__init__(f"endpoint {endpoint!r}: {message}")


class LinkError(GroundctlError):
    """A failure on one vehicle link."""


class LinkTimeout(LinkError, TimeoutError):
    """The vehicle did not answer within the timeout (after all retries)."""


class NotReady(LinkTimeout):
    """The vehicle did not become ready to arm in time; ``reasons`` lists what was still missing."""

    def __init__(self, name: str, timeout_s: float, reasons: list[str]) -> None:
        self.reasons = reasons
        super().__init__(f"{name}: not ready to arm after {timeout_s:.0f} s: {'; '.join(reasons)}")


class LinkClosed(LinkError):
    """The link was closed by us; nothing more can be sent or received on it."""


class LinkLost(LinkError):
    """The vehicle went silent (no message for the lost timeout) or the transport broke."""


class MissionRejected(GroundctlError):
    """A mission operation was refused by the vehicle.

    Attributes:
        operation: ``upload``, ``download``, ``clear`` or ``set_current``.
        result: the MAV_MISSION_RESULT code (e.g. 1 = MAV_MISSION_ERROR, 13 = MAV_MISSION_INVALID_SEQUENCE).
        name: the code's enum name (``MAV_MISSION_NO_SPACE``).
    """

    def __init__(self, operation: str, result: int, name: str, detail: str = "") -> None:
        self.operation = operation
        self.result = result
        self.name = name
        self.detail = detail
        text = f"mission {operation} rejected: {name} ({result})"
        super().__init__(f"{text}: {detail}" if detail else text)


class CommandFailed(GroundctlError):
    """A COMMAND_LONG was answered with a result other than ACCEPTED.

    Attributes:
        command: the MAV_CMD id.
        command_name: its enum name (``MAV_CMD_COMPONENT_ARM_DISARM``).
        result: the MAV_RESULT code (1 TEMPORARILY_REJECTED, 2 DENIED, 3 UNSUPPORTED, 4 FAILED, ...).
        result_name: its enum name.
        statustext: the vehicle's last STATUSTEXT around the refusal, if any (ArduPilot explains there).
    """

    def __init__(self, command: int, command_name: str, result: int, result_name: str,
                 statustext: str = "") -> None:
        self.command = command
        self.command_name = command_name
        self.result = result
        self.result_name = result_name
        self.statustext = statustext
        text = f"{command_name} failed: {result_name} ({result})"
        super().__init__(f"{text}: {statustext}" if statustext else text)


class EmulatorError(GroundctlError):
    """The bundled emulator did not start, did not answer, or exited badly (message is one line)."""


class ParamRejected(GroundctlError):
    """A PARAM_SET was answered with a different value (unknown parameter, read-only or clamped)."""

    def __init__(self, name: str, wanted: float, got: float | None) -> None:
        self.name = name
        self.wanted = wanted
        self.got = got
        super().__init__(f"parameter {name}: set {wanted}, vehicle reports {got}")
