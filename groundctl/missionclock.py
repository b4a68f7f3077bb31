"""Mission time: the mission step from the vehicles' time_boot_ms (emulator) or from the ground clock (real)."""

from __future__ import annotations

import math
import statistics
import time
from collections.abc import Callable, Iterable
from typing import Protocol

MAX_JUMP_STEPS = 50
MAX_JUMP_WALL_S = 30.0
"""A time stamp may lead the extrapolated clock by at most 50 steps or 30 wall seconds of emulator time."""


class MissionClockError(RuntimeError):
    """The mission clock was asked for a step before it knew the time."""


def one_way_latency_s(round_trips_s: Iterable[float | None]) -> float:
    """Half the median of the measured round trips (links that measured none are left out; 0 with none)."""
    measured = [rtt for rtt in round_trips_s if rtt is not None]
    return statistics.median(measured) / 2.0 if measured else 0.0


class MissionClock(Protocol):
    """What the controller needs from mission time; all steps are mission steps (0 = launch, T0)."""

    def observe(self, time_boot_ms: int) -> None:
        """Feed the time stamp of a telemetry message (ignored by clocks that do not use it)."""

    def known(self) -> bool:
        """True once the clock can tell the time."""

    def time_s(self) -> float:
        """Mission time in seconds (negative before launch)."""

    def step(self) -> int:
        """The mission step in progress now."""

    def step_of(self, time_boot_ms: int | None) -> int:
        """The mission step a stamped message describes (its stamp, or now when it carries none)."""


class TelemetryClock:
    """Mission time read from the emulator's time_boot_ms (sim time = emulator step * step_s).

    The newest stamp seen on any link is the anchor; between stamps the time is extrapolated at the
    emulator's rate so that the loop can tell a step has begun even when a packet is lost. The clock never
    runs backwards: a late, older stamp (another link, latency) does not move it. A stamp is the sender's
    time when it sent; it is read as that plus the measured one-way latency (``use_latency``: half the
    links' round trip), so the clock tells the vehicles' time now, not their time a trip ago (300 ms one
    way at 10 steps/s is 3 steps). ``step_of`` maps a stamp to the step it describes, uncorrected.
    """

    def __init__(self, step_s: float, rate: float, clock: Callable[[], float] = time.monotonic) -> None:
        if step_s <= 0 or rate <= 0:
            raise ValueError("step_s and rate must be positive")
        self.step_s = step_s
        self.rate = rate
        """Emulator steps per wall-clock second."""
        self._clock = clock
        self._anchor_sim_s: float | None = None
        self._anchor_wall_s = 0.0
        self._last_sim_s = -math.inf
        self.t0_step: int | None = None
        """The emulator step that is mission step 0 (SIM_T0); None until launch is decided."""
        self.implausible = 0
        """Stamps ignored for leading the clock by more than ``max_jump_s``."""
        self._one_way_s: Callable[[], float] = lambda: 0.0

    def use_latency(self, one_way_s: Callable[[], float]) -> None:
        """Where the measured one-way latency (wall seconds) comes from (``one_way_latency_s`` of the links)."""
        self._one_way_s = one_way_s

    def latency_s(self) -> float:
        """The one-way latency in sim seconds (the wall seconds at the emulator's rate)."""
        return max(0.0, self._one_way_s()) * self.rate * self.step_s

    def observe(self, time_boot_ms: int) -> None:
        sim_s = time_boot_ms / 1000.0 + self.latency_s()
        if self._anchor_sim_s is not None and sim_s - self._extrapolate() > self.max_jump_s():
            self.implausible += 1  # a stamp far ahead of every other: garbage or spoofed, never the time
            return
        if self._anchor_sim_s is None or sim_s > self._extrapolate():
            self._anchor_sim_s = sim_s
            self._anchor_wall_s = self._clock()

    def max_jump_s(self) -> float:
        """The furthest a stamp may lead the clock (sim seconds): a stalled emulator catching up runs ahead
        by its stall (seconds), a spoofed SYSTEM_TIME by anything (it stopped every launch)."""
        return max(MAX_JUMP_STEPS * self.step_s, MAX_JUMP_WALL_S * self.rate * self.step_s)

    def known(self) -> bool:
        return self._anchor_sim_s is not None

    def _extrapolate(self) -> float:
        if self._anchor_sim_s is None:
            raise MissionClockError("no telemetry time stamp seen yet")
        return self._anchor_sim_s + (self._clock() - self._anchor_wall_s) * self.rate * self.step_s

    def sim_time_s(self) -> float:
        """The emulator's sim time now (seconds since it started)."""
        now = max(self._extrapolate(), self._last_sim_s)
        self._last_sim_s = now
        return now

    def emulator_step(self) -> int:
        """The emulator step in progress now."""
        return math.floor(self.sim_time_s() / self.step_s + 1e-9)

    def set_t0(self, t0_step: int) -> None:
        self.t0_step = t0_step

    def time_s(self) -> float:
        return self.sim_time_s() - self._t0() * self.step_s

    def step(self) -> int:
        return self.emulator_step() - self._t0()

    def step_of(self, time_boot_ms: int | None) -> int:
        if time_boot_ms is None:
            return self.step()
        return math.floor(time_boot_ms / 1000.0 / self.step_s + 1e-9) - self._t0()

    def _t0(self) -> int:
        if self.t0_step is None:
            raise MissionClockError("launch step T0 not set")
        return self.t0_step


