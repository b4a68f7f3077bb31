"""MainScreen: header, airspace map, fleet table, drone detail and event log, with the operator's keys."""

from __future__ import annotations

from collections.abc import Callable

from textual import on
from textual.app import ComposeResult
from textual.binding import Binding
from textual.containers import Horizontal, Vertical
from textual.reactive import reactive
from textual.screen import Screen
from textual.widgets import Footer

from groundctl.fleet_state import DroneView, FleetSnapshot, OperatorCommands
from groundctl.printable import printable
from groundctl.tui.format import fmt_cell
from groundctl.tui.messages import DroneSelected, EventsArrived, SnapshotArrived
from groundctl.tui.screens.goal_dialog import GoalDialog, GoalResult
from groundctl.tui.widgets.airspace_map import AirspaceMap
from groundctl.tui.widgets.drone_detail import DroneDetail
from groundctl.tui.widgets.event_log import EventLog
from groundctl.tui.widgets.fleet_table import FleetStatusTable
from groundctl.tui.widgets.header_bar import HeaderBar
from groundctl.tui.widgets.map_raster import VIEWS
from planner.world.types import Cell


class MainScreen(Screen[None]):
    """The one screen of a flight. Every operator key maps to one OperatorCommands call or a view change."""

    BINDINGS = [
        Binding("space", "toggle_pause", "Pause/Resume"),
        Binding("r", "replan_all", "Replan all"),
        Binding("g", "reassign_goal", "Goal"),
        Binding("l", "land_selected", "Land"),
        Binding("plus,equals_sign", "altitude(1)", "Alt +", key_display="+"),
        Binding("minus", "altitude(-1)", "Alt -", key_display="-"),
        Binding("v", "next_view", "View"),
        Binding("w", "toggle_wind", "Wind"),
        Binding("f", "toggle_follow", "Follow alt"),
        Binding("q", "app.request_quit", "Quit"),
    ]

    selected: reactive[str | None] = reactive(None, init=False)
    """Id of the drone the operator is looking at (table cursor, map highlight, detail panel)."""
    follow: reactive[bool] = reactive(False, init=False)
    """Keep the map's slice at the selected drone's altitude."""

    def __init__(self, commands: OperatorCommands) -> None:
        super().__init__()
        self._commands = commands
        self.snapshot: FleetSnapshot | None = None
        """The newest snapshot shown."""
        self._pause_requested = False

    def compose(self) -> ComposeResult:
        yield HeaderBar(id="header")
        with Horizontal(id="top"):
            yield AirspaceMap(id="map")
            with Vertical(id="side"):
                yield FleetStatusTable(id="fleet")
                yield DroneDetail(id="detail")
        yield EventLog(id="events")
        yield Footer()

    def on_mount(self) -> None:
        self.fleet_table.focus()

    # --- data in -------------------------------------------------------------------------------------------

    @on(SnapshotArrived)
    def show_snapshot(self, message: SnapshotArrived) -> None:
        snapshot = message.snapshot
        self.snapshot = snapshot
        self._pause_requested = snapshot.paused
        self.header.snapshot = snapshot
        self.fleet_table.show(snapshot)
        if self.selected is None and snapshot.drones:
            self.selected = snapshot.drones[0].id
        self._follow_selected()
        self.airspace_map.show(snapshot)
        self.detail.drone = self.selected_view

    @on(EventsArrived)
    def show_events(self, message: EventsArrived) -> None:
        self.event_log.add(message.events)

    @on(DroneSelected)
    def select(self, message: DroneSelected) -> None:
        self.selected = message.drone_id

    # --- watchers ------------------------------------------------------------------------------------------

    def watch_selected(self, drone_id: str | None) -> None:
        self.airspace_map.selected = drone_id
        if drone_id is not None:
            self.fleet_table.select_drone(drone_id)
        self.detail.drone = self.selected_view
        self._follow_selected()

    def watch_follow(self) -> None:
        self._follow_selected()

    def _follow_selected(self) -> None:
        view = self.selected_view
        if self.follow and view is not None and view.cell is not None:
            self.airspace_map.altitude = view.cell[2]

    # --- actions -------------------------------------------------------------------------------------------

    def _command(self, what: str, call: Callable[[], object]) -> bool:
        """Run one controller command; a failure is shown to the operator, never raised into the UI."""
        try:
            call()
        except Exception as exc:  # the UI edge: report any controller fault and keep the screen alive
            self.notify(printable(f"{what} failed: {exc}"), severity="error", markup=False)
            self.event_log.note(f"{what} failed: {exc}", kind="error", step=self._step)
            return False
        self.event_log.note(what, step=self._step)
        poll = getattr(self.app, "poll_engine", None)
        if callable(poll):
            poll()
        return True

    @property
    def _step(self) -> int:
        return 0 if self.snapshot is None else self.snapshot.step

    def action_toggle_pause(self) -> None:
        if self._pause_requested:
            if self._command("resume the fleet", self._commands.resume):
                self._pause_requested = False
        elif self._command("pause the fleet (vehicles hold)", self._commands.pause):
            self._pause_requested = True

    def action_replan_all(self) -> None:
        self._command("replan all drones", self._commands.replan_all)

    def action_land_selected(self) -> None:
        drone_id = self.selected
        if drone_id is None:
            self.notify("select a drone first", severity="warning")
            return
        if self._command(f"land {drone_id}", lambda: self._commands.land(drone_id)):
            self.notify(f"{drone_id}: landing")

    def action_reassign_goal(self) -> None:
        view = self.selected_view
        if view is None or self.snapshot is None:
            self.notify("select a drone first", severity="warning")
            return
        dialog = GoalDialog(view.id, view.goal, self.snapshot.airspace.size, self._blocked,
                            self._commands.reassign_goal)
        self.app.push_screen(dialog, self._goal_done)

    def _blocked(self, cell: Cell) -> str | None:
        """Why ``cell`` cannot be a goal, by what the ground station knows now (the controller checks too)."""
        if self.snapshot is None:
            return None
        airspace = self.snapshot.airspace
        if cell in airspace.obstacles:
            return f"{fmt_cell(cell)} is an obstacle"
        if cell in airspace.closed:
            return f"{fmt_cell(cell)} is closed now (storm or new obstacle)"
        return None

    def _goal_done(self, result: GoalResult | None) -> None:
        if result is None:
            return
        message = f"{result.drone_id}: new goal {fmt_cell(result.goal)}, replanning"
        self.event_log.note(message, step=self._step)
        poll = getattr(self.app, "poll_engine", None)
        if callable(poll):
            poll()
        self.notify(printable(message), markup=False)

    def action_altitude(self, delta: int) -> None:
        if self.follow:
            # A manual change means the operator wants to look elsewhere: stop following.
            self.follow = False
        self.airspace_map.altitude = self.airspace_map.altitude + delta

    def action_next_view(self) -> None:
        index = VIEWS.index(self.airspace_map.view)
        self.airspace_map.view = VIEWS[(index + 1) % len(VIEWS)]

    def action_toggle_wind(self) -> None:
        self.airspace_map.show_wind = not self.airspace_map.show_wind

    def action_toggle_follow(self) -> None:
        self.follow = not self.follow
        self.notify("map follows the selected drone's altitude" if self.follow else "follow off")

    # --- children ------------------------------------------------------------------------------------------

    @property
    def selected_view(self) -> DroneView | None:
        if self.snapshot is None or self.selected is None:
            return None
        return next((d for d in self.snapshot.drones if d.id == self.selected), None)

    @property
    def header(self) -> HeaderBar:
        return self.query_one(HeaderBar)

    @property
    def airspace_map(self) -> AirspaceMap:
        return self.query_one(AirspaceMap)

    @property
    def fleet_table(self) -> FleetStatusTable:
        return self.query_one(FleetStatusTable)

    @property
    def detail(self) -> DroneDetail:
        return self.query_one(DroneDetail)

    @property
    def event_log(self) -> EventLog:
        return self.query_one(EventLog)
