"""One MAVLink connection to one vehicle: heartbeats, liveness, reconnects, subscriptions and waits."""

from __future__ import annotations

import asyncio
import collections
import contextlib
import statistics
import time
from collections.abc import AsyncIterator, Callable, Iterable
from typing import Any

from pymavlink.dialects.v20 import ardupilotmega as mavlink2

from groundctl.errors import LinkClosed, LinkError, LinkTimeout
from groundctl.signing import install_safe_check
from groundctl.tlog import TlogWriter
from groundctl.transport import Transport, make_transport

Message = Any
"""A pymavlink MAVLink_message (its generated classes are untyped)."""

MessageMatch = str | Iterable[str] | Callable[[Message], bool] | None
"""What to wait for or subscribe to: a message type name, several, a predicate, or None for everything."""

LINK_STATES = ("connecting", "up", "lost", "closed")
"""connecting: never heard the vehicle yet; up: heard within ``lost_after_s``; lost: silent for longer or the
transport broke (we keep trying); closed: we closed it."""

GCS_SYSTEM_ID = 255
GCS_COMPONENT_ID = mavlink2.MAV_COMP_ID_MISSIONPLANNER
ROUND_TRIP_SAMPLES = 20
TIMESYNC_PERIOD_S = 1.0
ROUND_TRIP_PATIENCE = 2.0
"""A timeout is at least this many measured round trips (and 50 ms)."""
SIGNING_EPOCH_S = 1420070400
"""MAVLink 2 signing timestamps count 10 us units from 2015-01-01 00:00 UTC."""


def _matcher(match: MessageMatch) -> Callable[[Message], bool]:
    if match is None:
        return lambda msg: True
    if isinstance(match, str):
        return lambda msg: bool(msg.get_type() == match)
    if callable(match):
        return match
    names = frozenset(match)
    return lambda msg: msg.get_type() in names


class Subscription:
    """An async iterator over a link's messages; a slow reader loses the oldest, never blocks."""

    def __init__(self, link: VehicleLink, match: MessageMatch, maxsize: int) -> None:
        self._link = link
        self._match = _matcher(match)
        self._queue: asyncio.Queue[Message | None] = asyncio.Queue(maxsize)
        self.dropped = 0
        """Messages discarded because the reader fell behind."""

    def _offer(self, msg: Message | None) -> None:
        if msg is not None and not self._match(msg):
            return
        if self._queue.full():
            self._queue.get_nowait()
            self.dropped += 1
        self._queue.put_nowait(msg)

    def close(self) -> None:
        """Stop receiving; the iterator ends after what is queued."""
        self._link._subscriptions.discard(self)
        self._offer(None)

    def __aiter__(self) -> AsyncIterator[Message]:
        return self

    async def __anext__(self) -> Message:
        msg = await self._queue.get()
        if msg is None:
            raise StopAsyncIteration
        return msg

    async def next(self, timeout_s: float) -> Message:
        """The next matching message (queued ones first).

        Raises:
            LinkTimeout: none within ``timeout_s``.
            LinkClosed: the link or this subscription was closed.
        """
        try:
            async with asyncio.timeout(timeout_s):
                msg = await self._queue.get()
        except TimeoutError:
            raise LinkTimeout(f"{self._link.name}: no answer within {timeout_s:.2f} s") from None
        if msg is None:
            self._queue.put_nowait(None)  # keep later calls failing the same way
            raise LinkClosed(f"{self._link.name}: closed")
        return msg

    def __enter__(self) -> Subscription:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


