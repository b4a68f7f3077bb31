"""ReplayApp: `groundctl replay OUT_DIR`, a recorded flight played in the live UI's widgets."""

from __future__ import annotations

import time
from collections.abc import Callable

from textual.app import App

from groundctl.records import FlightRecord
from groundctl.replay import PlaybackClock, ReplaySource
from groundctl.tui.screens.replay_screen import ReplayScreen

TICK_S = 0.05
"""How often the playback clock is read (the screen changes only when the step does)."""


class ReplayApp(App[int]):
    """Plays a FlightRecord: space pause/play, left/right seek a step (shift: ten), [ and ] speed, q quit."""

    CSS_PATH = "groundctl.tcss"
    TITLE = "groundctl replay"

    def __init__(self, flight: FlightRecord, *, speed: float = 1.0, paused: bool = False,
                 clock: Callable[[], float] = time.monotonic) -> None:
        super().__init__()
        self.source = ReplaySource(flight)
        self.playback = PlaybackClock(float(self.source.first_step), float(self.source.first_step),
                                      float(self.source.last_step), speed=speed, paused=paused)
        self._clock = clock
        self._last_s = clock()
        self.shown_step: int | None = None
        """The mission step on screen (None before the first frame)."""

    @property
    def replay_screen(self) -> ReplayScreen:
        screen = self.get_screen("replay")
        if not isinstance(screen, ReplayScreen):
            raise TypeError("the replay screen is not installed")
        return screen

    def on_mount(self) -> None:
        self.install_screen(ReplayScreen(), "replay")
        self.push_screen("replay")
        self.set_interval(TICK_S, self.tick)
        self.call_after_refresh(self.show)

    def tick(self) -> None:
        """Advance the playback by the wall time since the last tick and show the step it reached."""
        now = self._clock()
        self.playback.advance(now - self._last_s)
        self._last_s = now
        if self.playback.at_end and not self.playback.paused:
            self.playback.paused = True
        self.show()

    def show(self) -> None:
        """Put the playback's step on screen: snapshot, events (the log as it was then), header status."""
        screen = self.replay_screen
        step = self.playback.step
        if step != self.shown_step:
            log = screen.event_log
            if self.shown_step is None or step < self.shown_step:
                log.clear()
                log.add(self.source.events_until(step))
            else:
                log.add([e for e in self.source.events if self.shown_step < e.step <= step])
            screen.show_recorded(self.source.snapshot(step, paused=self.playback.paused))
            self.shown_step = step
        mark = "PAUSED" if self.playback.paused else "PLAYING"
        screen.header.status = (f"REPLAY {mark} x{self.playback.speed:g} steps/s │ step {step}/"
                                f"{self.source.last_step}")

    def action_toggle_play(self) -> None:
        if self.playback.paused and self.playback.at_end:
            self.playback.seek(self.playback.first)
        self.playback.paused = not self.playback.paused
        self._last_s = self._clock()
        self.show()

    def action_seek(self, steps: int) -> None:
        self.playback.seek(self.playback.step + steps)
        self.show()

    def action_restart(self) -> None:
        self.playback.seek(self.playback.first)
        self.show()

    def action_faster(self) -> None:
        self.playback.faster()
        self.show()

    def action_slower(self) -> None:
        self.playback.slower()
        self.show()
