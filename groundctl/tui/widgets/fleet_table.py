"""FleetTable: one row per drone; only the cells that changed since the last snapshot are rewritten."""

from __future__ import annotations

from rich.text import Text
from textual.widgets import DataTable

from groundctl.fleet_state import DroneView, FleetSnapshot
from groundctl.tui.format import fmt_cell, fmt_eta, link_text, state_style
from groundctl.tui.messages import DroneSelected
from groundctl.tui.widgets.fuel_gauge import fuel_gauge_text

COLUMNS: tuple[tuple[str, str, int], ...] = (
    ("id", "id", 6),
    ("state", "state", 10),
    ("cell", "cell", 8),
    ("goal", "goal", 8),
    ("fuel", "fuel", 13),
    ("next", "next wp", 8),
    ("eta", "ETA", 4),
    ("replans", "rpl", 3),
    ("link", "link", 4),
)
"""(key, label, width) of each column; fixed widths so an update never re-measures the table."""

FUEL_BAR_CHARS = 8


def row_cells(drone: DroneView) -> dict[str, str | Text]:
    """The table cells of one drone, by column key."""
    link = link_text(drone.link_up)
    return {
        "id": Text(drone.id, style="bold"),
        "state": Text(drone.state, style=state_style(drone.state)),
        "cell": fmt_cell(drone.cell),
        "goal": fmt_cell(drone.goal),
        "fuel": fuel_gauge_text(drone.fuel, drone.fuel_capacity, FUEL_BAR_CHARS),
        "next": fmt_cell(drone.next_waypoint),
        "eta": Text(fmt_eta(drone.eta_steps), justify="right"),
        "replans": Text(str(drone.replans), justify="right"),
        "link": Text(link, style="green" if drone.link_up else "bold red"),
    }


class FleetTable(DataTable[str | Text]):
    """The fleet at a glance; moving the cursor (keys or a click) selects a drone."""

    def __init__(self, *, name: str | None = None, id: str | None = None, classes: str | None = None) -> None:
        super().__init__(name=name, id=id, classes=classes, cursor_type="row", zebra_stripes=True)
        self._shown: dict[str, dict[str, str | Text]] = {}
        self._quiet_select: str | None = None

    def on_mount(self) -> None:
        for key, label, width in COLUMNS:
            self.add_column(label, key=key, width=width)

    def show(self, snapshot: FleetSnapshot) -> int:
        """Bring the rows up to date with a snapshot.

        Returns:
            How many cells were rewritten (rows added count all their cells).
        """
        changed = 0
        for drone in snapshot.drones:
            cells = row_cells(drone)
            old = self._shown.get(drone.id)
            if old is None:
                self.add_row(*(cells[key] for key, _, _ in COLUMNS), key=drone.id)
                changed += len(cells)
            else:
                for key, value in cells.items():
                    if old[key] != value:
                        self.update_cell(drone.id, key, value)
                        changed += 1
            self._shown[drone.id] = cells
        return changed

    def select_drone(self, drone_id: str) -> None:
        """Move the cursor to a drone's row without echoing a selection back."""
        if drone_id not in self._shown:
            return
        row = self.get_row_index(drone_id)
        if row != self.cursor_row:
            self._quiet_select = drone_id
            self.move_cursor(row=row)

    def on_data_table_row_highlighted(self, event: DataTable.RowHighlighted) -> None:
        event.stop()
        drone_id = event.row_key.value
        if drone_id is None:
            return
        if drone_id == self._quiet_select:
            self._quiet_select = None
            return
        self.post_message(DroneSelected(drone_id))
