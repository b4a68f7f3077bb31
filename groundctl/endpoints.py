"""Connection strings (``udpin:``, ``udpout:``, ``tcp:``, serial) parsed and checked before anything opens."""

from __future__ import annotations

import re
from dataclasses import dataclass

from groundctl.errors import EndpointError

KINDS = ("udpin", "udpout", "tcp", "serial")
"""udpin listens and replies to whoever spoke last; udpout sends first (heartbeats) to HOST:PORT;
tcp connects to HOST:PORT (SITL's 5760); serial opens a device at a baud rate."""

DEFAULT_BAUD = 57600
"""SiK telemetry radios' default; USB links ignore it."""

_HOST_RE = re.compile(r"^[A-Za-z0-9_.\-]+$")


@dataclass(frozen=True)
class Endpoint:
    """A checked connection string.

    ``host``/``port`` are set for network kinds, ``device``/``baud`` for serial.
    """

    kind: str
    host: str = ""
    port: int = 0
    device: str = ""
    baud: int = DEFAULT_BAUD
    text: str = ""
    """The string as given (for messages and the UI)."""

    def __str__(self) -> str:
        if self.kind == "serial":
            return f"{self.device},{self.baud}"
        return f"{self.kind}:{self.host}:{self.port}"


def _host_port(text: str, rest: str) -> tuple[str, int]:
    host, sep, port_text = rest.rpartition(":")
    if not sep or not host:
        raise EndpointError(text, "expected HOST:PORT after the scheme")
    if not _HOST_RE.match(host):
        raise EndpointError(text, f"bad host {host!r}")
    if not port_text.isdigit() or not 0 < int(port_text) < 65536:
        raise EndpointError(text, f"bad port {port_text!r} (1..65535)")
    return host, int(port_text)


def _baud(text: str, baud_text: str) -> int:
    if not baud_text.isdigit() or int(baud_text) <= 0:
        raise EndpointError(text, f"bad baud rate {baud_text!r}")
    return int(baud_text)


def parse_endpoint(text: str) -> Endpoint:
    """Parse a pymavlink/MAVSDK-style connection string.

    Accepted: ``udpin:HOST:PORT`` (``udp:`` is the same, as in pymavlink), ``udpout:HOST:PORT``,
    ``tcp:HOST:PORT``, ``serial:DEVICE[:BAUD]``, and a bare device path ``/dev/ttyUSB0[,BAUD]`` or ``COM3``.

    Args:
        text: the connection string.

    Returns:
        The checked endpoint.

    Raises:
        EndpointError: the string is malformed (the message is one line).
    """
    s = text.strip()
    if not s:
        raise EndpointError(text, "empty connection string")
    scheme, sep, rest = s.partition(":")
    scheme = scheme.lower()
    if sep and scheme in ("udpin", "udp", "udpout", "tcp"):
        host, port = _host_port(text, rest)
        kind = "udpin" if scheme == "udp" else scheme
        return Endpoint(kind=kind, host=host, port=port, text=text)
    if sep and scheme == "serial":
        device, sep2, baud_text = rest.rpartition(":") if ":" in rest else (rest, "", "")
        if not device:
            raise EndpointError(text, "expected serial:DEVICE[:BAUD]")
        return Endpoint(kind="serial", device=device, baud=_baud(text, baud_text) if sep2 else DEFAULT_BAUD,
                        text=text)
    if s.startswith("/dev/") or re.match(r"^COM\d+", s, re.IGNORECASE):
        device, sep2, baud_text = s.partition(",")
        return Endpoint(kind="serial", device=device, baud=_baud(text, baud_text) if sep2 else DEFAULT_BAUD,
                        text=text)
    if sep and scheme in ("tcpin", "udpbcast", "mcast", "ws", "wss"):
        raise EndpointError(text, f"scheme {scheme!r} is not supported (use udpin, udpout, tcp or serial)")
    raise EndpointError(text, "unknown connection string (use udpin:HOST:PORT, udpout:HOST:PORT, "
                              "tcp:HOST:PORT or a serial device)")
