"""Byte transports under a link: UDP (in/out), TCP, serial, in-memory for tests (httpx's MockTransport).

A transport only moves bytes; the link parses MAVLink. Each network transport registers its socket with the
running loop (``loop.add_reader``), so no receive ever blocks the loop and no thread is needed per link.
"""

from __future__ import annotations

import asyncio
import ipaddress
import socket
import time
from abc import ABC, abstractmethod
from collections.abc import Callable

from groundctl.endpoints import Endpoint, parse_endpoint
from groundctl.errors import EndpointError, LinkLost

DataCallback = Callable[[bytes], None]
ErrorCallback = Callable[[Exception], None]

_MAX_DATAGRAMS_PER_WAKEUP = 16
"""Reads per readiness callback, so one chatty link cannot starve the other 99 on the same loop."""


class Transport(ABC):
    """Moves raw bytes for one link.

    ``open`` starts delivering received bytes to ``on_data`` (always from the event loop, never inside
    ``write``) and reports a broken transport to ``on_error``; ``close`` stops both and may be called twice.
    """

    description: str = ""
    loopback: bool = False
    """The peer is on this machine (round trips well under a millisecond): protocol timeouts can be short."""
    reopen_when_silent: bool = False
    """True when silence means the transport itself may be dead and should be reopened (TCP); for UDP the
    link just keeps sending heartbeats, which is how a udpout peer learns our address again."""

    @abstractmethod
    async def open(self, on_data: DataCallback, on_error: ErrorCallback) -> None:
        """Open and start reading. Raises OSError (or LinkLost) when it cannot be opened."""

    @abstractmethod
    def write(self, data: bytes) -> None:
        """Send bytes now or queue them; raises OSError only for a broken transport."""

    @abstractmethod
    def close(self) -> None:
        """Stop reading and release the socket."""


def _is_loopback(host: str) -> bool:
    if host == "localhost":
        return True
    try:
        return ipaddress.ip_address(host).is_loopback
    except ValueError:
        return False


UDPIN_RELOCK_S = 10.0
"""A udpin link locked to a peer that has been silent this long takes the next sender as its peer (a vehicle
or router that restarted on a new port); while the peer talks, nobody else is heard."""


class UdpTransport(Transport):
    """``udpout:`` sends to HOST:PORT from an ephemeral port (bound on loopback when HOST is loopback) and hears
    only HOST:PORT; ``udpin:`` binds HOST:PORT and hears and answers only the first address it heard (again
    another one after UDPIN_RELOCK_S of silence). Datagrams from anyone else are counted and dropped."""

    def __init__(self, endpoint: Endpoint, clock: Callable[[], float] = time.monotonic) -> None:
        self.endpoint = endpoint
        self.description = str(endpoint)
        self.loopback = _is_loopback(endpoint.host)
        self._sock: socket.socket | None = None
        self._peer: tuple[str, int] | None = None
        self._loop: asyncio.AbstractEventLoop | None = None
        self._clock = clock
        self._peer_heard_s = 0.0
        self.foreign_datagrams = 0
        """Datagrams dropped because they came from an address other than the vehicle's."""

    async def open(self, on_data: DataCallback, on_error: ErrorCallback) -> None:
        loop = asyncio.get_running_loop()
        sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        try:
            sock.setblocking(False)
            if self.endpoint.kind == "udpin":
                sock.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
                sock.bind((self.endpoint.host, self.endpoint.port))
                self._peer = None
            else:
                infos = await loop.getaddrinfo(self.endpoint.host, self.endpoint.port, family=socket.AF_INET,
                                               type=socket.SOCK_DGRAM)
                host, port = infos[0][4][:2]
                self._peer = (str(host), int(port))
                if ipaddress.ip_address(self._peer[0]).is_loopback:
                    sock.bind((self._peer[0], 0))  # a vehicle on this machine: nobody outside can reach us
        except OSError:
            sock.close()
            raise
        self._sock, self._loop = sock, loop

        def readable() -> None:
            for _ in range(_MAX_DATAGRAMS_PER_WAKEUP):
                try:
                    data, addr = sock.recvfrom(65535)
                except (BlockingIOError, InterruptedError):
                    return
                except ConnectionRefusedError:
                    # ICMP port unreachable for an earlier udpout datagram: the peer is not (yet) there.
                    # Silence detection reports it; the heartbeats keep probing.
                    continue
                except OSError as exc:
                    on_error(exc)
                    return
                if not self._accept(addr):
                    self.foreign_datagrams += 1
                    continue
                on_data(data)

        loop.add_reader(sock.fileno(), readable)

    def _accept(self, addr: tuple[str, int]) -> bool:
        now = self._clock()
        if self.endpoint.kind == "udpin" and (self._peer is None or now - self._peer_heard_s > UDPIN_RELOCK_S):
            self._peer = (str(addr[0]), int(addr[1]))
        if (str(addr[0]), int(addr[1])) != self._peer:
            return False
        self._peer_heard_s = now
        return True

    def write(self, data: bytes) -> None:
        if self._sock is None or self._peer is None:
            return  # udpin before anyone spoke: nobody to answer yet
        try:
            self._sock.sendto(data, self._peer)
        except (BlockingIOError, ConnectionRefusedError):
            pass  # a full buffer or a peer that is not there: UDP loses datagrams anyway

    def close(self) -> None:
        if self._sock is not None:
            if self._loop is not None and not self._loop.is_closed():
                self._loop.remove_reader(self._sock.fileno())
            self._sock.close()
            self._sock = None