class WallClock:
    """Mission time from the ground station's own clock, for real endpoints (their boot times differ).

    Mission step 0 begins at wall time ``t0_wall_s``; a step lasts ``step_s`` wall seconds. Message stamps
    are ignored: a message describes the step in which it was received.
    """

    def __init__(self, step_s: float, clock: Callable[[], float] = time.monotonic) -> None:
        if step_s <= 0:
            raise ValueError("step_s must be positive")
        self.step_s = step_s
        self._clock = clock
        self.t0_wall_s: float | None = None

    def start_at(self, t0_wall_s: float) -> None:
        """Declare the wall time at which mission step 0 begins."""
        self.t0_wall_s = t0_wall_s

    def observe(self, time_boot_ms: int) -> None:
        return None

    def known(self) -> bool:
        return self.t0_wall_s is not None

    def time_s(self) -> float:
        if self.t0_wall_s is None:
            raise MissionClockError("launch time not set")
        return self._clock() - self.t0_wall_s

    def step(self) -> int:
        return math.floor(self.time_s() / self.step_s + 1e-9)

    def step_of(self, time_boot_ms: int | None) -> int:
        return self.step()

    def wall_time_of_step(self, step: int) -> float:
        """Wall time at which mission step ``step`` begins."""
        if self.t0_wall_s is None:
            raise MissionClockError("launch time not set")
        return self.t0_wall_s + step * self.step_s


class VehicleClock(TelemetryClock):
    """Mission time from the vehicles' own clocks (ArduPilot's time_boot_ms, SYSTEM_TIME), for real endpoints.

    Each vehicle's clock starts at its own boot, and SITL at ``--speedup N`` runs N times faster than the
    wall. The first vehicle heard is the reference: another vehicle's stamp is mapped onto the reference's
    time by an offset, estimated at every stamp (reference time extrapolated to now minus the stamp) and
    smoothed, so the loss or lateness of one packet moves it little. Between stamps the reference time runs
    on at the rate measured from its own stamps against the wall (``speedup`` until enough of them are seen).
    A step lasts ``step_s`` of vehicle time, so a mission flies N times faster at speedup N and is judged on
    the vehicles' own time.
    """

    OFFSET_GAIN = 0.05
    RATE_WINDOW_S = 0.5
    """Wall seconds of reference stamps before the measured rate replaces the nominal speedup (then it is
    measured again at every stamp, over all the time since the first)."""

    def __init__(self, step_s: float, speedup: float | None = None, clock: Callable[[], float] = time.monotonic
                 ) -> None:
        super().__init__(step_s, (speedup or 1.0) / step_s, clock)
        self.speedup = speedup or 1.0
        self.rate_known = speedup is not None
        """The speedup was given (SITL started here) or has been measured from the stamps."""
        self._reference: str | None = None
        self._offsets_s: dict[str, float] = {}
        self._first: tuple[float, float] | None = None
        """(wall s, vehicle s) of the reference's first stamp: the measured rate's base."""

    def observe(self, time_boot_ms: int, source: str | None = None) -> None:
        stamp_s = time_boot_ms / 1000.0
        if source is None or self._reference is None or source == self._reference:
            if self._reference is None and source is not None:
                self._reference = source
            self._observe_reference(stamp_s)
            return
        reference_now = self._extrapolate() - self.latency_s()  # stamp against stamp: both a trip old
        sample = reference_now - stamp_s
        if source not in self._offsets_s:
            self._offsets_s[source] = sample
        else:
            self._offsets_s[source] += self.OFFSET_GAIN * (sample - self._offsets_s[source])

    def _observe_reference(self, stamp_s: float) -> None:
        wall = self._clock()
        if self._first is None:
            self._first = (wall, stamp_s)
        elif wall - self._first[0] >= self.RATE_WINDOW_S and stamp_s > self._first[1]:
            self.rate = (stamp_s - self._first[1]) / (wall - self._first[0]) / self.step_s
            self.speedup = self.rate * self.step_s
            self.rate_known = True
        super().observe(round(stamp_s * 1000.0))

    def offset_s(self, source: str | None) -> float:
        """Seconds to add to ``source``'s stamps to get the reference's time (0 for the reference)."""
        if source is None or source == self._reference:
            return 0.0
        return self._offsets_s.get(source, 0.0)

    def vehicle_time_s(self, time_boot_ms: int, source: str | None) -> float:
        """Mission time (s) of a stamp from ``source``."""
        return time_boot_ms / 1000.0 + self.offset_s(source) - self._t0() * self.step_s

    def step_of(self, time_boot_ms: int | None, source: str | None = None) -> int:
        if time_boot_ms is None:
            return self.step()
        return math.floor(self.vehicle_time_s(time_boot_ms, source) / self.step_s + 1e-9)
