"""ReplayScreen: the main screen's widgets showing a recorded flight, with play, pause, seek and speed keys."""

from __future__ import annotations

from textual.binding import Binding

from groundctl.fleet_state import FleetSnapshot
from groundctl.tui.messages import SnapshotArrived
from groundctl.tui.screens.main_screen import MainScreen
from planner.world.types import Cell


class RecordedFlight:
    """The commands of a recorded flight: there is nothing to command (the keys that would are not bound)."""

    def pause(self) -> None:
        return None

    def resume(self) -> None:
        return None

    def replan_all(self) -> None:
        return None

    def reassign_goal(self, drone_id: str, goal: Cell) -> str | None:
        return "a recorded flight cannot be changed"

    def land(self, drone_id: str) -> None:
        return None

    def shutdown(self, land_all: bool) -> None:
        return None


class ReplayScreen(MainScreen, inherit_bindings=False):
    """The live UI's header, map, fleet table, detail and event log; the keys steer the playback instead."""

    BINDINGS = [
        Binding("space", "app.toggle_play", "Play/Pause"),
        Binding("left", "app.seek(-1)", "Step -1", key_display="←"),
        Binding("right", "app.seek(1)", "Step +1", key_display="→"),
        Binding("shift+left", "app.seek(-10)", "-10", show=False),
        Binding("shift+right", "app.seek(10)", "+10", show=False),
        Binding("left_square_bracket", "app.slower", "Slower", key_display="["),
        Binding("right_square_bracket", "app.faster", "Faster", key_display="]"),
        Binding("0", "app.restart", "Restart", show=False),
        Binding("plus,equals_sign", "altitude(1)", "Alt +", key_display="+"),
        Binding("minus", "altitude(-1)", "Alt -", key_display="-"),
        Binding("v", "next_view", "View"),
        Binding("w", "toggle_wind", "Wind"),
        Binding("f", "toggle_follow", "Follow alt"),
        Binding("q", "app.quit", "Quit"),
    ]

    def __init__(self) -> None:
        super().__init__(RecordedFlight())

    def on_mount(self) -> None:
        super().on_mount()
        # The projection from above: every drone in view at once (a slice shows one altitude; v cycles).
        self.airspace_map.view = "top"

    def show_recorded(self, snapshot: FleetSnapshot) -> None:
        """Show one step of the recording (the same path a live snapshot takes)."""
        self.show_snapshot(SnapshotArrived(snapshot))