class TcpTransport(Transport):
    """``tcp:HOST:PORT`` (ArduPilot SITL's 5760): non-blocking connect, add_reader, queued writes."""

    reopen_when_silent = True

    def __init__(self, endpoint: Endpoint, connect_timeout_s: float = 2.0) -> None:
        self.endpoint = endpoint
        self.description = str(endpoint)
        self.connect_timeout_s = connect_timeout_s
        self._sock: socket.socket | None = None
        self._loop: asyncio.AbstractEventLoop | None = None
        self._out = bytearray()
        self._on_error: ErrorCallback | None = None

    async def open(self, on_data: DataCallback, on_error: ErrorCallback) -> None:
        loop = asyncio.get_running_loop()
        sock = socket.socket(socket.AF_INET, socket.SOCK_STREAM)
        sock.setblocking(False)
        try:
            async with asyncio.timeout(self.connect_timeout_s):
                await loop.sock_connect(sock, (self.endpoint.host, self.endpoint.port))
            sock.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
        except (OSError, TimeoutError) as exc:
            sock.close()
            raise OSError(f"cannot connect to {self.description}: {exc or 'timeout'}") from exc
        self._sock, self._loop, self._on_error = sock, loop, on_error
        self._out.clear()

        def readable() -> None:
            try:
                data = sock.recv(65536)
            except (BlockingIOError, InterruptedError):
                return
            except OSError as exc:
                self._fail(exc)
                return
            if not data:
                self._fail(LinkLost(f"{self.description}: connection closed by the vehicle"))
                return
            on_data(data)

        loop.add_reader(sock.fileno(), readable)

    def _fail(self, exc: Exception) -> None:
        on_error = self._on_error
        self.close()
        if on_error is not None:
            on_error(exc)

    def _flush(self) -> None:
        if self._sock is None:
            return
        try:
            sent = self._sock.send(self._out)
        except (BlockingIOError, InterruptedError):
            sent = 0
        except OSError as exc:
            self._fail(exc)
            return
        del self._out[:sent]
        if self._loop is not None:
            if self._out:
                self._loop.add_writer(self._sock.fileno(), self._flush)
            else:
                self._loop.remove_writer(self._sock.fileno())

    def write(self, data: bytes) -> None:
        if self._sock is None:
            raise LinkLost(f"{self.description}: not connected")
        if len(self._out) > 1 << 20:
            return  # a stalled peer: drop rather than grow without bound (MAVLink tolerates loss)
        was_idle = not self._out
        self._out += data
        if was_idle:
            self._flush()

    def close(self) -> None:
        if self._sock is not None:
            if self._loop is not None and not self._loop.is_closed():
                self._loop.remove_reader(self._sock.fileno())
                self._loop.remove_writer(self._sock.fileno())
            self._sock.close()
            self._sock = None


