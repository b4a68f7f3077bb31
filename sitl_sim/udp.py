"""The socket loop: one UDP socket per vehicle on 127.0.0.1, one thread, selectors, a drift-free clock."""

from __future__ import annotations

import selectors
import socket
import time
from collections.abc import Callable

from sitl_sim.engine import Simulation
from sitl_sim.faults import Address, FaultModel

SERVICE_S = 0.01
"""Streams, retries and output are serviced at most this often (coalesces 100 vehicles' timers)."""


class UdpServer:
    """Serves every vehicle of ``sim`` on ``host``:(base_port + index) until ``stop()`` or ``should_stop``."""

    def __init__(
        self,
        sim: Simulation,
        base_port: int,
        faults: FaultModel | None = None,
        host: str = "127.0.0.1",
        clock: Callable[[], float] = time.monotonic,
    ) -> None:
        self.sim = sim
        self.faults = faults or FaultModel()
        self.clock = clock
        self.selector = selectors.DefaultSelector()
        self.sockets: list[socket.socket] = []
        self.addrs: list[Address | None] = [None] * len(sim.vehicles)
        try:
            for index in range(len(sim.vehicles)):
                sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
                sock.bind((host, base_port + index))
                sock.setblocking(False)
                self.sockets.append(sock)
                self.selector.register(sock, selectors.EVENT_READ, index)
        except OSError:
            self.close()
            raise
        self.ports = [s.getsockname()[1] for s in self.sockets]
        self._stopping = False
        self.ticks_late = 0
        self.max_lag_s = 0.0

    def stop(self) -> None:
        self._stopping = True

    def close(self) -> None:
        for sock in self.sockets:
            try:
                self.selector.unregister(sock)
            except (KeyError, ValueError):
                pass
            sock.close()
        self.sockets = []

    def run(self, should_stop: Callable[[], bool] | None = None, duration_s: float | None = None) -> None:
        """Run the loop; ticks are scheduled at start + k / rate on the monotonic clock (no drift)."""
        sim = self.sim
        start = self.clock()
        sim.start_wall = start if sim.sim_step == 0 else sim.start_wall
        sim.step_started = start
        base_step = sim.sim_step
        period = 1.0 / sim.rate
        next_service = start
        while not self._stopping and not (should_stop is not None and should_stop()):
            now = self.clock()
            if duration_s is not None and now - start >= duration_s:
                break
            next_tick = start + (sim.sim_step - base_step + 1) * period
            wake = min(next_tick, next_service)
            if self.faults.inbound:
                wake = min(wake, self.faults.inbound[0][0])
            if self.faults.outbound:
                wake = min(wake, self.faults.outbound[0][0])
            timeout = max(0.0, wake - now)
            for key, _mask in self.selector.select(timeout):
                self._receive(key.fileobj, key.data)  # type: ignore[arg-type]
            now = self.clock()
            for index, data, addr in FaultModel.due(self.faults.inbound, now):
                self._deliver(index, data, addr, now)
            ticked = False
            while now >= start + (sim.sim_step - base_step + 1) * period:
                due_at = start + (sim.sim_step - base_step + 1) * period
                lag = now - due_at
                if lag > period:
                    self.ticks_late += 1
                self.max_lag_s = max(self.max_lag_s, lag)
                sim.timing["ticks"] += 1
                sim.timing["ticks_late"] = self.ticks_late
                sim.timing["max_lag_s"] = round(self.max_lag_s, 4)
                sim.tick(now)
                ticked = True
                now = self.clock()
            if ticked or now >= next_service:
                for link in sim.links:
                    if link.has_client:
                        link.poll(now)
                    elif link.missions.upload is not None:
                        link.poll(now)
                next_service = now + SERVICE_S
            self._flush(now)

    def _receive(self, sock: socket.socket, index: int) -> None:
        while True:
            try:
                data, addr = sock.recvfrom(65535)
            except (BlockingIOError, InterruptedError):
                return
            except OSError:
                return  # e.g. ICMP port unreachable reported on the socket: the client went away
            if not self.sim.link_alive(index) or self.faults.drop_in():
                continue
            if self.faults.latency_s > 0:
                self.faults.inbound.append((self.clock() + self.faults.latency_s, index, data, addr))
            else:
                self._deliver(index, data, addr, self.clock())

    def _deliver(self, index: int, data: bytes, addr: Address, now: float) -> None:
        if not self.sim.link_alive(index):
            return
        # The reply address is learnt only from a datagram holding a message the vehicle accepted (valid, and
        # signed when signing is on): noise or unsigned frames from elsewhere cannot take the telemetry away.
        if self.sim.links[index].receive(data, now):
            self.addrs[index] = addr

    def _flush(self, now: float) -> None:
        faults = self.faults
        for index, link in enumerate(self.sim.links):
            if not link.sink.out:
                continue
            out = link.take_output()
            addr = self.addrs[index]
            if addr is None or not self.sim.link_alive(index):
                continue
            for data in out:
                if faults.drop_out():
                    continue
                if faults.latency_s > 0:
                    faults.outbound.append((now + faults.latency_s, index, data, addr))
                else:
                    self._send(index, data, addr)
        for index, data, addr in FaultModel.due(faults.outbound, now):
            if self.sim.link_alive(index):
                self._send(index, data, addr)

    def _send(self, index: int, data: bytes, addr: Address) -> None:
        try:
            self.sockets[index].sendto(data, addr)
        except OSError:
            pass  # a full buffer or an unreachable client is packet loss, not a reason to stop
