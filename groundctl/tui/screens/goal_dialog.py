"""GoalDialog: reassign the selected drone's goal; checks the cell and shows the controller's answer."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

from textual import on
from textual.app import ComposeResult
from textual.containers import Horizontal, Vertical
from textual.screen import ModalScreen
from textual.widgets import Button, Input, Label, Static

from groundctl.printable import printable
from groundctl.tui.format import fmt_cell, parse_cell
from planner.world.types import Cell


@dataclass(frozen=True)
class GoalResult:
    """What the dialog returns when the controller accepted a new goal."""

    drone_id: str
    goal: Cell


class GoalDialog(ModalScreen[GoalResult | None]):
    """Type ``x,y,z``; Enter submits. A rejected cell keeps the dialog open with the reason shown."""

    BINDINGS = [("escape", "cancel", "Cancel")]

    def __init__(self, drone_id: str, current_goal: Cell, size: tuple[int, int, int],
                 blocked: Callable[[Cell], str | None], submit: Callable[[str, Cell], str | None]) -> None:
        """
        Args:
            drone_id: The drone whose goal changes.
            current_goal: Shown as the starting text.
            size: Grid size, for the bounds check.
            blocked: Local check of the cell against the known airspace: a reason, or None if it is open.
            submit: The controller's reassign_goal: None if accepted, else its one-line reason.
        """
        super().__init__()
        self._goal_drone = drone_id
        self._goal_now = current_goal
        self._grid_size = size
        self._check_cell = blocked
        self._reassign = submit

    def compose(self) -> ComposeResult:
        with Vertical(id="goal-box", classes="dialog"):
            yield Label(printable(f"New goal for {self._goal_drone} (now {fmt_cell(self._goal_now)})"),
                        classes="dialog-title", markup=False)
            yield Input(value=fmt_cell(self._goal_now), placeholder="x,y,z", id="goal-input")
            yield Static("", id="goal-error", classes="dialog-error")
            with Horizontal(classes="dialog-buttons"):
                yield Button("Reassign", variant="primary", id="goal-ok")
                yield Button("Cancel", id="goal-cancel")

    def on_mount(self) -> None:
        self.input.focus()

    @property
    def input(self) -> Input:
        return self.query_one("#goal-input", Input)

    @property
    def error(self) -> Static:
        return self.query_one("#goal-error", Static)

    @on(Input.Submitted, "#goal-input")
    @on(Button.Pressed, "#goal-ok")
    def submit(self) -> None:
        try:
            cell = parse_cell(self.input.value, self._grid_size)
        except ValueError as exc:
            self.error.update(str(exc))
            return
        reason = self._check_cell(cell) or self._reassign(self._goal_drone, cell)
        if reason is not None:
            self.error.update(f"rejected: {reason}")
            return
        self.dismiss(GoalResult(self._goal_drone, cell))

    @on(Button.Pressed, "#goal-cancel")
    def action_cancel(self) -> None:
        self.dismiss(None)