class SerialTransport(Transport):
    """A serial device through pymavlink's mavserial (pyserial), read with add_reader on its POSIX fd."""

    def __init__(self, endpoint: Endpoint) -> None:
        self.endpoint = endpoint
        self.description = str(endpoint)
        self._port: object | None = None
        self._fd: int | None = None
        self._loop: asyncio.AbstractEventLoop | None = None

    async def open(self, on_data: DataCallback, on_error: ErrorCallback) -> None:
        import serial  # pyserial; imported here so UDP-only users never need it

        loop = asyncio.get_running_loop()
        port = serial.Serial(self.endpoint.device, self.endpoint.baud, timeout=0, write_timeout=0.5)
        self._port, self._fd, self._loop = port, port.fileno(), loop

        def readable() -> None:
            try:
                data = port.read(4096)
            except (OSError, serial.SerialException) as exc:
                self.close()
                on_error(exc)
                return
            if data:
                on_data(bytes(data))

        loop.add_reader(self._fd, readable)

    def write(self, data: bytes) -> None:
        if self._port is None:
            raise LinkLost(f"{self.description}: not open")
        self._port.write(data)  # type: ignore[attr-defined]

    def close(self) -> None:
        if self._port is not None:
            if self._loop is not None and self._fd is not None and not self._loop.is_closed():
                self._loop.remove_reader(self._fd)
            self._port.close()  # type: ignore[attr-defined]
            self._port = None


class MemoryPeer:
    """The far end of a ``MemoryTransport``: what a fake vehicle uses to talk to the link under test."""

    def __init__(self) -> None:
        self.handler: DataCallback | None = None
        """Called (from the loop) with every chunk the link writes."""
        self.drop: Callable[[bytes, str], bool] = lambda data, direction: False
        """Fault injection: return True to lose a chunk; direction is ``up`` (to vehicle) or ``down``."""
        self.sent: list[bytes] = []
        self._transport: MemoryTransport | None = None

    def send(self, data: bytes) -> None:
        """Deliver bytes to the link, asynchronously as a socket would."""
        self.sent.append(data)
        t = self._transport
        if t is None or not t.is_open or self.drop(data, "down"):
            return
        asyncio.get_running_loop().call_soon(t.deliver, data)

    def break_transport(self, exc: Exception | None = None) -> None:
        """Make the transport fail as a reset TCP connection does."""
        t = self._transport
        if t is not None:
            t.fail(exc or LinkLost("memory transport broken"))


class MemoryTransport(Transport):
    """In-memory transport for unit tests: bytes go to ``peer.handler`` and come back via ``peer.send``."""

    def __init__(self, peer: MemoryPeer | None = None, reopen_when_silent: bool = False) -> None:
        self.peer = peer or MemoryPeer()
        self.peer._transport = self
        self.description = "memory"
        self.reopen_when_silent = reopen_when_silent
        self.is_open = False
        self.opens = 0
        """How many times open() was called (reconnect tests)."""
        self.refuse_open = False
        """When True, open() raises ConnectionRefusedError."""
        self._on_data: DataCallback | None = None
        self._on_error: ErrorCallback | None = None

    async def open(self, on_data: DataCallback, on_error: ErrorCallback) -> None:
        self.opens += 1
        if self.refuse_open:
            raise ConnectionRefusedError("memory transport refuses to open")
        self._on_data, self._on_error, self.is_open = on_data, on_error, True

    def deliver(self, data: bytes) -> None:
        if self.is_open and self._on_data is not None:
            self._on_data(data)

    def fail(self, exc: Exception) -> None:
        on_error = self._on_error
        self.close()
        if on_error is not None:
            on_error(exc)

    def write(self, data: bytes) -> None:
        if not self.is_open:
            raise LinkLost("memory transport closed")
        handler = self.peer.handler
        if handler is None or self.peer.drop(data, "up"):
            return
        asyncio.get_running_loop().call_soon(handler, data)

    def close(self) -> None:
        self.is_open = False


def make_transport(endpoint: str | Endpoint) -> Transport:
    """Build the transport for a connection string (not opened yet).

    Raises:
        EndpointError: the string is malformed or names an unsupported kind.
    """
    ep = parse_endpoint(endpoint) if isinstance(endpoint, str) else endpoint
    if ep.kind in ("udpin", "udpout"):
        return UdpTransport(ep)
    if ep.kind == "tcp":
        return TcpTransport(ep)
    if ep.kind == "serial":
        return SerialTransport(ep)
    raise EndpointError(ep.text, f"no transport for kind {ep.kind!r}")
