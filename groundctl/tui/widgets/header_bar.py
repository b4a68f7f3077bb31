"""HeaderBar: one line of mission, step, time, wind epoch, links and whether the fleet is paused."""

from __future__ import annotations

from rich.text import Text
from textual.reactive import reactive
from textual.widget import Widget

from groundctl.fleet_state import FleetSnapshot
from groundctl.printable import printable
from groundctl.tui.format import fmt_mission_time


class HeaderBar(Widget):
    """The top line of the main screen."""

    DEFAULT_CSS = """
    HeaderBar {
        height: 1;
    }
    """

    snapshot: reactive[FleetSnapshot | None] = reactive(None, always_update=True)
    """The picture shown (None until the controller publishes one)."""
    status: reactive[str] = reactive("")
    """An app-level state that overrides the fleet's (e.g. "SHUTTING DOWN: landing all")."""

    def render(self) -> Text:
        snap = self.snapshot
        text = Text(" groundctl ", style="bold reverse")
        if snap is None:
            text.append("  waiting for the controller…", style="dim")
            return text
        links_style = "green" if snap.links_up == snap.links_total else "bold red"
        text.append(f" {printable(snap.mission)} ", style="bold")
        text.append(f"│ step {snap.step:>4} │ T+{fmt_mission_time(snap.mission_time_s)} "
                    f"│ wind epoch {snap.wind_epoch} │ ")
        text.append(f"links {snap.links_up}/{snap.links_total}", style=links_style)
        text.append(" │ ")
        if self.status:
            text.append(self.status, style="bold black on yellow")
        elif snap.finished:
            text.append("FINISHED", style="bold black on green")
        elif snap.paused:
            text.append("PAUSED", style="bold black on yellow")
        elif snap.step < 0:
            # Before mission step 0: links coming up, the fleet being planned, missions uploading.
            text.append("PREPARING", style="bold cyan")
        else:
            text.append("FLYING", style="bold green")
        return text
