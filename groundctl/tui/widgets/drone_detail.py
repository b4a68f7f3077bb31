"""DroneDetail: the selected drone's route, fuel over time and last telemetry."""

from __future__ import annotations

from rich.text import Text
from textual.app import ComposeResult
from textual.containers import Vertical
from textual.reactive import reactive
from textual.widget import Widget

from groundctl.fleet_state import DroneView
from groundctl.printable import printable
from groundctl.tui.format import (
    NONE_TEXT,
    fmt_cell,
    fmt_eta,
    fmt_fuel,
    fmt_route,
    link_text,
    sparkline,
    state_style,
)
from groundctl.tui.widgets.fuel_gauge import FuelGauge

ROUTE_CELLS_SHOWN = 12
FUEL_HISTORY_CHARS = 40


def detail_text(drone: DroneView) -> Text:
    """Everything the panel says about one drone, below its gauge: one fact per line, never wrapped, so the
    panel keeps its height."""
    text = Text(no_wrap=True, overflow="ellipsis")
    text.append(printable(drone.id), style="bold")
    text.append(f"  {drone.state}", style=state_style(drone.state))
    text.append(f"  link {link_text(drone.link_up)}", style="green" if drone.link_up else "bold red")
    text.append(f"\ncell {fmt_cell(drone.cell)}  goal {fmt_cell(drone.goal)}"
                f"  next {fmt_cell(drone.next_waypoint)}"
                f"  ETA {fmt_eta(drone.eta_steps)}  replans {drone.replans}")
    text.append(f"\nroute  {fmt_route(drone.route, ROUTE_CELLS_SHOWN)}")
    history = sparkline(drone.fuel_history, FUEL_HISTORY_CHARS, top=drone.fuel_capacity)
    text.append("\nfuel   ")
    text.append(history or NONE_TEXT, style="green")
    text.append(f"  now {fmt_fuel(drone.fuel)} / {drone.fuel_capacity:g}")
    text.append(f"\ntelem  {printable(drone.last_telemetry) or NONE_TEXT}", style="dim")
    return text


class DetailBody(Widget):
    """The text of the panel: a fixed number of lines, so an update repaints it without a screen layout."""

    DEFAULT_CSS = """
    DetailBody {
        height: 5;
    }
    """

    text: reactive[Text] = reactive(Text("select a drone (click a row or a drone on the map)", style="dim"),
                                    always_update=True)
    """What the panel says."""

    def render(self) -> Text:
        return self.text


class DroneDetail(Vertical):
    """The panel under the table; empty until a drone is selected."""

    DEFAULT_CSS = """
    DroneDetail {
        height: auto;
    }
    """

    drone: reactive[DroneView | None] = reactive(None, always_update=True)
    """The selected drone as of the latest snapshot."""

    def compose(self) -> ComposeResult:
        yield FuelGauge()
        yield DetailBody(id="detail-body")

    def watch_drone(self, drone: DroneView | None) -> None:
        if drone is None:
            return
        gauge = self.gauge
        gauge.capacity = drone.fuel_capacity
        gauge.fuel = drone.fuel
        self.body.text = detail_text(drone)

    @property
    def gauge(self) -> FuelGauge:
        return self.query_one(FuelGauge)

    @property
    def body(self) -> DetailBody:
        return self.query_one(DetailBody)
