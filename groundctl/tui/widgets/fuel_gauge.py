"""FuelGauge: a drone's fuel as a coloured bar with its value (also used, as Text, in the fleet table)."""

from __future__ import annotations

from rich.text import Text
from textual.reactive import reactive
from textual.widget import Widget

from groundctl.tui.format import fmt_fuel, fuel_bar, fuel_style


def fuel_gauge_text(fuel: float | None, capacity: float, width: int) -> Text:
    """A bar ``width`` characters wide followed by the value, coloured by how much is left."""
    text = Text(fuel_bar(fuel, capacity, width), style=fuel_style(fuel, capacity))
    text.append(f" {fmt_fuel(fuel):>4}")
    return text


class FuelGauge(Widget):
    """A one-line fuel gauge that fills its width."""

    DEFAULT_CSS = """
    FuelGauge {
        height: 1;
    }
    """

    fuel: reactive[float | None] = reactive(None)
    """Fuel now (None: unknown)."""
    capacity: reactive[float] = reactive(20.0)
    """Tank capacity, the gauge's full scale."""

    def render(self) -> Text:
        # Leave room for " 12.5" after the bar.
        return fuel_gauge_text(self.fuel, self.capacity, max(1, self.size.width - 5))
