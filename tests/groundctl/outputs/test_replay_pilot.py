"""`groundctl replay` driven by Textual's Pilot on the fleet5 flight: play, pause, seek, speed."""

from __future__ import annotations

import asyncio
from pathlib import Path

import pytest

from groundctl.records import load_flight
from groundctl.replay import ReplaySource
from groundctl.tui.replay_app import ReplayApp

pytestmark = [pytest.mark.sitl, pytest.mark.slow]


class ManualClock:
    def __init__(self) -> None:
        self.now_s = 0.0

    def __call__(self) -> float:
        return self.now_s


def test_pause_seek_and_speed(fleet5_out: Path) -> None:
    asyncio.run(_pause_seek_and_speed(fleet5_out))


async def _pause_seek_and_speed(fleet5_out: Path) -> None:
    flight = load_flight(fleet5_out)
    clock = ManualClock()
    app = ReplayApp(flight, speed=2.0, clock=clock)
    async with app.run_test(size=(160, 50)) as pilot:
        await pilot.pause()
        screen = app.replay_screen
        assert app.shown_step == -1
        clock.now_s = 5.0
        app.tick()
        await pilot.pause()
        assert app.shown_step == 9  # 5 wall seconds at 2 steps/s from step -1
        assert "REPLAY PLAYING x2" in screen.header.status
        await pilot.press("space")
        clock.now_s = 50.0
        app.tick()
        assert app.shown_step == 9 and "PAUSED" in screen.header.status  # paused: time passes, the step stays
        await pilot.press("right", "right")
        assert app.shown_step == 11
        await pilot.press("shift+right")
        assert app.shown_step == 21
        # the screen shows the recording at step 21: d3 is where its track is, its fuel as read then
        d3 = next(d for d in flight.drones if d.id == "d3")
        row = screen.snapshot.drones[2] if screen.snapshot is not None else None
        assert row is not None and row.id == "d3" and row.fuel == d3.fuel_at(21.5)
        assert row.cell is not None and tuple(row.cell) == tuple(round(v) for v in d3.position_at(21.5) or ())
        # seeking back shows the event log as it was then: nothing after step 12
        await pilot.press("shift+left")
        assert app.shown_step == 11
        assert screen.event_log.count == len(ReplaySource(flight).events_until(11))
        await pilot.press("right_square_bracket", "right_square_bracket")
        assert app.playback.speed == 8.0
        await pilot.press("left_square_bracket")
        assert app.playback.speed == 4.0
        await pilot.press("space")
        clock.now_s = 51.0
        app.tick()
        assert app.shown_step == 15  # 1 s at 4 steps/s
        clock.now_s = 1000.0
        app.tick()
        assert app.shown_step == app.source.last_step and app.playback.paused  # it stops at the end
        arrived = [d for d in screen.snapshot.drones if d.state == "landed"] if screen.snapshot else []
        assert len(arrived) == 5
        await pilot.press("q")
