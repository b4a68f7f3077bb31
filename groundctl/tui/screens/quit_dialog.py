"""QuitDialog: end the flight by landing every drone, or leave them flying their uploaded missions."""

from __future__ import annotations

from typing import Literal

from textual import on
from textual.app import ComposeResult
from textual.containers import Horizontal, Vertical
from textual.screen import ModalScreen
from textual.widgets import Button, Label

QuitChoice = Literal["land", "leave"]
"""land: command every drone to land, then exit; leave: exit, drones keep flying their uploaded missions."""


class QuitDialog(ModalScreen[QuitChoice | None]):
    """Three buttons; l / k / Escape do the same from the keyboard."""

    BINDINGS = [
        ("l", "choose('land')", "Land all"),
        ("k", "choose('leave')", "Keep flying"),
        ("escape", "choose(None)", "Cancel"),
    ]

    def compose(self) -> ComposeResult:
        with Vertical(id="quit-box", classes="dialog"):
            yield Label("Quit groundctl?", classes="dialog-title")
            yield Label("Land every drone now, or leave them flying their uploaded missions?")
            with Horizontal(classes="dialog-buttons"):
                yield Button("Land all (l)", variant="warning", id="quit-land")
                yield Button("Keep flying (k)", variant="primary", id="quit-leave")
                yield Button("Cancel (Esc)", id="quit-cancel")

    @on(Button.Pressed, "#quit-land")
    def land(self) -> None:
        self.dismiss("land")

    @on(Button.Pressed, "#quit-leave")
    def leave(self) -> None:
        self.dismiss("leave")

    @on(Button.Pressed, "#quit-cancel")
    def cancel(self) -> None:
        self.dismiss(None)

    def action_choose(self, choice: QuitChoice | None) -> None:
        self.dismiss(choice)