class VehicleLink:
    """One MAVLink 2 connection to one vehicle.

    The link sends a GCS HEARTBEAT every ``heartbeat_period_s`` in every state but closed (for a udpout
    peer that is also how it learns our address again), marks the vehicle lost after ``lost_after_s`` of
    silence, reopens a broken transport with exponential backoff, and hands every message from the target
    system to callbacks and subscriptions. Nothing here blocks the event loop; network errors
    change ``state`` and ``last_error`` instead of raising.

    Time for liveness comes from ``clock`` (monotonic seconds); ``poll(now)`` does all timed work and is
    called by the link's own timer task, or by a test with a fake clock (``start(timer=False)``).
    """

    def __init__(self, transport: Transport | str, *, name: str = "", target_system: int | None = None,
                 clock: Callable[[], float] = time.monotonic, tlog: TlogWriter | None = None,
                 source_system: int = GCS_SYSTEM_ID, source_component: int = GCS_COMPONENT_ID,
                 heartbeat_period_s: float = 1.0, lost_after_s: float = 3.0,
                 backoff_s: tuple[float, float] = (0.5, 8.0), poll_period_s: float = 0.1,
                 signing_key: bytes | None = None, timesync_period_s: float | None = TIMESYNC_PERIOD_S) -> None:
        self.transport = make_transport(transport) if isinstance(transport, str) else transport
        self.name = name or self.transport.description
        self.target_system = target_system
        """The vehicle's sysid; None until the first vehicle HEARTBEAT when created with "first heard"."""
        self.target_component = 1
        self.heartbeat_period_s = heartbeat_period_s
        self.lost_after_s = lost_after_s
        self.poll_period_s = poll_period_s
        self.mav = mavlink2.MAVLink(None, srcSystem=source_system, srcComponent=source_component)
        """Encoder/decoder: build messages with ``link.mav.<name>_encode(...)`` and pass them to send()."""
        self.mav.robust_parsing = True  # SITL prints console text on a fresh TCP socket: skip, don't raise
        self._clock = clock
        self._tlog = tlog
        self._backoff_min_s, self._backoff_max_s = backoff_s
        self._backoff_s = self._backoff_min_s
        self.state = "connecting"
        self.last_heard_s: float | None = None
        """Clock time of the last message from the target system."""
        self.last_error = ""
        """Why the transport last failed (shown in the UI), empty when fine."""
        self.rx_messages = 0
        self.tx_messages = 0
        self.bad_bytes = 0
        self.foreign_messages = 0
        """Messages from other systems (ignored)."""
        self.reconnects = 0
        self.mission_lock = asyncio.Lock()
        """Held by a mission transfer: the protocol allows one at a time per vehicle."""
        self.command_lock = asyncio.Lock()
        """Held by a command: COMMAND_ACK names only the command, so two in flight could be confused."""
        self._component_known = False
        self._open = False
        self._reopen_at_s: float | None = None
        self._reopening = False
        self._next_heartbeat_s = 0.0
        self._lost_since_s: float | None = None
        self._listeners: list[tuple[Callable[[Message], bool], Callable[[Message], None]]] = []
        self.message_filters: list[Callable[[Message], bool]] = []
        """Checks every message passes before listeners and subscriptions see it (groundctl.position_filter);
        one that fails is dropped (the tlog keeps it) and counted in ``filtered_messages``."""
        self.filtered_messages = 0
        self._state_listeners: list[Callable[[str, str], None]] = []
        self._subscriptions: set[Subscription] = set()
        self._timer: asyncio.Task[None] | None = None
        self._tasks: set[asyncio.Task[None]] = set()
        self._round_trips: collections.deque[float] = collections.deque(maxlen=ROUND_TRIP_SAMPLES)
        self._rtt_s: float | None = None
        """The median of ``_round_trips``, kept with them: every stamped message of the fleet reads it
        (groundctl.fleet_links.FleetLatency), a median per read was a third of the loop at 100 vehicles."""
        self.round_trip_listeners: list[Callable[[], None]] = []
        """Called after each round trip measured (a reader's cache of ``rtt_s`` is stale then)."""
        self._timesync_sent: dict[int, float] = {}
        self._next_timesync_s = 0.0
        self.timesync_period_s = timesync_period_s
        """How often the round trip is measured (TIMESYNC); None: never."""
        if signing_key is not None:
            self._setup_signing(signing_key)

    # --- lifecycle ----------------------------------------------------------------------------------------

    @property
    def rtt_s(self) -> float | None:
        """The measured round trip (TIMESYNC, every TIMESYNC_PERIOD_S): the median of the recent samples, None
        before the first answer (or from a vehicle that does not answer TIMESYNC)."""
        return self._rtt_s

    def send_timesync(self, now: float) -> None:
        """TIMESYNC request (tc1 = 0, ts1 = our clock in ns): the answer echoes ts1, so each round trip is
        measured exactly, with no confusion between a resent request and its answer."""
        stamp = int(now * 1e9)
        self._timesync_sent[stamp] = now
        while len(self._timesync_sent) > ROUND_TRIP_SAMPLES:
            self._timesync_sent.pop(next(iter(self._timesync_sent)))
        self.send(self.mav.timesync_encode(0, stamp))

    def _on_timesync(self, msg: Message, now: float) -> None:
        sent = self._timesync_sent.pop(int(msg.ts1), None)
        if msg.tc1 != 0 and sent is not None:
            self._round_trips.append(now - sent)
            self._rtt_s = statistics.median(self._round_trips)
            for listener in self.round_trip_listeners:
                listener()

    def patience_s(self, timeout_s: float) -> float:
        """``timeout_s``, stretched so a wait covers the measured round trip (300 ms latency each way: a 0.3 s
        command timeout would resend every command before its answer could come)."""
        rtt = self.rtt_s
        return timeout_s if rtt is None else max(timeout_s, ROUND_TRIP_PATIENCE * rtt + 0.05)

    def _setup_signing(self, key: bytes) -> None:
        if len(key) != 32:
            raise ValueError("a MAVLink 2 signing key is 32 bytes")
        self.mav.signing.secret_key = key
        # One signing stream per vehicle link: vehicles sharing a key may share a replay table (the emulator
        # does), where two links on one link id would make each other's frames look replayed.
        self.mav.signing.link_id = (self.target_system or 0) & 0xFF
        self.mav.signing.sign_outgoing = True
        self.mav.signing.timestamp = int((time.time() - SIGNING_EPOCH_S) * 1e5)
        install_safe_check(self.mav)

    async def start(self, timer: bool = True) -> None:
        """Open the transport (a failure is retried later, not raised) and start heartbeats.

        Args:
            timer: run ``poll`` every ``poll_period_s`` on the event loop; False for tests that drive it.
        """
        if self.state == "closed":
            raise LinkClosed(f"{self.name}: closed")
        await self._try_open(self._clock())
        self.poll(self._clock())
        if timer and self._timer is None:
            self._timer = asyncio.get_running_loop().create_task(self._run_timer())

    async def _run_timer(self) -> None:
        while self.state != "closed":
            self.poll(self._clock())
            await asyncio.sleep(self.poll_period_s)

    async def _try_open(self, now: float) -> None:
        try:
            await self.transport.open(self._on_data, self._on_transport_error)
        except (OSError, LinkError) as exc:
            self._open = False
            self.last_error = str(exc) or type(exc).__name__
            self._reopen_at_s = now + self._backoff_s
            self._backoff_s = min(self._backoff_s * 2, self._backoff_max_s)
            return
        self._open = True
        self._reopen_at_s = None
        self._next_heartbeat_s = now  # greet at once: a udpout peer answers only after hearing us

    async def _reopen(self) -> None:
        self._reopening = True
        try:
            self.transport.close()
            self.reconnects += 1
            await self._try_open(self._clock())
            if self._open:
                self.poll(self._clock())
        finally:
            self._reopening = False

    async def close(self) -> None:
        """Close the link: pending waits raise LinkClosed, subscriptions end."""
        if self.state == "closed":
            return
        self._set_state("closed")
        self.transport.close()
        self._open = False
        if self._timer is not None:
            self._timer.cancel()
            with contextlib.suppress(asyncio.CancelledError):
                await self._timer
            self._timer = None
        for task in list(self._tasks):
            task.cancel()
        for sub in list(self._subscriptions):
            sub.close()

    async def __aenter__(self) -> VehicleLink:
        await self.start()
        return self

    async def __aexit__(self, *exc: object) -> None:
        await self.close()

    # --- timed work ---------------------------------------------------------------------------------------

    def poll(self, now: float) -> None:
        """Do whatever is due at clock time ``now``: heartbeat, lost detection, reconnect."""
        if self.state == "closed":
            return
        if self._open and now >= self._next_heartbeat_s:
            self._next_heartbeat_s = now + self.heartbeat_period_s
            self.send_heartbeat()
        if self._open and self.timesync_period_s is not None and now >= self._next_timesync_s \
                and self.state == "up":
            self._next_timesync_s = now + self.timesync_period_s
            self.send_timesync(now)
        silent_s = None if self.last_heard_s is None else now - self.last_heard_s
        if self.state == "up" and silent_s is not None and silent_s > self.lost_after_s:
            self._lost_since_s = now
            self.last_error = self.last_error or f"silent for {silent_s:.1f} s"
            self._set_state("lost")
        if (self.state == "lost" and self._open and self.transport.reopen_when_silent
                and self._lost_since_s is not None and self._reopen_at_s is None):
            # A TCP socket can look alive while SITL restarted: reopen it after the backoff.
            self._reopen_at_s = self._lost_since_s + self._backoff_s
        if self._reopen_at_s is not None and now >= self._reopen_at_s and not self._reopening:
            self._reopen_at_s = None
            self._lost_since_s = now if self.state == "lost" else self._lost_since_s
            self._backoff_s = min(self._backoff_s * 2, self._backoff_max_s)
            task = asyncio.get_running_loop().create_task(self._reopen())
            self._tasks.add(task)
            task.add_done_callback(self._tasks.discard)

    def send_heartbeat(self) -> None:
        """Send our GCS HEARTBEAT (type GCS, autopilot INVALID), as every ground station does at 1 Hz."""
        self.send(self.mav.heartbeat_encode(mavlink2.MAV_TYPE_GCS, mavlink2.MAV_AUTOPILOT_INVALID, 0, 0,
                                            mavlink2.MAV_STATE_ACTIVE))

    # --- receive ------------------------------------------------------------------------------------------

    def _on_transport_error(self, exc: Exception) -> None:
        if self.state == "closed":
            return
        self._open = False
        self.last_error = str(exc) or type(exc).__name__
        if self.state == "up":
            self._set_state("lost")
        now = self._clock()
        self._lost_since_s = now
        self._reopen_at_s = now + self._backoff_s

    def _on_data(self, data: bytes) -> None:
        try:
            msgs = self.mav.parse_buffer(data)
        except Exception:  # noqa: BLE001 - pymavlink raises bare MAVError/struct errors on garbage
            self.bad_bytes += len(data)
            return
        now = self._clock()
        for msg in msgs or ():
            self._on_message(msg, now)

    def _on_message(self, msg: Message, now: float) -> None:
        mtype = msg.get_type()
        if mtype == "BAD_DATA":
            self.bad_bytes += len(msg.get_msgbuf())
            return
        src = msg.get_srcSystem()
        if self.target_system is None:
            if mtype != "HEARTBEAT" or msg.type == mavlink2.MAV_TYPE_GCS:
                self.foreign_messages += 1
                return
            self.target_system = src
            self.target_component = msg.get_srcComponent()
            self._component_known = True
        elif src != self.target_system:
            self.foreign_messages += 1
            return
        elif (mtype == "HEARTBEAT" and not self._component_known
              and msg.autopilot != mavlink2.MAV_AUTOPILOT_INVALID):
            self.target_component = msg.get_srcComponent()
            self._component_known = True
        self.rx_messages += 1
        self.last_heard_s = now
        if mtype == "TIMESYNC":
            self._on_timesync(msg, now)
        if self._tlog is not None:
            self._tlog.write(bytes(msg.get_msgbuf()))
        if self.state in ("connecting", "lost"):
            self.last_error = ""
            self._lost_since_s = None
            self._backoff_s = self._backoff_min_s
            if self.transport.reopen_when_silent:
                self._reopen_at_s = None
            self._set_state("up")
        if not all(check(msg) for check in self.message_filters):
            self.filtered_messages += 1
            return
        for match, callback in list(self._listeners):
            if match(msg):
                callback(msg)
        for sub in list(self._subscriptions):
            sub._offer(msg)

    def _set_state(self, new: str) -> None:
        old, self.state = self.state, new
        if old != new:
            for callback in list(self._state_listeners):
                callback(old, new)

    # --- public API ---------------------------------------------------------------------------------------

    @property
    def is_up(self) -> bool:
        return self.state == "up"

    def silence_s(self, now: float | None = None) -> float | None:
        """Seconds since the vehicle was last heard; None if never."""
        if self.last_heard_s is None:
            return None
        return (self._clock() if now is None else now) - self.last_heard_s

    def send(self, msg: Message) -> bool:
        """Pack and send one message (with our sysid/compid and sequence number).

        Returns:
            True if it was handed to the transport, False if the transport is down (the message is lost,
            as a datagram would be; the state shows why).

        Raises:
            LinkClosed: the link was closed.
        """
        if self.state == "closed":
            raise LinkClosed(f"{self.name}: closed")
        if self.mav.signing.sign_outgoing:
            # pymavlink only advances the signing clock per packet; keep it close to wall time as the
            # spec asks, so a vehicle that restarts does not reject us as a replay.
            self.mav.signing.timestamp = max(self.mav.signing.timestamp,
                                             int((time.time() - SIGNING_EPOCH_S) * 1e5))
        buf = msg.pack(self.mav)
        self.mav.seq = (self.mav.seq + 1) % 256
        if not self._open:
            return False
        try:
            self.transport.write(buf)
        except (OSError, LinkError) as exc:
            self._on_transport_error(exc)
            return False
        self.tx_messages += 1
        if self._tlog is not None:
            self._tlog.write(bytes(buf))
        return True

    def add_listener(self, callback: Callable[[Message], None],
                     match: MessageMatch = None) -> Callable[[], None]:
        """Call ``callback(msg)`` for every matching message, synchronously on the loop.

        Returns:
            A function that removes the listener.
        """
        entry = (_matcher(match), callback)
        self._listeners.append(entry)

        def remove() -> None:
            if entry in self._listeners:
                self._listeners.remove(entry)

        return remove

    def add_state_listener(self, callback: Callable[[str, str], None]) -> Callable[[], None]:
        """Call ``callback(old_state, new_state)`` on every state change; returns the remover."""
        self._state_listeners.append(callback)
        return lambda: self._state_listeners.remove(callback) if callback in self._state_listeners else None

    def subscribe(self, match: MessageMatch = None, maxsize: int = 1000) -> Subscription:
        """An async iterator of matching messages (MAVSDK's subscription style); ``close()`` it when done."""
        sub = Subscription(self, match, maxsize)
        self._subscriptions.add(sub)
        return sub

    def expect(self, match: MessageMatch) -> Subscription:
        """Start collecting matching messages now, before sending the request they answer.

        ``await sub.next(timeout_s)`` then takes them in order; close the subscription when done.
        """
        if self.state == "closed":
            raise LinkClosed(f"{self.name}: closed")
        return self.subscribe(match, maxsize=100)

    async def wait_for(self, match: MessageMatch, timeout_s: float) -> Message:
        """The next matching message.

        Raises:
            LinkTimeout: nothing matched within ``timeout_s``.
            LinkClosed: the link is or gets closed.
        """
        with self.expect(match) as sub:
            return await sub.next(timeout_s)

    async def wait_state(self, state: str, timeout_s: float) -> None:
        """Return when the link is in ``state`` (e.g. ``up``), or raise LinkTimeout."""
        if self.state == state:
            return
        event = asyncio.Event()
        remove = self.add_state_listener(lambda old, new: event.set() if new == state else None)
        try:
            async with asyncio.timeout(timeout_s):
                await event.wait()
        except TimeoutError:
            raise LinkTimeout(f"{self.name}: not {state} within {timeout_s:.1f} s "
                              f"(state {self.state})") from None
        finally:
            remove()
